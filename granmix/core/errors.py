"""Exceptions raised by granmix.

Every error derives from :class:`GranmixError` and from the builtin that matches
its meaning, so callers may catch either.  Messages name the file, the field (or
line) and the offending value together with what is allowed.
"""

from __future__ import annotations


class GranmixError(Exception):
    """Base class of all granmix errors."""


class ConfigError(GranmixError, ValueError):
    """A scene, grid or coefficient file holds a value that is not allowed."""


class DumpFormatError(GranmixError, ValueError):
    """A LIGGGHTS dump file is truncated, malformed or lacks a needed column."""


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


class ValidityRangeWarning(UserWarning):
    """A coefficient set was evaluated outside the range it was calibrated on."""


class SoftContactWarning(UserWarning):
    """A scene's contacts are soft enough for deep overlaps (stability battery: warn).

    The run is numerically stable, but heavy particles landing on light ones overlap
    them by more than the battery's 10 % of the smallest diameter; a shorter ``t_c``
    cures it.
    """
