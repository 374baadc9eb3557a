"""Options and checks that several ``granmix`` commands share: one spelling for one concept.

- ``--coefficients NAME|FILE``: a shipped set by name or a coefficient file, default
  :data:`granmix.model.coefficients.DEFAULT_COEFFICIENTS`; the figure commands also take
  ``none`` (draw no model curve).
- ``--liggghts PATH``: the engine executable of every command that starts LIGGGHTS,
  default ``$GRANMIX_LIGGGHTS``, else ``liggghts``.
- ``--mpi LAUNCHER``: the MPI launcher of a run on more than one rank, default
  ``$GRANMIX_MPI``, else ``mpiexec`` (the grid, study and calibration files' default too).
- ``-w/--workdir DIR``: the directory a command writes its run directories under.
- Optional extras: a command that needs one (``matplotlib`` for figures) stops with one
  line saying which extra to install (:class:`MissingExtra`).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import Any

#: Environment variable naming the LIGGGHTS executable.
LIGGGHTS_ENV = "GRANMIX_LIGGGHTS"
#: The engine executable when neither ``--liggghts`` nor :data:`LIGGGHTS_ENV` is given.
DEFAULT_LIGGGHTS = "liggghts"
#: Environment variable naming the MPI launcher.
MPI_ENV = "GRANMIX_MPI"
#: The MPI launcher when neither ``--mpi`` nor :data:`MPI_ENV` is given; the same as the
#: ``mpi`` default of the grid, accuracy and calibration schemas.
DEFAULT_MPI = "mpiexec"
#: The value of ``--coefficients`` that asks a figure for no model curve.
NO_COEFFICIENTS = "none"

#: Top-level module -> the granmix extra that installs it.
EXTRAS: dict[str, str] = {
    "matplotlib": "plots",
    "pyvista": "render",
    "vtk": "render",
    "mpi4py": "mpi",
    "snakemake": "workflow",
}


class MissingExtra(Exception):
    """A command needs a module of an optional extra that is not installed.

    Parameters
    ----------
    module : str
        The top-level module that could not be imported.
    extra : str
        The granmix extra that installs it.
    """

    def __init__(self, module: str, extra: str) -> None:
        self.module = module
        self.extra = extra
        super().__init__(f"this command needs {module}, which is not installed: install granmix[{extra}] "
                         f"(pip install 'granmix[{extra}]')")


def require(module: str) -> Any:
    """Import ``module`` of an optional extra, or raise :class:`MissingExtra`."""
    try:
        return importlib.import_module(module)
    except ImportError as err:
        top = module.split(".")[0]
        raise MissingExtra(top, EXTRAS.get(top, "all")) from err


def missing_extra(err: BaseException) -> MissingExtra | None:
    """The :class:`MissingExtra` an exception stands for, or None.

    A :class:`ModuleNotFoundError` of a module that an extra installs (raised anywhere,
    e.g. by an import inside the package) is reported as that extra missing.
    """
    if isinstance(err, MissingExtra):
        return err
    if isinstance(err, ModuleNotFoundError) and err.name:
        top = err.name.split(".")[0]
        if top in EXTRAS:
            return MissingExtra(top, EXTRAS[top])
    return None


def use_agg() -> None:
    """Select matplotlib's file-only backend (no display needed); needs the plots extra."""
    require("matplotlib").use("Agg")


# ----------------------------------------------------------------------------- coefficients


def add_coefficients_option(p: argparse.ArgumentParser, *, figure: bool = False) -> None:
    """``--coefficients NAME|FILE`` with the shipped default; ``figure`` also allows ``none``."""
    from granmix.model.coefficients import DEFAULT_COEFFICIENTS

    extra = f"; '{NO_COEFFICIENTS}' draws no model curve" if figure else ""
    p.add_argument("--coefficients", default=DEFAULT_COEFFICIENTS, metavar="NAME|FILE",
                   help=f"coefficient set: the name of a shipped set ({', '.join(shipped_sets())}) or a YAML file "
                        f"(docs/coefficients.md); default {DEFAULT_COEFFICIENTS}{extra}")


def shipped_sets() -> list[str]:
    """Names of the coefficient sets that ship with granmix."""
    from granmix.model.coefficients import SHIPPED_DIR

    return sorted(p.stem for p in SHIPPED_DIR.glob("*.yaml"))


def load_coefficients_option(value: str | None, *, figure: bool = False) -> Any:
    """The set ``--coefficients`` names; None for ``none`` (figures only)."""
    from granmix.core.errors import ConfigError
    from granmix.model.coefficients import load_coefficients

    if value is None or value.strip().lower() == NO_COEFFICIENTS:
        if figure:
            return None
        raise ConfigError(f"--coefficients {value or NO_COEFFICIENTS}: this command needs a coefficient set: "
                          f"a shipped name ({', '.join(shipped_sets())}) or a file in the format of docs/coefficients.md")
    return load_coefficients(value)


# ----------------------------------------------------------------------------- engine and MPI


def add_liggghts_option(p: argparse.ArgumentParser) -> None:
    """``--liggghts PATH``: the engine executable (``$GRANMIX_LIGGGHTS``, else ``liggghts``)."""
    p.add_argument("--liggghts", default=None, metavar="PATH",
                   help=f"LIGGGHTS executable, a name on PATH or a path (default: ${LIGGGHTS_ENV}, else {DEFAULT_LIGGGHTS})")


def liggghts_executable(value: str | None) -> str:
    """The engine to start: ``--liggghts``, else ``$GRANMIX_LIGGGHTS``, else ``liggghts``."""
    return value or os.environ.get(LIGGGHTS_ENV, "").strip() or DEFAULT_LIGGGHTS


def add_mpi_option(p: argparse.ArgumentParser, default_text: str | None = None) -> None:
    """``--mpi LAUNCHER``: how a run on several ranks is started."""
    text = default_text or f"${MPI_ENV}, else {DEFAULT_MPI}; a 1-rank run starts without a launcher unless given"
    p.add_argument("--mpi", default=None, metavar="LAUNCHER",
                   help=f"MPI launcher, may carry options, e.g. 'srun' or 'mpiexec --bind-to none' (default: {text})")


def mpi_launcher(value: str | None, ranks: int) -> str | None:
    """The launcher to pass to :func:`granmix.runs.runner.run`.

    ``--mpi`` when given; else, for more than one rank, ``$GRANMIX_MPI`` or
    :data:`DEFAULT_MPI`; else None (one rank runs the engine directly).
    """
    if value:
        return value
    if ranks > 1:
        return os.environ.get(MPI_ENV, "").strip() or DEFAULT_MPI
    return None


# ----------------------------------------------------------------------------- work directory


class _Deprecated(argparse.Action):
    """An old option spelling: stores like the new one and says so once on standard error."""

    def __init__(self, option_strings: list[str], dest: str, new: str = "", **kwargs: Any) -> None:
        self.new = new
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        print(f"{parser.prog}: {option_string} is deprecated, use {self.new}", file=sys.stderr)
        setattr(namespace, self.dest, values)


def add_workdir_option(p: argparse.ArgumentParser, *, required: bool = False, default: str | None = None,
                       help_text: str = "directory of the run directories", old: str | None = None) -> None:
    """``-w/--workdir DIR``; ``old`` is a former spelling kept as a hidden, deprecated alias."""
    tail = f" (default {default})" if default is not None else ""
    p.add_argument("-w", "--workdir", required=required, default=default, metavar="DIR", help=help_text + tail)
    if old:
        p.add_argument(old, dest="workdir", action=_Deprecated, new="-w/--workdir", metavar="DIR",
                       default=argparse.SUPPRESS, help=argparse.SUPPRESS)


#: The bin-selection options of ``fit-heap`` (and ``validate``'s own fits): option, field of
#: the calibration schema's ``analysis``, what the number is.
SELECTION_OPTIONS: tuple[tuple[str, str, str], ...] = (
    ("min_solid_fraction", "--min-solid-fraction", "a bin's solid fraction"),
    ("min_shear_rate", "--min-shear-rate", "a fraction of the run's largest shear rate"),
)


def heap_selection(args: argparse.Namespace, prefix: str = "") -> dict[str, Any]:
    """The selection options given (``prefix`` before each option's name), checked against the schema's bounds.

    Raises
    ------
    ConfigError
        When a value lies outside its field's range (naming the option, the value and the range).
    """
    from granmix.core.errors import ConfigError
    from granmix.core.schema import load_schema

    fields = load_schema("calibration")["properties"]["analysis"]["properties"]
    analysis: dict[str, Any] = {}
    if getattr(args, prefix.replace("-", "_") + "flux_weights", False):
        analysis["flux_weights"] = True
    for key, option, what in SELECTION_OPTIONS:
        value = getattr(args, prefix.replace("-", "_") + key, None)
        if value is None:
            continue
        lo, hi = fields[key]["minimum"], fields[key]["maximum"]
        if not lo <= value <= hi:
            name = "--" + prefix + option[2:]
            raise ConfigError(f"{name} {value!r}: {what}, allowed {lo:g} to {hi:g} (the calibration schema's "
                              f"analysis.{key})")
        analysis[key] = value
    return analysis


def add_layer_cut_options(p: argparse.ArgumentParser, prefix: str = "", *, x_min_default: str) -> None:
    """``--{prefix}min-shear-rate``, ``--{prefix}flux-weights`` and ``--{prefix}x-min``: which
    heap-layer bins a fit takes and how it weights them.

    Read back by :func:`heap_selection` (the shear-rate floor, the flux weights) and as ``args.<prefix>x_min``
    (m; ``None`` for the default, which ``x_min_default`` describes).
    """
    p.add_argument(f"--{prefix}min-shear-rate", type=float, default=None, metavar="F",
                   help="fit only the bins sheared at least this fraction of their run's largest shear rate (default: "
                        "the calibration schema's 0.1; higher keeps the fast top of the layer, where the flux is)")
    p.add_argument(f"--{prefix}flux-weights", action="store_true",
                   help="weight each bin by its share of the along-surface flux as well as by its error (default: "
                        "by its error alone)")
    p.add_argument(f"--{prefix}x-min", type=float, default=None, metavar="M",
                   help=f"fit only the along-surface bins that start at least M metres from the feed wall (default: "
                        f"{x_min_default}, where the feed lands; 0 keeps every bin)")
