"""Exceptions raised by granmix.

Every error derives from :class:`GranmixError` and from the builtin that matches
its meaning, so callers may catch either.  Messages name the file, the field (or
line) and the offending value together with what is allowed.

The ``granmix`` command turns each into one paragraph on standard error and an exit
code (:func:`exit_code`; docs/errors.md):

- 2: refused input: :class:`ConfigError`, :class:`DumpFormatError` (and
  :class:`DumpSequenceError`), :class:`AnalysisError`, :class:`ModelError`;
- 1: a failed simulation (:class:`SimulationError`) and any other :class:`GranmixError`;
- 3: a storage fault (:class:`StorageError`, or any :class:`OSError`): read-only file
  system, full disk, permission denied;
- 4: an unexpected exception, i.e. a bug in granmix.

>>> exit_code(ConfigError("x")), exit_code(StorageError("y")), exit_code(SimulationError("z"))
(2, 3, 1)
"""

from __future__ import annotations

import os


class GranmixError(Exception):
    """Base class of all granmix errors."""


class ConfigError(GranmixError, ValueError):
    """A scene, grid or coefficient file holds a value that is not allowed."""


class DumpFormatError(GranmixError, ValueError):
    """A LIGGGHTS dump file is truncated, malformed or lacks a needed column."""


class DumpSequenceError(DumpFormatError):
    """A run's dump sequence has a gap, an empty file or frames out of order.

    ``problems`` lists one entry per defect (``step``, ``file``, ``problem``), the
    form ``metrics.json`` records under ``frames.missing`` when they are accepted.
    """

    def __init__(self, message: str, problems: list[dict[str, object]] | None = None) -> None:
        self.problems = list(problems or [])
        super().__init__(message)


class StorageError(GranmixError, OSError):
    """The file system refused a read or a write: read-only, full, permission denied.

    The message is one paragraph naming the path, the operation and what is left on
    disk; ``errno``, ``strerror`` and ``filename`` are those of the :class:`OSError`
    behind it, so ``except OSError`` still catches it.

    Parameters
    ----------
    message : str
        The whole paragraph.
    path : str, optional
        The file or directory concerned.
    errno : int, optional
        The error number (``errno.ENOSPC``, ``errno.EROFS``, ...).
    left : str, optional
        What is left on disk (the end of the message), kept for callers that add to it.
    """

    def __init__(self, message: str, path: str | None = None, errno: int | None = None, left: str = "") -> None:
        super().__init__(message)
        self.message = message
        self.left = left
        self.errno = errno  # type: ignore[misc]
        self.strerror = os.strerror(errno) if errno is not None else None  # type: ignore[misc]
        self.filename = path

    def __str__(self) -> str:
        return self.message


class StoragePathNotFound(StorageError, FileNotFoundError):
    """A :class:`StorageError` for a directory that does not exist (``ENOENT``)."""


class SimulationError(GranmixError, RuntimeError):
    """A LIGGGHTS run failed; the message carries the tail of its log."""

    def __init__(self, message: str, log_tail: str = "") -> None:
        self.log_tail = log_tail
        text = message if not log_tail else f"{message}\n--- last lines of the LIGGGHTS log ---\n{log_tail}"
        super().__init__(text)


class AnalysisError(GranmixError, ValueError):
    """Input data do not allow the requested measurement."""


class ModelError(GranmixError, ValueError):
    """The segregation model was asked for something outside its domain."""


def exit_code(err: BaseException) -> int:
    """The ``granmix`` exit code for an exception (see the table in the module docstring)."""
    if isinstance(err, StorageError):
        return 3
    if isinstance(err, GranmixError):
        return 2 if isinstance(err, ValueError) else 1
    if isinstance(err, OSError):
        return 3
    return 4


class ValidityRangeWarning(UserWarning):
    """A coefficient set was evaluated outside the range it was calibrated on."""


class SoftContactWarning(UserWarning):
    """A scene's contacts are soft enough for deep overlaps (stability battery: warn).

    The run is numerically stable, but heavy particles landing on light ones overlap
    them by more than the battery's 10 % of the smallest diameter; a shorter ``t_c``
    cures it.
    """
