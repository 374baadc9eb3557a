"""What the heap calibration's runs cost, run by run, against the cost model's estimate.

The chute sets ship their runs' wall times (``*.costs.csv``); the heap calibration's
runs are longer and outlast sessions, so their costs are recorded as they are measured
(``granmix calibrate measure-heap --costs``), from each run directory's ``run.json``
and ``scene.json``, beside the estimate :func:`granmix.scenes.cost.estimate_cost` made
before the run.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["HEAP_COST_COLUMNS", "heap_run_costs", "keep_previous_costs"]

#: Columns of the heap cost table: the case and its point, the heap's width (m) and fill
#: time (s), the particles held at the end, the engine's time steps and ranks, its wall
#: time (s), its core-seconds (each segment's wall time times its ranks), the CPU seconds
#: its engine processes used (empty for runs that did not record them; below ``core_s``
#: by the time the ranks waited for a core that something else held) and the cost
#: model's estimate (core-seconds).
HEAP_COST_COLUMNS: tuple[str, ...] = ("case", "R_d", "R_rho", "c_l0", "width_m", "duration_s", "particles", "steps",
                                      "ranks", "wall_time_s", "core_s", "cpu_s", "core_s_estimate")


def heap_run_costs(run_dirs: Iterable[str | Path]) -> "pd.DataFrame":
    """One row of :data:`HEAP_COST_COLUMNS` per finished heap run directory.

    Raises
    ------
    ConfigError
        When a directory has no ``run.json`` (the run has not finished) or no scene record.
    """
    import warnings

    import pandas as pd

    from granmix.runs.rundir import (core_seconds, cpu_seconds, has_case_record, load_run, read_case_record,
                                     read_run_record)
    from granmix.scenes.cost import estimate_cost

    rows = []
    for d in map(Path, run_dirs):
        record = read_run_record(d)
        scene, _ = load_run(d)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the scene's warnings were given when it was rendered
            estimate = estimate_cost(scene).core_seconds
        case = read_case_record(d) if has_case_record(d) else {}
        species = scene.get("species", {})
        rows.append({"case": str(case.get("id", d.name)), "R_d": species.get("R_d"), "R_rho": species.get("R_rho"),
                     "c_l0": scene.get("feed", {}).get("c_l"), "width_m": scene.get("geometry", {}).get("width"),
                     "duration_s": scene.get("run", {}).get("duration"),
                     "particles": record.get("particles"), "steps": record["steps"], "ranks": record["ranks"],
                     "wall_time_s": record["wall_time_s"], "core_s": core_seconds(record),
                     "cpu_s": cpu_seconds(record),
                     "core_s_estimate": estimate})
    return pd.DataFrame(rows, columns=list(HEAP_COST_COLUMNS))


def keep_previous_costs(table: "pd.DataFrame", path: str | Path) -> "pd.DataFrame":
    """``table`` with the rows of an earlier cost table for the cases it does not hold.

    Raises
    ------
    ConfigError
        When the earlier table cannot be read or lacks a column of :data:`HEAP_COST_COLUMNS`.
    """
    from granmix.core.io import keep_previous_cases

    return keep_previous_cases(table, path, HEAP_COST_COLUMNS, what="earlier heap cost table",
                               writer="a table `granmix calibrate measure-heap --costs` wrote")
