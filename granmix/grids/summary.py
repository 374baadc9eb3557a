"""Grid tables: one row per case from the case directories' records.

Each case directory ``results/<grid>/cases/<id>/`` holds ``case.json`` (the resolved
scene, :mod:`granmix.grids.cases`), ``run.json`` (the LIGGGHTS run, :mod:`granmix.runs.runner`)
and ``metrics.json`` (the deposit measurement, :mod:`granmix.measure.deposit`).
:func:`collect` joins them into a table; :func:`write_summary` writes it as
``results/<grid>/summary.csv``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from granmix.core.classify import classify_offset
from granmix.core.errors import ConfigError
from granmix.core.io import make_dirs, write_text_atomic
from granmix.grids.cases import KEY_FIELDS, get_field, read_case, varied_fields
from granmix.runs.rundir import read_metrics, read_run_record

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

#: Result columns, after the parameter columns, with their meaning (docs/workflow.md).
RESULT_COLUMNS: dict[str, str] = {
    "xbar_l": "normalised centroid of the deposited large particles",
    "offset": "xbar_l - 0.5 (positive: large particles rise to the end wall)",
    "uncertainty": "standard error of xbar_l (jackknife over deposit time blocks)",
    "class": ("rising or sinking where |offset| - 2 se > 0.015, mixed where |offset| + 2 se <= 0.015, "
              "otherwise undecided (leans ...); granmix.core.classify"),
    "simulated_time_s": "simulated time of the run, s",
    "wall_time_s": "wall time of the LIGGGHTS run (all resumed segments), s",
    "ranks": "MPI ranks of the run",
    "particles": "particles in the heap at the end of the run",
    "deposited_particles": "particles in the deposit the measurement used",
    "analysis_window_s": "simulated-time window of the deposit measured, s (start-up transient excluded)",
    "stop": "why the run ended: 'ran to run.duration', or the reason it stopped itself (run.stop_when)",
}


def _column(name: str) -> str:
    """Short column name of a dotted scene field (``species.R_d`` -> ``R_d``)."""
    short = {"species.R_d": "R_d", "species.R_rho": "R_rho", "feed.c_l": "c_l"}
    return short.get(name, name)


def _number(value: Any) -> float:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan


def collect(case_dirs: Sequence[str | Path]) -> "pd.DataFrame":
    """One row per case directory: id, parameters, results.

    Parameters
    ----------
    case_dirs : sequence of path
        Case directories, each with case.json, run.json and metrics.json.

    Returns
    -------
    pandas.DataFrame
        Columns ``id``, ``R_d``, ``R_rho``, ``c_l``, any other scene field that differs
        among the cases (dotted name), then :data:`RESULT_COLUMNS`. Rows in the order
        given.
    """
    import pandas as pd

    if not case_dirs:
        raise ConfigError("no case directory given")
    records = []
    for d in case_dirs:
        d = Path(d)
        records.append((d, read_case(d), read_run_record(d), read_metrics(d)))
    fields = varied_fields([case["scene"] for _, case, _, _ in records])
    rows = []
    for d, case, run, metrics in records:
        row: dict[str, Any] = {"id": case["id"]}
        for f in fields:
            row[_column(f)] = get_field(case["scene"], f)
        offset = _number(metrics.get("offset"))
        selection = metrics.get("selection") or {}
        window = (selection.get("t_start_s"), selection.get("t_end_s"))
        row.update({
            "xbar_l": _number(metrics.get("xbar_l")),
            "offset": offset,
            "uncertainty": _number(metrics.get("xbar_l_se")),
            "class": classify_offset(offset, _number(metrics.get("xbar_l_se"))),
            "simulated_time_s": _number(run.get("simulated_time_s", metrics.get("simulated_time_s"))),
            "wall_time_s": _number(run.get("wall_time_s")),
            "ranks": run.get("ranks"),
            "particles": run.get("particles"),
            "deposited_particles": (metrics.get("deposit") or {}).get("n_particles"),
            "analysis_window_s": f"{_number(window[0]):.4g}-{_number(window[1]):.4g}",
            "stop": (run.get("stopped") or {}).get("reason", "ran to run.duration"),
        })
        rows.append(row)
    return pd.DataFrame(rows)


def write_summary(case_dirs: Sequence[str | Path], path: str | Path) -> "pd.DataFrame":
    """Write :func:`collect` as CSV, atomically; return the table."""
    table = collect(case_dirs)
    out = Path(path)
    make_dirs(out.parent)
    write_text_atomic(out, table.to_csv(index=False, float_format="%.9g"))
    return table


__all__ = ["KEY_FIELDS", "RESULT_COLUMNS", "collect", "write_summary"]
