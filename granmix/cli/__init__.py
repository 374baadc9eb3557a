"""The ``granmix`` command line: the last stage, which nothing in the package imports.

Each command group lives in its own ``granmix.cli.<group>`` module that defines
``register(subparsers)``; the commands parse arguments, call package functions and
print results. May import every stage.

Errors (docs/errors.md): a granmix error prints one paragraph, ``granmix COMMAND:
error: ...``, and exits with its code (:func:`granmix.core.errors.exit_code`: 2 refused
input, 1 failed simulation, 3 storage fault); an :class:`OSError` that no layer turned
into a :class:`~granmix.core.errors.StorageError` is reported the same way (exit 3); any
other exception is a bug: one line, exit 4. The traceback is printed only with
``granmix --debug ...`` or ``GRANMIX_DEBUG=1``. The paragraph names the whole command
(``granmix figure offset-map: error: ...``) once: a message that itself starts with the
command's name has it removed. A command that needs an optional extra which is not
installed says in one line which one (``install granmix[plots]``) and exits with 2.

Former names stay usable for a while and say so on standard error: ``summarize`` (now
``summarise``), ``plot`` (now ``figure``) and ``accuracy --root`` (now ``--workdir``).
Options that several commands share are in :mod:`granmix.cli.common`.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback
from collections.abc import Sequence

from granmix.cli.common import missing_extra
from granmix.core.errors import GranmixError, exit_code

#: Command modules, in the order their commands appear in ``granmix --help``.
COMMAND_MODULES: tuple[str, ...] = (
    "granmix.cli.scene",
    "granmix.cli.analyse",
    "granmix.cli.model",
    "granmix.cli.figure",
    "granmix.cli.calibrate",
    "granmix.cli.sensitivity",
    "granmix.cli.validate",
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
    _name_commands(parser)
    return parser


#: Former command names -> the names that replace them.
DEPRECATED_COMMANDS: dict[str, str] = {"summarize": "summarise", "plot": "figure"}


def _name_commands(parser: argparse.ArgumentParser) -> None:
    """Give every (sub)command parser the default ``_command_name``: its words after ``granmix``."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in {id(p): p for p in action.choices.values()}.values():
                sub.set_defaults(_command_name=sub.prog.split(" ", 1)[1])
                _name_commands(sub)


def _version() -> str:
    from granmix import __version__

    return __version__


def debug_requested(flag: bool = False) -> bool:
    """Whether tracebacks are wanted: ``--debug`` or ``GRANMIX_DEBUG`` set to anything but ``""``/``0``."""
    return flag or os.environ.get("GRANMIX_DEBUG", "").strip() not in ("", "0")


def _without_prefix(text: str, command: str, argv: Sequence[str] = ()) -> str:
    """``text`` less a leading ``granmix COMMAND:`` or command word the paragraph already names.

    A bare word (``design: ...``, as the model's own messages start) is removed only when it
    is one of the command's words and was not also given as an argument (then it may be a
    path, as in ``granmix run run``).

    >>> _without_prefix("design: R_d must be >= 1", "design", ["design", "--R-d", "0.5"])
    'R_d must be >= 1'
    >>> _without_prefix("run: no scene.json", "run", ["run", "run"])
    'run: no scene.json'
    """
    words = command.split()
    prefixes = [f"granmix {' '.join(words[:k])}: " for k in range(len(words), 0, -1)]
    prefixes += [f"{w}: " for w in reversed(words) if list(argv).count(w) <= words.count(w)]
    for prefix in prefixes:
        if text.startswith(prefix):
            return text[len(prefix):]
    return text


def error_message(command: str, err: BaseException, debug: bool = False, argv: Sequence[str] = ()) -> str:
    """The paragraph ``granmix`` prints for ``err`` raised by ``command`` (e.g. ``"figure offset-map"``)."""
    extra = missing_extra(err)
    if extra is not None:
        return f"granmix {command}: error: {extra}"
    if isinstance(err, GranmixError):
        return f"granmix {command}: error: {_without_prefix(str(err), command, argv)}"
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
    words = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(words)
    debug = debug_requested(args.debug)
    command = getattr(args, "_command_name", args.command)
    if args.command in DEPRECATED_COMMANDS:
        print(f"granmix {args.command}: deprecated name, use `granmix {DEPRECATED_COMMANDS[args.command]}`",
              file=sys.stderr)
    try:
        result = args.func(args)
    except KeyboardInterrupt:
        print(f"granmix {command}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # noqa: BLE001 - the command line's last line of defence
        if debug:
            traceback.print_exc(file=sys.stderr)
        print(error_message(command, err, debug, words), file=sys.stderr)
        return 2 if missing_extra(err) is not None else exit_code(err)
    return int(result or 0)

