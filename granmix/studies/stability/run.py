"""Rendering, running and measuring the battery's cases, one LIGGGHTS rank each.

:func:`render_case` writes a case's run directory through the run-directory layer
(:func:`granmix.runs.rundir.write_run_directory`) with the battery's heap
(:func:`granmix.scenes.battery.battery_derive`); :func:`run_case` runs and measures it
into one table row, and :func:`run_battery` does so for a list of cases. A run that
fails outright (:class:`granmix.core.errors.SimulationError`) is a failing row carrying
the message, never a crash of the battery.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

from granmix.core.errors import SimulationError
from granmix.studies.stability.cases import THRESHOLDS, Case, Thresholds
from granmix.studies.stability.measure import Indicators, judge, measure_run, verdict_of

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["render_case", "run_case", "run_battery"]


def render_case(case: Case, outdir: str | Path) -> Path:
    """Write the run directory of a battery case (``docs/run-directory.md`` layout).

    The input is ``templates/heap_stability.liggghts.j2``: the heap plus the battery's
    samplers (:func:`granmix.scenes.battery.battery_derive`); ``scene.json`` records
    the case as ``battery_case``.

    Parameters
    ----------
    case : Case
        The battery case.
    outdir : str or Path
        Directory to write; one that already holds a different scene is refused.

    Returns
    -------
    Path
        The run directory.

    Raises
    ------
    ConfigError
        When ``outdir`` already holds a different scene.
    """
    from granmix.runs.rundir import write_run_directory
    from granmix.scenes import heap
    from granmix.scenes.battery import battery_derive, resolve_battery_scene

    scene = resolve_battery_scene(case.spec)
    derived = battery_derive(scene)
    return write_run_directory(outdir, scene, derived, scene_type="heap", files=heap.files(scene, derived),
                               notes={"battery_case": asdict(case)})


def _first_line(err: BaseException) -> str:
    text = str(err).split("\n--- last lines", 1)[0].strip()
    return " ".join(text.split())


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def run_case(case: Case, workdir: str | Path, *, liggghts: str = "liggghts", thresholds: Thresholds = THRESHOLDS) -> dict[str, Any]:
    """Render, run and measure one case; return its table row.

    A :class:`~granmix.core.errors.SimulationError` becomes a failing row with its message.

    Parameters
    ----------
    case : Case
        The battery case.
    workdir : str or Path
        Parent directory; the case runs in a subdirectory named after it.
    liggghts : str
        LIGGGHTS executable.
    thresholds : Thresholds
        Pass/fail limits.
    """
    from granmix.runs.rundir import load_run
    from granmix.runs.runner import run

    out = render_case(case, Path(workdir) / _slug(case.name))
    scene, derived = load_run(out)
    error = None
    t0 = time.monotonic()
    try:
        run(out, liggghts=liggghts, progress=False)
    except SimulationError as err:
        message = _first_line(err)
        error = message.replace(str(out) + ": ", "")
    wall = time.monotonic() - t0
    ind = measure_run(out)
    # The runner's check of the inserted *mass* also sees the random composition of the
    # feed; when the run itself finished, the battery judges the feed by particle count.
    mass_check_only = error is not None and error.startswith("the feed fell short") and ind.steps_done >= derived["steps_total"]
    reasons = judge(ind, None if mass_check_only else error, thresholds)
    return _row(case, scene, derived, ind, reasons=reasons, wall=wall, error=error)


def _row(case: Case, scene: dict[str, Any], derived: dict[str, Any], ind: Indicators, *,
         reasons: list[str], wall: float, error: str | None) -> dict[str, Any]:
    """The table row of a measured case (the columns of ``battery.csv``)."""
    from granmix.scenes.limits import mass_ratio, overlap_scale

    sp = scene["species"]
    return {
        "case": case.name,
        "group": case.group,
        "what": case.what,
        "N": scene["run"]["steps_per_collision"],
        "t_c_s": scene["contacts"]["t_c"],
        "dt_s": derived["dt"],
        "R_d": sp["R_d"],
        "R_rho": sp["R_rho"],
        "c_l": scene["feed"]["c_l"],
        "gap_over_d_max": scene["geometry"]["gap"] / derived["d_max"],
        "mass_ratio": mass_ratio(scene),
        "overlap_scale": overlap_scale(scene),
        "duration_s": scene["run"]["duration"],
        "steps": derived["steps_total"],
        "steps_done": ind.steps_done,
        "particles": ind.particles,
        "inserted": ind.inserted,
        "pair_overlap": ind.pair_overlap,
        "wall_overlap": ind.wall_overlap,
        "worst_wall": ind.worst_wall,
        "last_dump_pair_overlap": ind.last_dump_pair_overlap,
        "last_dump_wall_overlap": ind.last_dump_wall_overlap,
        "energy_ratio": ind.energy_ratio,
        "speed_ratio": ind.speed_ratio,
        "dangerous_builds": ind.dangerous_builds,
        "lost": ind.lost,
        "outside": ind.outside,
        "shortfall": ind.shortfall,
        "mass_shortfall": ind.mass_shortfall,
        "wall_time_s": wall,
        "verdict": verdict_of(reasons),
        "reasons": "; ".join(reasons),
        "error": error or "",
        "scene": json.dumps(case.spec, sort_keys=True),
    }


def run_battery(
    cases: Sequence[Case],
    workdir: str | Path,
    *,
    liggghts: str = "liggghts",
    thresholds: Thresholds = THRESHOLDS,
    progress: Any = None,
) -> "pd.DataFrame":
    """Run every case in turn (one rank each) and return the table.

    Parameters
    ----------
    cases : sequence of Case
        Usually :func:`granmix.studies.stability.cases.battery`.
    workdir : str or Path
        Directory for the run directories (one per case).
    liggghts : str
        LIGGGHTS executable.
    thresholds : Thresholds
        Pass/fail limits.
    progress : callable, optional
        Called with each finished row (e.g. to print it).
    """
    import pandas as pd

    rows = []
    for case in cases:
        row = run_case(case, workdir, liggghts=liggghts, thresholds=thresholds)
        rows.append(row)
        if progress is not None:
            progress(row)
    return pd.DataFrame(rows)
