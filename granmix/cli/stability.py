"""``granmix check-stability [--quick] -o DIR``: run the stability battery.

Runs the fixed list of stiff and extreme heap scenes of :func:`granmix.studies.stability.cases.battery`
(one LIGGGHTS rank each), prints one line per case as it finishes and the Markdown
table at the end, and writes ``DIR/battery.csv`` and ``DIR/battery.md``. The exit code
is 0 whatever the verdicts: failing rows are the battery's findings, not errors.
"""

from __future__ import annotations

import argparse
import math
import shutil
import tempfile
from pathlib import Path
from typing import Any

from granmix.cli.common import add_liggghts_option, add_workdir_option, liggghts_executable

__all__ = ["register", "run"]


def register(subparsers: Any) -> None:
    """Add the ``check-stability`` command to the top-level parser's subparsers."""
    p = subparsers.add_parser(
        "check-stability",
        help="run the stability battery (stiff and extreme tiny heaps) and write its pass/fail table",
        description=("Run short tiny-scale heaps with the time step, collision time, size and density "
                     "ratios, feed and gap pushed to and past their limits; measure overlaps, energy, "
                     "lost particles, dangerous builds and feed shortfall; write DIR/battery.csv and "
                     "DIR/battery.md. The battery's scenes are fixed; no scene file is read."),
    )
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="directory for battery.csv and battery.md")
    p.add_argument("--quick", action="store_true", help="only the quick subset (three short cases, no collision sweep; for CI)")
    add_workdir_option(p, help_text="keep the run directories here (default: a temporary directory, removed afterwards)")
    add_liggghts_option(p)
    p.set_defaults(func=run)


def _line(row: dict[str, Any]) -> str:
    def pct(v: float) -> str:
        return "n/a" if isinstance(v, float) and math.isnan(v) else f"{100 * v:.2f} %"

    text = (f"{row['case']:<16} {row['verdict']:<4}  pair {pct(row['pair_overlap'])}, wall {pct(row['wall_overlap'])}, "
            f"E {row['energy_ratio']:.3f}, v {row['speed_ratio']:.2f}, {row['particles']} particles, "
            f"{row['wall_time_s']:.1f} s")
    if row["reasons"]:
        text += f"  [{row['reasons']}]"
    return text


def run(args: argparse.Namespace) -> int:
    """Entry point of ``granmix check-stability``; returns the exit code."""
    from granmix.studies.stability.cases import battery
    from granmix.studies.stability.collision import collision_sweep
    from granmix.studies.stability.report import write_tables
    from granmix.studies.stability.run import run_battery

    cases = battery(quick=args.quick)
    liggghts = liggghts_executable(args.liggghts)
    command = "granmix check-stability" + (" --quick" if args.quick else "") + f" -o {args.output}"
    tmp = None
    if args.workdir is None:
        tmp = tempfile.mkdtemp(prefix="granmix-stability-")
        workdir = Path(tmp)
    else:
        workdir = Path(args.workdir)
    try:
        table = run_battery(cases, workdir, liggghts=liggghts, progress=lambda row: print(_line(row), flush=True))
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    collisions = None
    if not args.quick:
        print("binary collisions against N ...", flush=True)
        collisions = collision_sweep(liggghts=liggghts)
    paths = write_tables(table, args.output, command=command, collisions=collisions)
    # Print what was written, so the figures on screen are those of battery.md.
    print()
    print(paths[-1].read_text(), end="")
    failed = int((table["verdict"] == "fail").sum())
    print(f"\n{len(table)} cases, {len(table) - failed} pass, {failed} fail; wrote {', '.join(map(str, paths))}")
    return 0
