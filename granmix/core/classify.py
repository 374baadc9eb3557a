"""One rule that turns a centroid offset and its uncertainty into a class.

A class is claimed only where the uncertainty allows it (``z`` standard errors, 2 by
default, against the mixed band ``b`` of 0.015):

- ``rising`` / ``sinking`` where ``|offset| - z se > b``;
- ``mixed`` where ``|offset| + z se <= b``;
- otherwise ``undecided (leans rising)``, ``undecided (leans mixed)`` or
  ``undecided (leans sinking)``, the side the offset itself is on;
- ``undefined (no large particles)`` where the offset does not exist.

A prediction without an uncertainty (the continuum model) passes ``se = 0``; a DEM
value whose uncertainty could not be measured passes ``None`` or NaN and is never
decided.

Examples
--------
>>> classify_offset(0.021, 0.017)
'undecided (leans rising)'
>>> classify_offset(0.119, 0.029)
'rising'
>>> classify_offset(-0.002, 0.004)
'mixed'
>>> classify_offset(0.004, None)
'undecided (leans mixed)'
>>> classify_offset(None, None)
'undefined (no large particles)'
>>> class_kind('undecided (leans sinking)')
'undecided'
"""

from __future__ import annotations

import math

from granmix.core.constants import CLASS_Z, MIXED_BAND

#: The decided classes.
DECIDED: tuple[str, ...] = ("rising", "mixed", "sinking")
#: Every kind a class label can be of (:func:`class_kind`).
KINDS: tuple[str, ...] = ("rising", "mixed", "sinking", "undecided", "undefined")
#: The label of a deposit without large particles.
UNDEFINED = "undefined (no large particles)"


def _finite(value: float | None) -> bool:
    return value is not None and isinstance(value, (int, float)) and math.isfinite(value)


def side(offset: float, band: float = MIXED_BAND) -> str:
    """The side of the band the offset itself is on: ``rising``, ``mixed`` or ``sinking``.

    >>> side(0.02), side(-0.01), side(-0.3)
    ('rising', 'mixed', 'sinking')
    """
    if abs(offset) <= band:
        return "mixed"
    return "rising" if offset > 0 else "sinking"


def classify_offset(
    offset: float | None, se: float | None, *, band: float = MIXED_BAND, z: float = CLASS_Z
) -> str:
    """Class of a centroid offset ``xbar_l - 0.5`` with standard error ``se``.

    Parameters
    ----------
    offset : float or None
        The offset (dimensionless); ``None`` or NaN where the deposit holds no large particles.
    se : float or None
        Its standard error (dimensionless); ``0`` for an exact value, ``None`` or NaN
        where it is unknown (then nothing is decided).
    band : float
        Half-width of the mixed band (dimensionless), 0.015 by default.
    z : float
        Number of standard errors a decision needs, 2 by default.

    Returns
    -------
    str
        One of ``rising``, ``mixed``, ``sinking``, ``undecided (leans ...)`` or
        ``undefined (no large particles)``.
    """
    if offset is None or not _finite(offset):
        return UNDEFINED
    lean = side(offset, band)
    if se is None or not _finite(se) or se < 0:
        return f"undecided (leans {lean})"
    if abs(offset) - z * se > band:
        return lean
    if abs(offset) + z * se <= band:
        return "mixed"
    return f"undecided (leans {lean})"


def class_kind(label: str) -> str:
    """The kind of a class label (one of :data:`KINDS`), for markers and counts."""
    for kind in KINDS:
        if label.startswith(kind):
            return kind
    raise ValueError(f"class label {label!r} is not one granmix writes (kinds: {', '.join(KINDS)})")
