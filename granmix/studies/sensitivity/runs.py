"""A screen's chute runs on disk: render, run, and each run's response.

Every case of :func:`granmix.studies.sensitivity.design.cases` gets the run directory
``<workdir>/<case id>`` (:func:`granmix.runs.rundir.render` with ``scene_type="chute"``,
plus ``case.json``). :func:`response` reads a finished run: the weighted mean of
``w_l / (gamma_dot d_s)`` over its sheared bins whose local ``c_l`` lies in the
screen's range (:func:`granmix.measure.layer.measure_run`, then ``select_bins``), with
its error. :func:`collect` gathers every finished case into one table, one row per run
(``docs/fidelity/chute.csv``).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from granmix.core.errors import AnalysisError, ConfigError
from granmix.core.io import read_csv_table
from granmix.studies.sensitivity.design import ScreenCase, cases

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd


def render_cases(cfg: Mapping[str, Any], workdir: str | Path, only: Sequence[str] | None = None) -> list[Path]:
    """Write the run directory of every case (or of the ``only`` ids), with ``case.json``."""
    from granmix.runs.rundir import render, write_case_record

    all_cases = cases(cfg)
    if only is not None:
        unknown = sorted(set(only) - {c.id for c in all_cases})
        if unknown:
            raise ConfigError(f"case id(s) {unknown} are not in this screen; `granmix sensitivity plan` lists them")
    dirs = []
    for case in all_cases:
        if only is not None and case.id not in only:
            continue
        d = render(case.scene, Path(workdir) / case.id, scene_type="chute")
        write_case_record(d, case.record())
        dirs.append(d)
    return dirs


def run_cases(cfg: Mapping[str, Any], workdir: str | Path, *, only: Sequence[str] | None = None,
              mpi: str | None = None, liggghts: str = "liggghts", progress: bool = False) -> list[dict[str, Any]]:
    """Run every unfinished case (or the ``only`` ids); a finished case is not run again."""
    from granmix.runs.rundir import is_finished, read_run_record
    from granmix.runs.runner import run

    results = []
    dirs = render_cases(cfg, workdir, only)
    for k, d in enumerate(dirs, start=1):
        if is_finished(d):
            results.append(read_run_record(d))
            continue
        t0 = time.monotonic()
        res = run(d, ranks=cfg["ranks"], mpi=mpi, liggghts=liggghts, progress=progress)
        results.append(res)
        print(f"[{k}/{len(dirs)}] {d.name}: {res['steps']} steps, {res['particles']} atoms, "
              f"{time.monotonic() - t0:.1f} s", file=sys.stderr, flush=True)
    return results


def response(cfg: Mapping[str, Any], rundir: str | Path) -> tuple[float, float, int]:
    """``w_l / (gamma_dot d_s)`` of one finished run, its standard error and the bins it rests on.

    The weighted mean (weights ``1 / se^2``) of the sheared bins' fitted values
    (``y_fit``, ``y_se`` of :func:`granmix.measure.layer.select_bins`) whose local
    ``c_l`` lies in ``analysis.c_l_range``.

    Raises
    ------
    AnalysisError
        When no bin qualifies.
    """
    import numpy as np

    from granmix.measure.layer import measure_run, select_bins

    an = cfg["analysis"]
    table = measure_run(rundir, t_start=an["t_start"], window=an["window"], block=an["block"], bin_width=an["bin_width"])
    used = select_bins(table)
    lo, hi = an["c_l_range"]
    used = used[(used["c_l"] >= lo) & (used["c_l"] <= hi)]
    if used.empty:
        raise AnalysisError(f"{rundir}: no sheared bin with local c_l in [{lo:g}, {hi:g}]")
    w = 1.0 / used["y_se"].to_numpy() ** 2
    mean = float(np.sum(w * used["y_fit"].to_numpy()) / np.sum(w))
    return mean, float(np.sqrt(1.0 / np.sum(w))), int(len(used))


def case_row(cfg: Mapping[str, Any], case: ScreenCase, rundir: str | Path) -> dict[str, Any]:
    """One table row: the case, its factors' values and levels, its response and its CPU time."""
    from granmix.runs.rundir import core_seconds, read_run_record

    y, se, bins = response(cfg, rundir)
    rec = read_run_record(rundir)
    row: dict[str, Any] = {"label": cfg["name"], "case": case.id, "R_d": case.R_d, "R_rho": case.R_rho, "c_l": case.c_l,
                           "row": case.row, "repeat": case.repeat}
    for name in cfg["factors"]:
        row[name] = case.values[name]
        row[f"{name}_level"] = case.levels[name]
    row.update({"w_l_over_gamma_dot_d_s": y, "se": se, "bins": bins,
                "cpu_s": core_seconds(rec)})
    return row


def collect(cfg: Mapping[str, Any], workdir: str | Path,
            previous: str | Path | None = None) -> "pd.DataFrame":
    """One row per finished case (unfinished ones are named on standard error and left out).

    Parameters
    ----------
    cfg : mapping
        The screen (:func:`granmix.studies.sensitivity.design.load_screen`).
    workdir : path
        The directory given to ``granmix sensitivity run``.
    previous : path, optional
        A table an earlier report wrote (``chute.csv``), e.g. the committed one of a
        past session whose run directories are gone. A case not finished in
        ``workdir`` takes its row from there, after the row's screen, point and factor
        levels are checked against the design; a finished run is measured afresh.

    Raises
    ------
    ConfigError
        When ``previous`` lacks a column the rows need, or holds a row of a case id
        whose point or levels are not the design's.
    AnalysisError
        When no case has a row.
    """
    import pandas as pd

    from granmix.runs.rundir import is_finished

    kept = _previous_rows(cfg, previous) if previous is not None else {}
    rows = []
    for case in cases(cfg):
        d = Path(workdir) / case.id
        if is_finished(d):
            rows.append(case_row(cfg, case, d))
        elif case.id in kept:
            rows.append(kept[case.id])
        else:
            print(f"sensitivity: case {case.id} (row {case.row}, repeat {case.repeat}, R_d={case.R_d:g}, "
                  f"R_rho={case.R_rho:g}) has not finished; left out", file=sys.stderr)
    if not rows:
        raise AnalysisError(f"{workdir}: no finished screen run")
    return pd.DataFrame(rows)


def _previous_rows(cfg: Mapping[str, Any], path: str | Path) -> dict[str, dict[str, Any]]:
    """The rows of an earlier ``chute.csv`` by case id, each checked against the screen's design."""
    need = ["label", "case", "R_d", "R_rho", "c_l", "row", "repeat", "w_l_over_gamma_dot_d_s", "se", "bins", "cpu_s"]
    need += [f"{n}_level" for n in cfg["factors"]]
    table = read_csv_table(path, need, what="earlier screen table",
                           writer="a chute.csv that `granmix sensitivity report` wrote for this screen")
    design = {c.id: c for c in cases(cfg)}
    out: dict[str, dict[str, Any]] = {}
    for rec in table.to_dict("records"):
        case = design.get(str(rec["case"]))
        if case is None or rec["label"] != cfg["name"]:
            continue  # another screen's or an older design's run: not this screen's evidence
        expect = {"R_d": case.R_d, "R_rho": case.R_rho, "row": case.row, "repeat": case.repeat}
        expect.update({f"{n}_level": case.levels[n] for n in cfg["factors"]})
        for field, value in expect.items():
            if float(rec[field]) != float(value):
                raise ConfigError(f"{path}: case {case.id}: {field} is {rec[field]!r}; allowed: {value!r}, "
                                  f"the design's value for that case")
        out[case.id] = rec
    return out
