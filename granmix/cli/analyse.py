"""``granmix analyse RUN_DIR``: measure a run's deposit -> metrics.json, profile.csv.

Runs serially, or under MPI (``mpiexec -n K granmix analyse ...``) with the frames shared
among the ranks; only rank 0 writes.  Outputs are written atomically (``*.in_progress``, then renamed).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

__all__ = ["register", "run"]


def register(subparsers: Any) -> None:
    """Add the ``analyse`` command to the top-level parser's subparsers."""
    p = subparsers.add_parser(
        "analyse",
        help="measure a run's deposit: xbar_l with uncertainty, profile, flowing layer",
        description=("Read a run directory's dumps and write RUN_DIR/metrics.json and "
                     "RUN_DIR/profile.csv (and kinematics.csv with --kinematics). "
                     "Under MPI (mpiexec -n K granmix analyse ...) the frames are shared among ranks; "
                     "the result is the serial one."),
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run directory (docs/run-directory.md)")
    p.add_argument("--bins", type=int, default=20, help="streamwise bins P over [0, L] (default 20)")
    p.add_argument("--threshold", type=float, default=None, metavar="M_PER_S",
                   help="speed (m/s) separating flowing from slow particles "
                        "(default: --threshold-factor * sqrt(g d_s))")
    p.add_argument("--threshold-factor", type=float, default=0.1, metavar="F",
                   help="f in the default threshold f * sqrt(g d_s) (default 0.1)")
    p.add_argument("--blocks", type=int, default=8,
                   help="time blocks for the jackknife uncertainty (default 8)")
    p.add_argument("--t-start", type=float, default=None, metavar="S",
                   help="use deposit laid down from this simulated time (s); "
                        "default: detect and exclude the start-up transient")
    p.add_argument("--t-end", type=float, default=None, metavar="S",
                   help="use deposit laid down up to this simulated time (s)")
    p.add_argument("--steady-tol", type=float, default=0.1, metavar="F",
                   help="a time window is steady when its deposit centroid lies within F of the middle "
                        "of the measured length (fraction of it; default 0.1)")
    p.add_argument("--x-start", type=float, default=0.0, metavar="M",
                   help="measure the deposit from the first bin edge at or past this streamwise position (m), "
                        "e.g. past the feed zone; xbar_l is normalised on the rest (default 0: the whole heap)")
    p.add_argument("--kinematics", action="store_true",
                   help="also write kinematics.csv: local c_l, shear rate and w_l in the flowing layer")
    p.add_argument("--dump", action="append", default=None, metavar="FILE",
                   help="read this dump file instead of RUN_DIR/post/dump.*; repeatable")
    p.add_argument("--allow-unfinished", action="store_true",
                   help="analyse a directory without run.json")
    p.add_argument("--allow-missing-frames", action="store_true",
                   help="measure the frames present when some the run must have dumped are missing or empty "
                        "(refused by default); metrics.json lists them under frames.missing")
    p.add_argument("--serial", action="store_true", help="do not use MPI even when started by an MPI launcher")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``granmix analyse``; returns the exit code."""
    from granmix.measure.deposit import analyse_run
    from granmix.measure.outputs import write_outputs
    from granmix.measure.parallel import world

    comm = world(False if args.serial else None)
    run_dir = Path(args.run_dir)
    result = analyse_run(
        run_dir, bins=args.bins, threshold=args.threshold, threshold_factor=args.threshold_factor,
        blocks=args.blocks, t_start=args.t_start, t_end=args.t_end, kinematics=args.kinematics,
        require_finished=not args.allow_unfinished, dumps=args.dump, comm=comm,
        allow_missing_frames=args.allow_missing_frames, steady_tol=args.steady_tol, x_start=args.x_start,
    )
    if result is None:
        return 0
    write_outputs(run_dir, result)
    m = result.metrics
    missing = m["frames"].get("missing") or []
    if missing:
        print(f"{run_dir}: measured without {len(missing)} frame(s) (--allow-missing-frames): "
              + ", ".join(f"{p['file']} ({p['problem']})" for p in missing[:5]) + (" ..." if len(missing) > 5 else ""))
    se = m["xbar_l_se"]
    se_text = f"{se:.4f}" if se is not None and math.isfinite(se) else "n/a"
    print(f"{run_dir}: xbar_l = {m['xbar_l']:.4f} +- {se_text} (offset {m['offset']:+.4f}, {m['class']}); "
          f"{m['deposit']['n_particles']} deposited particles, {m['frames']['n']} frames, "
          f"delta = {m['flowing_layer']['delta_m']:.4g} m; ranks {m['analysis_ranks']}")
    return 0
