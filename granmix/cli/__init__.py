"""The ``granmix`` command line: the last stage, which nothing in the package imports.

Each command group lives in its own ``granmix.cli.<group>`` module that defines
``register(subparsers)``; the commands parse arguments, call package functions and
print results. May import every stage.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from granmix.core.errors import GranmixError

#: Command modules, in the order their commands appear in ``granmix --help``.
COMMAND_MODULES: tuple[str, ...] = (
    "granmix.cli.scene",
    "granmix.cli.analyse",
    "granmix.cli.model",
    "granmix.cli.calibrate",
    "granmix.cli.stability",
    "granmix.cli.workflow",
    "granmix.cli.accuracy",
)


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with every command registered."""
    parser = argparse.ArgumentParser(
        prog="granmix",
        description="Design non-segregating granular mixtures and check them with LIGGGHTS DEM.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def _version() -> str:
    from granmix import __version__

    return __version__


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = args.func(args)
    except GranmixError as err:
        print(f"granmix {args.command}: error: {err}", file=sys.stderr)
        return 2 if isinstance(err, ValueError) else 1
    return int(result or 0)

