"""The 40 cm heap confirmation of the fidelity study: one row per heap run, with the factors it varied.

The confirmation runs are an ordinary heap grid (``workflow/config/fidelity-heap.yaml``,
run by the main workflow: render, simulate, analyse), one series per factor level; runs
made elsewhere (e.g. by ``bench/retire.py``) join the table under a label of their own.
:func:`heap_table` writes what ``docs/fidelity/heap40.csv`` holds: ``label, R_d, R_rho,
c_l, duration_s, xbar_l, xbar_l_se, cpu_s``, then one column per scene field whose value
differs among the rows (dotted names, e.g. ``feed.drop_height``), so each row says which
factor levels it ran with.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from granmix.core.errors import AnalysisError, ConfigError
from granmix.core.io import read_csv_table, replace_rows

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["COLUMNS", "KINEMATICS", "heap_table", "grid_runs", "keep_previous"]

COLUMNS: tuple[str, ...] = ("label", "R_d", "R_rho", "c_l", "duration_s", "xbar_l", "xbar_l_se", "cpu_s")

#: The flowing layer's kinematics of each run, after :data:`COLUMNS` (``granmix analyse``'s
#: ``flowing_layer`` record): the fitted surface angle (degrees), the layer's depth normal to
#: the surface (m) and the surface speed (m/s). An earlier table without them keeps its rows
#: (blank there).
KINEMATICS: tuple[str, ...] = ("surface_angle_deg", "delta_m", "surface_speed_m_s")

#: Fields that name a row rather than vary it (the key parameters have their own columns).
_NOT_FACTORS = ("name", "species.R_d", "species.R_rho", "feed.c_l", "run.duration")


def grid_runs(config: str | os.PathLike[str], results: str | os.PathLike[str] = "results") -> list[tuple[str, Path]]:
    """``(series name, case directory)`` of every analysed case of a grid, in grid order.

    Cases not yet analysed (no metrics record) are named on standard error and left out.
    """
    from granmix.grids.cases import load_grid
    from granmix.runs.rundir import read_metrics

    grid = load_grid(Path(config))
    out = []
    for s in grid.series:
        for c in s.cases:
            d = grid.case_dir(c.id, Path(results))
            if not read_metrics(d, missing_ok=True):
                print(f"heap table: {s.name} case {c.id} ({c.label()}) is not analysed yet; left out", file=sys.stderr)
                continue
            out.append((s.name, d))
    return out


def _cpu_s(d: Path, run: Mapping[str, Any]) -> float:
    """CPU seconds of a run: the bench's ``os.wait4`` measure where present, else its segments'
    wall time times their ranks (:func:`granmix.runs.rundir.core_seconds`)."""
    from granmix.runs.rundir import core_seconds

    bench = d / "bench-cpu.json"
    if bench.exists():
        return float(json.loads(bench.read_text())["cpu_s"])
    return core_seconds(run)


def heap_table(runs: Sequence[tuple[str, str | os.PathLike[str]]], fields: Sequence[str] = ()) -> "pd.DataFrame":
    """One row per labelled, analysed heap run directory.

    Parameters
    ----------
    runs : sequence of (label, path)
        Finished and analysed heap run directories (scene, run and metrics records).
    fields : sequence of str
        Dotted scene fields to give a column even where these runs do not vary them
        (the factor columns of an earlier table the rows will join).

    Returns
    -------
    pandas.DataFrame
        :data:`COLUMNS`, then the dotted scene fields that differ among the rows.

    Raises
    ------
    ConfigError
        When a directory is not a heap run or lacks its run or metrics record.
    """
    import pandas as pd

    from granmix.grids.cases import flatten, get_field, varied_fields
    from granmix.runs.rundir import read_metrics, read_run_record, read_scene_doc

    if not runs:
        raise AnalysisError("no analysed heap run to tabulate")
    records = []
    for label, path in runs:
        d = Path(path)
        doc = read_scene_doc(d)
        if doc["scene_type"] != "heap":
            raise ConfigError(f"{d}: scene_type is {doc['scene_type']!r}; allowed: 'heap'")
        records.append((label, d, doc["scene"], read_run_record(d), read_metrics(d)))
    varied = varied_fields([r[2] for r in records])
    factors = [f for f in [*varied, *(f for f in fields if f not in varied)] if f not in _NOT_FACTORS]
    rows = []
    for label, d, scene, run, metrics in records:
        flat = flatten(scene)
        row: dict[str, Any] = {
            "label": label, "R_d": get_field(scene, "species.R_d"), "R_rho": get_field(scene, "species.R_rho"),
            "c_l": get_field(scene, "feed.c_l"), "duration_s": float(metrics["simulated_time_s"]),
            "xbar_l": metrics["xbar_l"], "xbar_l_se": metrics["xbar_l_se"], "cpu_s": round(_cpu_s(d, run), 1),
            **{k: (metrics.get("flowing_layer") or {}).get(k, math.nan) for k in KINEMATICS},
        }
        for f in factors:
            value = flat.get(f)  # absent: the run did not set it (an optional field)
            row[f] = json.dumps(value, sort_keys=True) if isinstance(value, list) else value
        rows.append(row)
    return pd.DataFrame(rows, columns=list(COLUMNS) + list(KINEMATICS) + factors)


def keep_previous(table: "pd.DataFrame | None", path: str | os.PathLike[str]) -> "pd.DataFrame":
    """``table`` with the rows of an earlier ``heap40.csv`` that it does not measure again.

    A row of the earlier table is kept when no row of ``table`` has its ``label``,
    ``R_d``, ``R_rho`` and ``c_l`` (a run of a past session whose directory is gone);
    a run measured again replaces it. The earlier rows come first, in their order.
    ``table`` may be ``None`` (nothing measured now).

    Raises
    ------
    ConfigError
        When the earlier table cannot be read or lacks a column of :data:`COLUMNS`.
    """
    old = read_csv_table(path, COLUMNS, what="earlier heap table", writer="a table `granmix sensitivity heap40` wrote")
    merged = replace_rows(old, table, ["label", "R_d", "R_rho", "c_l"])
    for k in KINEMATICS:  # an earlier table may predate them
        if k not in merged.columns:
            merged[k] = math.nan
    factors = [c for c in merged.columns if c not in COLUMNS and c not in KINEMATICS]
    return merged[list(COLUMNS) + list(KINEMATICS) + sorted(factors)]
