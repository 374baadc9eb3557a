"""``granmix render`` and ``granmix run``."""

from __future__ import annotations

import argparse
from typing import Any

from granmix.cli.common import add_liggghts_option, add_mpi_option, liggghts_executable, mpi_launcher


def _parse_set(items: list[str]) -> dict[str, Any]:
    """Turn ``["species.R_d=2", ...]`` into a nested override mapping.

    Values are read as the scene files are (:func:`granmix.core.schema.parse_value`):
    ``contacts.t_c=5e-4`` is a number.
    """
    from granmix.core.errors import ConfigError
    from granmix.core.schema import parse_value

    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected FIELD.PATH=VALUE, e.g. species.R_d=2")
        key, raw = item.split("=", 1)
        node = out
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = parse_value(raw, source=f"--set {item}")
    return out


def _render(args: argparse.Namespace) -> int:
    from granmix.runs.rundir import render

    out = render(args.scene, args.output, overrides=_parse_set(args.set))
    print(out)
    _report_contact_delivery(out)
    return 0


def _report_contact_delivery(out: Any) -> None:
    """Say on stderr what the scene's contacts deliver at its time step (stdout stays the path)."""
    import sys

    from granmix.runs.rundir import load_run

    scene, derived = load_run(out)
    d, con = derived.get("contact_delivery"), scene["contacts"]
    if not d:
        return
    print(f"contacts at N = t_c/dt = {d['steps_per_collision']} (every type pair and the walls): t_c delivered "
          f"{d['t_c_s']:.4g} s ({d['t_c_s'] / con['t_c'] - 1:+.1%}), e delivered {d['restitution']:.4g} on average over "
          f"contact phases ({d['restitution'] / con['restitution'] - 1:+.1%}), {d['restitution_worst_phase']:.4g} at the "
          f"worst phase; built from e = {d['input_restitution']:.4g} (contacts.restitution_target: {d['target']})",
          file=sys.stderr)


def _run(args: argparse.Namespace) -> int:
    from granmix.measure.control import controller_for
    from granmix.runs.runner import run

    result = run(args.run_dir, ranks=args.ranks, mpi=mpi_launcher(args.mpi, args.ranks),
                 liggghts=liggghts_executable(args.liggghts), progress=not args.no_progress,
                 controller=controller_for(args.run_dir))
    print(f"{args.run_dir}: finished {result['steps']} steps in {result['wall_time_s']:.1f} s on {result['ranks']} rank(s)")
    retirements = [c for c in result.get("control", []) if "retired" in c]
    if retirements:
        last = retirements[-1]
        print(f"  {sum(c['retired'] for c in retirements)} particles retired; at the last retirement (step "
              f"{last['step']}) {last['held']} held, {last['in_simulation']} in the simulation")
    if "stopped" in result:
        print(f"  stopped itself at {result['stopped']['time_s']:.4g} s: {result['stopped']['reason']}")
    return 0


def register(subparsers: Any) -> None:
    """Add ``render`` and ``run`` to the granmix command line."""
    p = subparsers.add_parser("render", help="validate a scene and write its LIGGGHTS run directory")
    p.add_argument("scene", help="a preset (paper, demo, tiny) or a scene YAML file")
    p.add_argument("-o", "--output", required=True, metavar="RUN_DIR", help="run directory to write (docs/run-directory.md)")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="override a field, e.g. species.R_rho=2 (repeatable)")
    p.set_defaults(func=_render)

    p = subparsers.add_parser("run", help="run LIGGGHTS in a run directory (resumes from the newest restart file)")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run directory written by `granmix render` or `granmix case`")
    p.add_argument("--ranks", type=int, default=1, help="number of MPI ranks (default 1)")
    add_mpi_option(p)
    add_liggghts_option(p)
    p.add_argument("--no-progress", action="store_true", help="do not draw the progress bar")
    p.set_defaults(func=_run)
