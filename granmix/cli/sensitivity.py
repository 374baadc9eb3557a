"""``granmix sensitivity plan|run|report``: the screen of the modelling choices the source study leaves unstated."""

from __future__ import annotations

import argparse
from typing import Any

from granmix.cli.common import add_liggghts_option, add_mpi_option, add_workdir_option, liggghts_executable, mpi_launcher


def _plan(args: argparse.Namespace) -> int:
    from granmix.studies.sensitivity.design import cases, load_screen, plan

    cfg = load_screen(args.config)
    if args.list:
        for c in cases(cfg):
            levels = " ".join(f"{k}={'+' if v > 0 else '-'}" for k, v in c.levels.items())
            print(f"{c.id}\tR_d={c.R_d:g}\tR_rho={c.R_rho:g}\trow={c.row}\trepeat={c.repeat}\t{levels}")
    p = plan(cfg)
    print(f"screen {cfg['name']}: {len(cfg['factors'])} factors in {cfg['runs']} rows x {len(cfg['points'])} point(s) "
          f"x {cfg['repeats']} repeat(s) = {p['runs']} chute runs, {p['particle_steps']:.3g} particle-steps "
          f"(largest run {p['largest_run']} particles), {p['core_hours']:.2f} core-hours (granmix.scenes.cost)")
    return 0


def _run(args: argparse.Namespace) -> int:
    from granmix.studies.sensitivity.design import load_screen
    from granmix.studies.sensitivity.runs import run_cases

    cfg = load_screen(args.config)
    res = run_cases(cfg, args.workdir, only=args.case or None, mpi=mpi_launcher(args.mpi, int(cfg["ranks"])),
                    liggghts=liggghts_executable(args.liggghts))
    print(f"{len(res)} screen runs finished in {args.workdir}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from granmix.studies.sensitivity.design import load_screen
    from granmix.studies.sensitivity.effects import write_report
    from granmix.studies.sensitivity.runs import collect

    cfg = load_screen(args.config)
    paths = write_report(cfg, collect(cfg, args.workdir, args.previous), args.output)
    print(paths["report"])
    return 0


def _conventions(args: argparse.Namespace) -> int:
    from granmix.studies.sensitivity.conventions import measure_conventions, write_conventions

    paths = write_conventions(measure_conventions(args.run_dirs), args.output)
    print(paths["markdown"].read_text())
    return 0


def _heap40(args: argparse.Namespace) -> int:
    from pathlib import Path

    from granmix.core.errors import ConfigError
    from granmix.core.io import make_dirs, write_text_atomic
    from granmix.studies.sensitivity.heap import grid_runs, heap_table, keep_previous

    runs: list[tuple[str, Any]] = grid_runs(args.config, args.results) if args.config else []
    for spec in args.run:
        label, sep, path = spec.partition("=")
        if not sep or not label or not path:
            raise ConfigError(f"--run {spec!r}: expected LABEL=RUN_DIR, e.g. --run plain=runs/cost/plain-...")
        runs.append((label, path))
    if args.previous:  # with an earlier table, no run measured now is fine (the table is kept as it was)
        import pandas as pd

        earlier = [c for c in pd.read_csv(args.previous, nrows=0).columns if "." in c] if Path(args.previous).exists() else []
        table = keep_previous(heap_table(runs, earlier) if runs else None, args.previous)
    else:
        table = heap_table(runs)
    out = Path(args.output)
    make_dirs(out.parent)
    write_text_atomic(out, table.to_csv(index=False, float_format="%.6g"))
    print(table.to_string(index=False))
    return 0


def register(subparsers: Any) -> None:
    """Add ``sensitivity`` with its sub-commands to the granmix command line."""
    p = subparsers.add_parser("sensitivity", help="screen the unstated modelling choices in the chute (plan, run, report) "
                               "and the analysis' conventions on finished heaps (conventions)")
    sub = p.add_subparsers(dest="sensitivity_command", required=True, metavar="STEP")

    q = sub.add_parser("plan", help="the screen's design, its runs and their estimated core-hours")
    q.add_argument("config", help="screen YAML (workflow/schemas/sensitivity.schema.yaml)")
    q.add_argument("--list", action="store_true", help="print one line per run")
    q.set_defaults(func=_plan)

    q = sub.add_parser("run", help="render and run every chute of the screen (finished runs are skipped)")
    q.add_argument("config", help="screen YAML")
    add_workdir_option(q, required=True, help_text="directory of the run directories, one per case id")
    q.add_argument("--case", action="append", default=[], metavar="ID", help="run only this case id (repeatable)")
    add_mpi_option(q)
    add_liggghts_option(q)
    q.set_defaults(func=_run)

    q = sub.add_parser("report", help="measure every finished run; write chute.csv, effects.csv and report.md")
    q.add_argument("config", help="screen YAML")
    add_workdir_option(q, required=True, help_text="the directory given to `sensitivity run`")
    q.add_argument("-o", "--output", required=True, help="report directory")
    q.add_argument("--previous", metavar="CHUTE_CSV", help="an earlier report's chute.csv: cases not finished in "
                   "the work directory take their rows from it (checked against the design)")
    q.set_defaults(func=_report)

    q = sub.add_parser("conventions", help="measure finished heap runs under the analysis' conventions varied "
                                           "(steady tolerance, later start, bins past the feed zone), no new runs")
    q.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="finished heap run directories")
    q.add_argument("-o", "--output", required=True, help="directory of conventions.csv and conventions.md")
    q.set_defaults(func=_conventions)

    q = sub.add_parser("heap40", help="one row per analysed heap run of a confirmation grid (and of --run "
                                      "directories), with the factors each varied: docs/fidelity/heap40.csv")
    q.add_argument("config", nargs="?", default=None, help="the confirmation grid YAML (workflow/config/fidelity-heap.yaml)")
    q.add_argument("--results", default="results", help="the results root the workflow wrote (default results)")
    q.add_argument("--run", action="append", default=[], metavar="LABEL=RUN_DIR",
                   help="also tabulate this analysed heap run directory under LABEL (repeatable)")
    q.add_argument("--previous", metavar="HEAP40_CSV", help="an earlier heap40.csv: its rows for runs not measured "
                   "now are kept (e.g. the committed table of a past session; may be the output itself)")
    q.add_argument("-o", "--output", required=True, help="the CSV to write")
    q.set_defaults(func=_heap40)
