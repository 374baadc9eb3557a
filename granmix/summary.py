"""Grid tables: one row per case from the case directories' records.

Each case directory ``results/<grid>/cases/<id>/`` holds ``case.json`` (the resolved
scene, :mod:`granmix.cases`), ``run.json`` (the LIGGGHTS run, :mod:`granmix.runner`)
and ``metrics.json`` (the deposit measurement, :mod:`granmix.analysis`).
:func:`collect` joins them into a table; :func:`write_summary` writes it as
``results/<grid>/summary.csv``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from granmix.cases import KEY_FIELDS, get_field, read_case, varied_fields
from granmix.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

#: Half-width of the "mixed" class of the offset ``xbar_l - 0.5`` (physics brief §5).
MIXED_BAND = 0.015

#: Result columns, after the parameter columns, with their meaning (docs/workflow.md).
RESULT_COLUMNS: dict[str, str] = {
    "xbar_l": "normalised centroid of the deposited large particles",
    "offset": "xbar_l - 0.5 (positive: large particles rise to the end wall)",
    "uncertainty": "standard error of xbar_l (jackknife over deposit time blocks)",
    "class": "rising, mixed (|offset| <= 0.015) or sinking",
    "simulated_time_s": "simulated time of the run, s",
    "wall_time_s": "wall time of the LIGGGHTS run (all resumed segments), s",
    "ranks": "MPI ranks of the run",
    "particles": "particles in the heap at the end of the run",
    "deposited_particles": "particles in the deposit the measurement used",
    "analysis_window_s": "simulated-time window of the deposit measured, s (start-up transient excluded)",
}


def classify(offset: float, band: float = MIXED_BAND) -> str:
    """``"mixed"`` when ``|offset| <= band``, else ``"rising"`` or ``"sinking"``.

    >>> classify(0.01), classify(0.02), classify(-0.3)
    ('mixed', 'rising', 'sinking')
    """
    if not math.isfinite(offset):
        return "undetermined"
    if abs(offset) <= band:
        return "mixed"
    return "rising" if offset > 0 else "sinking"


def _read_json(path: Path) -> dict[str, Any]:
    try:
        return dict(json.loads(path.read_text()))
    except FileNotFoundError as err:
        raise ConfigError(f"{path}: no such file; has the case been run and analysed?") from err
    except json.JSONDecodeError as err:
        raise ConfigError(f"{path}: not valid JSON ({err})") from err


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
        records.append((d, read_case(d), _read_json(d / "run.json"), _read_json(d / "metrics.json")))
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
            "class": classify(offset),
            "simulated_time_s": _number(run.get("simulated_time_s", metrics.get("simulated_time_s"))),
            "wall_time_s": _number(run.get("wall_time_s")),
            "ranks": run.get("ranks"),
            "particles": run.get("particles"),
            "deposited_particles": (metrics.get("deposit") or {}).get("n_particles"),
            "analysis_window_s": f"{_number(window[0]):.4g}-{_number(window[1]):.4g}",
        })
        rows.append(row)
    return pd.DataFrame(rows)


def write_summary(case_dirs: Sequence[str | Path], path: str | Path) -> "pd.DataFrame":
    """Write :func:`collect` as CSV, atomically; return the table."""
    table = collect(case_dirs)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".in_progress")
    table.to_csv(tmp, index=False, float_format="%.9g")
    os.replace(tmp, out)
    return table


__all__ = ["KEY_FIELDS", "MIXED_BAND", "RESULT_COLUMNS", "classify", "collect", "write_summary"]
