"""The ``granmix`` command line: the last stage, which nothing in the package imports.

Each command group lives in its own ``granmix.cli.<group>`` module that defines
``register(subparsers)``; the commands parse arguments, call package functions and
print results. May import every stage.

Errors (docs/errors.md): a granmix error prints one paragraph, ``granmix COMMAND:
error: ...``, and exits with its code (:func:`granmix.core.errors.exit_code`: 2 refused
input, 1 failed simulation, 3 storage fault); an :class:`OSError` that no layer turned
into a :class:`~granmix.core.errors.StorageError` is reported the same way (exit 3); any
other exception is a bug: one line, exit 4. The traceback is printed only with
``granmix --debug ...`` or ``GRANMIX_DEBUG=1``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback
from collections.abc import Sequence

from granmix.core.errors import GranmixError, exit_code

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
    parser.add_argument("--debug", action="store_true",
                        help="print the Python traceback of an error (also GRANMIX_DEBUG=1)")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def _version() -> str:
    from granmix import __version__

    return __version__


def debug_requested(flag: bool = False) -> bool:
    """Whether tracebacks are wanted: ``--debug`` or ``GRANMIX_DEBUG`` set to anything but ``""``/``0``."""
    return flag or os.environ.get("GRANMIX_DEBUG", "").strip() not in ("", "0")


def error_message(command: str, err: BaseException, debug: bool = False) -> str:
    """The paragraph ``granmix`` prints for ``err`` raised by ``command``."""
    if isinstance(err, GranmixError):
        return f"granmix {command}: error: {err}"
    if isinstance(err, OSError):
        from granmix.core.io import storage_error

        if err.filename:
            text = storage_error(err, err.filename, "access", "not known to granmix; look at the path named")
        else:
            text = storage_error(err, None, "write or read a file", "not known to granmix, which did not say "
                                 "which file it was using (a gap to report)")
        return f"granmix {command}: error: {text}"
    hint = "" if debug else "; run with --debug for the traceback"
    return (f"granmix {command}: internal error (a bug in granmix, please report it): "
            f"{type(err).__name__}: {err}{hint}")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the process exit code (docs/errors.md)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = debug_requested(args.debug)
    try:
        result = args.func(args)
    except KeyboardInterrupt:
        print(f"granmix {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # noqa: BLE001 - the command line's last line of defence
        if debug:
            traceback.print_exc(file=sys.stderr)
        print(error_message(args.command, err, debug), file=sys.stderr)
        return exit_code(err)
    return int(result or 0)

