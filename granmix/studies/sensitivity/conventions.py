"""The analysis' own conventions, varied on the same dumps: how much of a heap's answer is the analysis'.

The fidelity study (docs/fidelity.md) asks whether granmix's heaps lean to the rising side
because of how their deposit is measured rather than how it was laid down. No run is
repeated: each run directory's frames are read once
(:func:`granmix.measure.deposit.analyse_variants`) and measured under every convention
of :func:`conventions`:

- ``baseline``: the shipped analysis (transient detected with a steady tolerance of 0.1,
  the whole heap length);
- ``steady_tol 0.05`` / ``steady_tol 0.2``: a stricter and a looser steady-window rule;
- ``start a quarter later`` / ``start half later``: windows from a quarter (a half) of the
  steady span later than the detected steady start;
- ``past the feed zone`` / ``past twice the feed zone``: bins from the first bin edge at
  or past ``geometry.feed_length`` (twice it), ``xbar_l`` normalised on the rest.

Differences from the baseline are measured on the same deposit, so they are strongly
correlated with it: the combined standard error of two independent runs overstates their
uncertainty, and the table gives each variant's own jackknife error beside its difference.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from granmix.core.errors import AnalysisError, ConfigError
from granmix.core.io import make_dirs, write_text_atomic

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["COLUMNS", "conventions", "measure_conventions", "write_conventions"]

COLUMNS: tuple[str, ...] = (
    "run", "R_d", "R_rho", "c_l", "width_m", "duration_s", "convention", "t_start_s", "t_end_s", "steady_tol",
    "x_start_m", "windows_excluded", "n_deposited", "xbar_l", "xbar_l_se", "offset", "class", "dxbar_l")


def conventions(scene: dict[str, Any]) -> list[tuple[str, dict[str, float]]]:
    """The conventions measured on a heap run of ``scene`` (the ``scene`` block of the run's scene record).

    Parameters
    ----------
    scene : dict
        The run's scene, whose ``geometry.feed_length`` (m) places the feed zone.

    Returns
    -------
    list of (name, variant)
        ``variant`` as :func:`granmix.measure.deposit.analyse_variants` takes it.
    """
    feed = float(scene["geometry"]["feed_length"])
    return [
        ("baseline", {}),
        ("steady_tol 0.05", {"steady_tol": 0.05}),
        ("steady_tol 0.2", {"steady_tol": 0.2}),
        ("start a quarter later", {"t_delay_fraction": 0.25}),
        ("start half later", {"t_delay_fraction": 0.5}),
        ("past the feed zone", {"x_start": feed}),
        ("past twice the feed zone", {"x_start": 2.0 * feed}),
    ]


def _row(run: Path, scene: dict[str, Any], name: str, metrics: dict[str, Any], base: float) -> dict[str, Any]:
    sp, sel = scene["species"], metrics["selection"]
    xbar = metrics["xbar_l"]
    return {
        "run": run.name, "R_d": float(sp["R_d"]), "R_rho": float(sp["R_rho"]), "c_l": float(scene["feed"]["c_l"]),
        "width_m": float(scene["geometry"]["width"]), "duration_s": float(scene["run"]["duration"]),
        "convention": name, "t_start_s": sel.get("t_start_s"), "t_end_s": sel.get("t_end_s"),
        "steady_tol": sel.get("steady_tol"), "x_start_m": metrics.get("measured_from_m", 0.0),
        "windows_excluded": sel.get("windows_excluded"), "n_deposited": metrics["deposit"]["n_particles"],
        "xbar_l": xbar, "xbar_l_se": metrics["xbar_l_se"], "offset": metrics["offset"], "class": metrics["class"],
        "dxbar_l": xbar - base if math.isfinite(xbar) and math.isfinite(base) else float("nan"),
    }


def measure_conventions(run_dirs: Sequence[str | os.PathLike[str]]) -> "pd.DataFrame":
    """Measure every run under every convention; one row per run and convention.

    Parameters
    ----------
    run_dirs : sequence of paths
        Finished heap run directories.

    Returns
    -------
    pandas.DataFrame
        The columns of :data:`COLUMNS`; ``dxbar_l`` is the variant's ``xbar_l`` less the
        baseline's on the same dumps.

    Raises
    ------
    AnalysisError
        When a directory is not a heap run, or a convention cannot be measured on it (its
        message names the run and the convention).
    """
    import pandas as pd

    from granmix.measure.deposit import analyse_variants
    from granmix.runs.rundir import read_scene_doc

    rows: list[dict[str, Any]] = []
    for d in (Path(p) for p in run_dirs):
        try:
            doc = read_scene_doc(d)
        except ConfigError as err:
            raise AnalysisError(f"{err}; the conventions are measured on finished heap run directories") from None
        if doc.get("scene_type") != "heap":
            raise AnalysisError(f"{d}: scene_type is {doc.get('scene_type')!r}; allowed: 'heap'")
        named = conventions(doc["scene"])
        results = analyse_variants(d, [v for _, v in named])
        if results is None:  # pragma: no cover - only on MPI ranks other than 0
            continue
        base = results[0].metrics["xbar_l"]
        rows += [_row(d, doc["scene"], name, r.metrics, base) for (name, _), r in zip(named, results)]
    return pd.DataFrame(rows, columns=list(COLUMNS))


def write_conventions(table: "pd.DataFrame", out_dir: str | os.PathLike[str]) -> dict[str, Path]:
    """Write ``conventions.csv`` and ``conventions.md`` (a table per run) into ``out_dir``.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`measure_conventions`.
    out_dir : path
        Output directory (created).

    Returns
    -------
    dict
        ``csv`` and ``markdown``: the paths written.
    """
    out = make_dirs(Path(out_dir))
    paths = {"csv": out / "conventions.csv", "markdown": out / "conventions.md"}
    write_text_atomic(paths["csv"], table.to_csv(index=False, float_format="%.6g"))
    lines = ["# The analysis' conventions on the same dumps", "",
             "`dxbar_l`: the convention's `xbar_l` less the baseline's on the same deposit (correlated with it).", ""]
    for run, g in table.groupby("run", sort=False):
        first = g.iloc[0]
        recs = g.to_dict("records")
        lines += [f"## {run} (`R_d` {first.R_d:g}, `R_rho` {first.R_rho:g}, feed `c_l` {first.c_l:g}, "
                  f"{first.width_m * 100:g} cm, {first.duration_s:g} s)", "",
                  "| convention | deposit from (s) | from x (m) | `xbar_l` | se | `dxbar_l` | class |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for r in recs:
            lines.append(f"| {r['convention']} | {r['t_start_s']:.2f} | {r['x_start_m']:.3g} | {r['xbar_l']:.4f} | "
                         f"{r['xbar_l_se']:.4f} | {r['dxbar_l']:+.4f} | {r['class']} |")
        lines.append("")
    write_text_atomic(paths["markdown"], "\n".join(lines))
    return paths
