"""The segregation-velocity model of physics brief §3, vectorised over numpy arrays.

    w_l = gamma_dot * d_s * (1 - c_l) * (C_1 + C_2 * c_l)

with ``C_1, C_2`` from a :class:`~granmix.model.coefficients.CoefficientSet`.  The
equilibrium concentration is ``c_l,eq = -C_1 / C_2`` where it lies in ``(0, 1)``.

Classification
--------------
At a concentration ``c_l`` a mixture is ``"rising"`` (large particles move up),
``"sinking"`` or ``"mixed"``.  It is mixed when the dimensionless segregation velocity
``|w_l / (gamma_dot d_s)| = |(1 - c_l)(C_1 + C_2 c_l)|`` is at most
:data:`MIXED_TOLERANCE` (1e-3 by default, about 1 % of the size-only value
``0.26 ln 1.5`` for ``R_d = 1.5``).  Because of the ``(1 - c_l)`` factor, nearly pure
large-particle mixtures are classed mixed too.

A pair ``(R_d, R_rho)`` is ``"bidirectional"`` when ``c_l,eq`` exists in ``(0, 1)``,
otherwise ``"rising"`` or ``"sinking"`` for all ``c_l`` (uni-directional), or
``"neutral"`` when ``C_1 = C_2 = 0``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from granmix.core.errors import ModelError

if TYPE_CHECKING:  # pragma: no cover
    from granmix.model.coefficients import CoefficientSet

#: Largest ``|w_l / (gamma_dot d_s)|`` still classed as "mixed".
MIXED_TOLERANCE = 1e-3
#: Direction labels at a concentration.
DIRECTIONS = ("rising", "mixed", "sinking")
#: Pair classes.
PAIR_CLASSES = ("bidirectional", "rising", "sinking", "neutral")


def _check_c(c_l: np.ndarray | float, where: str) -> np.ndarray:
    c = np.asarray(c_l, dtype=float)
    bad = ~np.isfinite(c) | (c < 0.0) | (c > 1.0)
    if np.any(bad):
        raise ModelError(f"{where}: c_l must lie in [0, 1]; got {c[bad].ravel()[0]!r}")
    return c


def dimensionless_velocity(
    c_l: np.ndarray | float, R_d: np.ndarray | float, R_rho: np.ndarray | float, coefficients: CoefficientSet, warn: bool = True
) -> np.ndarray:
    """``w_l / (gamma_dot d_s) = (1 - c_l)(C_1 + C_2 c_l)`` (dimensionless, broadcast shapes).

    Parameters
    ----------
    c_l : array_like
        Large-particle volume concentration in ``[0, 1]``.
    R_d, R_rho : array_like
        Size ratio (>= 1) and density ratio (> 0).
    coefficients : CoefficientSet
        Source of ``C_1`` and ``C_2``.
    warn : bool
        Warn outside the validity range.
    """
    c = _check_c(c_l, "model")
    C1, C2 = coefficients.evaluate(R_d, R_rho, c_l=c, warn=warn)
    return (1.0 - c) * (C1 + C2 * c)


def segregation_velocity(
    c_l: np.ndarray | float,
    gamma_dot: np.ndarray | float,
    R_d: np.ndarray | float,
    R_rho: np.ndarray | float,
    d_s: np.ndarray | float,
    coefficients: CoefficientSet,
    warn: bool = True,
) -> np.ndarray:
    """Segregation velocity of the large particles relative to the bulk, positive upward.

    Parameters
    ----------
    c_l : array_like
        Large-particle volume concentration in ``[0, 1]``.
    gamma_dot : array_like
        Local shear rate, 1/s (>= 0).
    R_d, R_rho : array_like
        Size ratio ``d_l/d_s`` (>= 1) and density ratio ``rho_l/rho_s`` (> 0).
    d_s : array_like
        Small-particle diameter, m (> 0).
    coefficients : CoefficientSet
        Source of ``C_1`` and ``C_2``.
    warn : bool
        Warn outside the validity range.

    Returns
    -------
    ndarray
        ``w_l``, m/s, the broadcast shape of the inputs.

    Examples
    --------
    >>> from granmix.model.coefficients import CoefficientSet
    >>> cs = CoefficientSet.constant(-0.1, 0.5)
    >>> float(segregation_velocity(0.2, 10.0, 1.5, 2.0, 0.002, cs))
    0.0
    """
    g = np.asarray(gamma_dot, dtype=float)
    d = np.asarray(d_s, dtype=float)
    if np.any(~np.isfinite(g) | (g < 0.0)):
        raise ModelError(f"model: gamma_dot must be a finite shear rate >= 0 (1/s); got {g[~np.isfinite(g) | (g < 0)].ravel()[0]!r}")
    if np.any(~np.isfinite(d) | (d <= 0.0)):
        raise ModelError(f"model: d_s must be a positive diameter (m); got {d[~np.isfinite(d) | (d <= 0)].ravel()[0]!r}")
    return g * d * dimensionless_velocity(c_l, R_d, R_rho, coefficients, warn=warn)


def equilibrium_ratio(
    R_d: np.ndarray | float, R_rho: np.ndarray | float, coefficients: CoefficientSet, warn: bool = True
) -> np.ndarray:
    """``-C_1 / C_2`` without restriction to ``(0, 1)`` (``+-inf`` or NaN where ``C_2 = 0``)."""
    C1, C2 = coefficients.evaluate(R_d, R_rho, warn=warn)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(-C1 / C2)


def equilibrium_concentration(
    R_d: np.ndarray | float, R_rho: np.ndarray | float, coefficients: CoefficientSet, warn: bool = True
) -> np.ndarray:
    """Equilibrium concentration ``c_l,eq = -C_1 / C_2`` where it lies in ``(0, 1)``, else NaN.

    Parameters
    ----------
    R_d, R_rho : array_like
        Size ratio (>= 1) and density ratio (> 0).
    coefficients : CoefficientSet
        Source of ``C_1`` and ``C_2``.
    warn : bool
        Warn outside the validity range.

    Returns
    -------
    ndarray
        ``c_l,eq`` (volume fraction), NaN for uni-directional or neutral pairs.

    Examples
    --------
    >>> from granmix.model.coefficients import CoefficientSet
    >>> float(equilibrium_concentration(1.5, 2.0, CoefficientSet.constant(-0.1, 0.5)))
    0.2
    """
    r = equilibrium_ratio(R_d, R_rho, coefficients, warn=warn)
    return np.where((r > 0.0) & (r < 1.0), r, np.nan)


def classify_direction(
    c_l: np.ndarray | float,
    R_d: np.ndarray | float,
    R_rho: np.ndarray | float,
    coefficients: CoefficientSet,
    tol: float = MIXED_TOLERANCE,
    warn: bool = True,
) -> np.ndarray:
    """Direction of the large particles at ``c_l``: ``"rising"``, ``"sinking"`` or ``"mixed"``.

    Parameters
    ----------
    c_l : array_like
        Large-particle volume concentration in ``[0, 1]``.
    R_d, R_rho : array_like
        Size ratio (>= 1) and density ratio (> 0).
    coefficients : CoefficientSet
        Source of ``C_1`` and ``C_2``.
    tol : float
        Largest ``|w_l/(gamma_dot d_s)|`` classed as mixed (dimensionless, >= 0).
    warn : bool
        Warn outside the validity range.

    Returns
    -------
    ndarray of str
        One label per broadcast point.
    """
    if not (np.isfinite(tol) and tol >= 0.0):
        raise ModelError(f"model: the mixed tolerance must be a finite number >= 0; got {tol!r}")
    v = dimensionless_velocity(c_l, R_d, R_rho, coefficients, warn=warn)
    return np.where(np.abs(v) <= tol, "mixed", np.where(v > 0.0, "rising", "sinking"))


def classify_pair(
    R_d: np.ndarray | float, R_rho: np.ndarray | float, coefficients: CoefficientSet, warn: bool = True
) -> np.ndarray:
    """Class of a particle pair over all concentrations.

    ``"bidirectional"`` when ``c_l,eq`` exists in ``(0, 1)``; otherwise the sign of
    ``C_1 + C_2 c_l``, constant on ``(0, 1)``, gives ``"rising"`` or ``"sinking"``
    (uni-directional); ``"neutral"`` when ``C_1 = C_2 = 0``.

    Parameters
    ----------
    R_d, R_rho : array_like
        Size ratio (>= 1) and density ratio (> 0).
    coefficients : CoefficientSet
        Source of ``C_1`` and ``C_2``.
    warn : bool
        Warn outside the validity range.

    Returns
    -------
    ndarray of str
    """
    C1, C2 = coefficients.evaluate(R_d, R_rho, warn=warn)
    mid = C1 + 0.5 * C2  # the sign of the linear factor on (0, 1) when it has no root there
    with np.errstate(divide="ignore", invalid="ignore"):
        r = -C1 / C2
    bidir = (C2 != 0.0) & (r > 0.0) & (r < 1.0)
    out = np.where(mid > 0.0, "rising", np.where(mid < 0.0, "sinking", "neutral"))
    # C_1 + C_2/2 == 0 with C_2 != 0 means c_eq = 1/2, already bidirectional
    return np.where(bidir, "bidirectional", out).astype("<U13")


def equilibrium_orientation(
    R_d: np.ndarray | float, R_rho: np.ndarray | float, coefficients: CoefficientSet, warn: bool = True
) -> np.ndarray:
    """For bidirectional pairs, whether large particles rise above ``c_l,eq`` (``C_2 > 0``).

    The source study found large particles rise where ``c_l > c_l,eq`` (physics
    brief §3); a fitted set may contradict it, and this reports it per point:
    ``"rise-above"`` (``C_2 > 0``), ``"sink-above"`` (``C_2 < 0``) or ``""`` where
    there is no equilibrium.
    """
    C1, C2 = coefficients.evaluate(R_d, R_rho, warn=warn)
    ceq = equilibrium_concentration(R_d, R_rho, coefficients, warn=False)
    return np.where(np.isnan(ceq), "", np.where(C2 > 0.0, "rise-above", "sink-above"))
