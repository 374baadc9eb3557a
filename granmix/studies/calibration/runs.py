"""A calibration's chute runs on disk: render, run, measure, cost, and the tables they make.

Every case of :func:`granmix.studies.calibration.config.cases` gets the run directory
``<workdir>/<case id>`` (:func:`granmix.runs.rundir.render` with ``scene_type="chute"``,
plus ``case.json``); :func:`run_cases` runs those not yet finished,
:func:`measure_cases` gathers the per-bin measurement of every finished run
(:func:`granmix.measure.layer.measure_run`) into one table and :func:`run_costs` their
``run.json`` timings into another. :func:`write_table` and :func:`read_table` are the
CSV form of both (``granmix/data/coefficients/*.bins.csv`` and ``*.costs.csv``).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from granmix.core.errors import AnalysisError, ConfigError
from granmix.core.io import replace_rows, write_text_atomic
from granmix.studies.calibration.config import cases

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd


def render_cases(cfg: Mapping[str, Any], workdir: str | Path, shard: tuple[int, int] = (0, 1),
                 only: Sequence[str] | None = None) -> list[Path]:
    """Write the run directory ``<workdir>/<case id>`` of every case (of a shard, or of ``only``), with ``case.json``."""
    from granmix.runs.rundir import render, write_case_record

    work = Path(workdir)
    dirs = []
    for k, case in enumerate(cases(cfg)):
        if k % shard[1] != shard[0] or (only is not None and case.id not in only):
            continue
        d = render(case.scene, work / case.id, scene_type="chute")
        write_case_record(d, case.record())
        dirs.append(d)
    return dirs


def run_cases(
    cfg: Mapping[str, Any],
    workdir: str | Path,
    *,
    mpi: str | None = None,
    liggghts: str = "liggghts",
    progress: bool = False,
    log: Any = None,
    shard: tuple[int, int] = (0, 1),
    only: Sequence[str] | None = None,
) -> list[dict[str, Any]]:
    """Render and run every case not yet finished; return their ``run.json`` contents.

    Finished runs (``run.json`` present) are skipped, interrupted ones resume
    (:func:`granmix.runs.runner.run`), so the command can be repeated after a stop.
    ``shard = (k, n)`` runs only the cases whose position in
    :func:`~granmix.studies.calibration.config.cases` is ``k`` modulo ``n``, so ``n``
    independent processes can share a grid; ``only`` restricts the run to the given
    case ids (one workflow job per case).
    """
    from granmix.runs.runner import run

    k_shard, n_shard = shard
    if not 0 <= k_shard < n_shard:
        raise ConfigError(f"shard = {k_shard}/{n_shard}: need 0 <= k < n")
    results = []
    if only is not None:
        known = {c.id for c in cases(cfg)}
        unknown = sorted(set(only) - known)
        if unknown:
            raise ConfigError(f"case id(s) {unknown} are not in this calibration; `granmix calibrate plan` lists them")
    dirs = render_cases(cfg, workdir, shard=shard, only=only)
    for k, d in enumerate(dirs, start=1):
        t0 = time.monotonic()
        res = run(d, ranks=cfg["ranks"], mpi=mpi, liggghts=liggghts, progress=progress)
        results.append(res)
        if log is not None:
            print(f"[{k}/{len(dirs)}] {d.name}: {res['steps']} steps, {res['particles']} atoms, "
                  f"{res['wall_time_s']:.1f} s wall ({time.monotonic() - t0:.1f} s this call)", file=log, flush=True)
    return results


def measure_cases(cfg: Mapping[str, Any], workdir: str | Path) -> "pd.DataFrame":
    """Measurement table of every finished case of a calibration (:func:`granmix.measure.layer.measure_run` rows).

    Cases whose run has not finished are left out and named on standard error.
    """
    import sys

    import pandas as pd

    from granmix.measure.layer import measure_run
    from granmix.runs.rundir import is_finished

    an = cfg["analysis"]
    parts = []
    for case in cases(cfg):
        d = Path(workdir) / case.id
        if not is_finished(d):
            print(f"calibrate: case {case.id} ({case.role}, R_d={case.R_d:g}, R_rho={case.R_rho:g}, c_l={case.c_l:g}) "
                  "has not finished; left out", file=sys.stderr)
            continue
        parts.append(measure_run(d, t_start=an["t_start"], window=an["window"], block=an["block"], bin_width=an["bin_width"]))
    if not parts:
        raise AnalysisError(f"{workdir}: no finished calibration run")
    return pd.concat(parts, ignore_index=True)


def run_costs(cfg: Mapping[str, Any], workdir: str | Path) -> "pd.DataFrame":
    """Wall time (s), particles, steps and ranks of every finished case (from ``run.json``)."""
    import pandas as pd

    from granmix.runs.rundir import read_run_record

    rows = []
    for case in cases(cfg):
        r = read_run_record(Path(workdir) / case.id, missing_ok=True)
        if r:
            rows.append({"case": case.id, "role": case.role, "R_d": case.R_d, "R_rho": case.R_rho, "c_l0": case.c_l,
                         "seed": case.seed, "particles": r["particles"], "steps": r["steps"], "ranks": r["ranks"],
                         "wall_time_s": r["wall_time_s"]})
    return pd.DataFrame(rows, columns=list(COST_COLUMNS))


#: Columns of the per-run cost table (:func:`run_costs`).
COST_COLUMNS: tuple[str, ...] = ("case", "role", "R_d", "R_rho", "c_l0", "seed", "particles", "steps", "ranks",
                                 "wall_time_s")


def keep_previous(cfg: Mapping[str, Any], table: "pd.DataFrame", previous: "pd.DataFrame", *,
                  source: str) -> "pd.DataFrame":
    """``table`` with the rows of an earlier table (bins or costs) for the cases it does not hold.

    A calibration that extends an earlier one (another initial concentration, more
    points) runs only its new cases; the earlier cases' rows come from the committed
    table, whose run directories are gone. A case measured now replaces its earlier rows.
    The earlier rows come first, in their order.

    Raises
    ------
    ConfigError
        When the earlier table holds a case that is not one of this calibration's
        (naming the table, the case and the calibration).
    """
    ids = {c.id for c in cases(cfg)}
    stray = sorted(set(previous["case"].astype(str)) - ids)
    if stray:
        raise ConfigError(f"{source}: case {stray[0]!r} is not a case of calibration {cfg['name']}; allowed: the "
                          "cases of `granmix calibrate plan CONFIG --list`")
    return replace_rows(previous.astype({"case": str}), table.astype({"case": str}), ["case"], list(table.columns))


def read_costs(path: str | Path) -> "pd.DataFrame":
    """Read a cost table written by ``granmix calibrate measure --costs``; check its columns."""
    from granmix.core.io import read_csv_table

    return read_csv_table(path, COST_COLUMNS, what="cost table", writer="a table `granmix calibrate measure --costs` "
                          "wrote", dtype={"case": str, "role": str})


def write_table(table: "pd.DataFrame", path: str | Path) -> Path:
    """Write a measurement (or fit, or cost) table as compact CSV (6 significant digits), atomically."""
    p = Path(path)
    write_text_atomic(p, table.to_csv(index=False, float_format="%.6g"))
    return p


def read_table(path: str | Path) -> "pd.DataFrame":
    """Read a measurement table written by :func:`write_table`; check its columns."""
    import pandas as pd

    from granmix.measure.layer import TABLE_COLUMNS

    p = Path(path)
    try:
        t = pd.read_csv(p, dtype={"case": str, "role": str})
    except FileNotFoundError as err:
        raise ConfigError(f"{p}: no such measurement table") from err
    missing = [c for c in TABLE_COLUMNS if c not in t.columns]
    if missing:
        raise ConfigError(f"{p}: not a calibration table; missing columns {missing}")
    return t
