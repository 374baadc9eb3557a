"""Mixture design: inverting the segregation model, and how robust a design is.

Three inversions of ``c_l,eq(R_d, R_rho) = c_l`` (physics brief §3), each found as
the roots of ``g = C_1 + C_2 c_l`` (zero exactly where ``w_l`` vanishes at ``c_l``)
along one ratio with the other fixed:

* :func:`size_ratio_for` -- given ``R_rho`` and ``c_l``, every ``R_d`` in range;
* :func:`equilibrium_for` -- given ``R_d`` and ``R_rho``, ``c_l,eq`` and the directions;
* :func:`density_ratio_for` -- given ``R_d`` and ``c_l``, every ``R_rho`` in range.

Roots are bracketed by scanning ``g`` on :data:`N_SCAN` points uniform in the
logarithm of the searched ratio and refined by :func:`scipy.optimize.brentq`.  A
root at which ``g`` touches zero without changing sign is not bracketed; the scan
would have to land on it.  At ``c_l = 0`` and ``c_l = 1`` the roots are the
``c_l,eq = 0`` (``C_1 = 0``) and ``c_l,eq = 1`` (``C_1 + C_2 = 0``) boundaries of the
uni-directional regions.

:func:`robustness_band` asks the continuum heap model (:mod:`granmix.model.continuum`)
how far the feed ``c_l`` may drift from a design before the predicted
``|xbar_l - 0.5|`` leaves :data:`MIXED_BAND` (0.015, physics brief §5).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from granmix.core.constants import MIXED_BAND
from granmix.core.errors import ModelError
from granmix.model.segregation import classify_direction, classify_pair, equilibrium_ratio

if TYPE_CHECKING:  # pragma: no cover
    from granmix.model.coefficients import CoefficientSet

#: Points of the bracketing scan.
N_SCAN = 400
#: Search range of ``R_d`` when the coefficient set's validity is unbounded.
DEFAULT_R_D_RANGE = (1.0, 3.0)
#: Search range of ``R_rho`` when the coefficient set's validity is unbounded.
DEFAULT_R_RHO_RANGE = (0.1, 10.0)


@dataclass(frozen=True)
class Inversion:
    """Solutions of one design inversion.

    Attributes
    ----------
    quantity : str
        ``"R_d"`` or ``"R_rho"``: the ratio solved for.
    solutions : ndarray
        Every root found in ``search_range``, increasing (may be empty).
    search_range : tuple of float
        The interval searched.
    fixed : dict
        The given values (``R_rho`` or ``R_d``, and ``c_l``).
    reason : str or None
        Why there is no solution, when there is none.
    orientation : ndarray of str
        Per solution, ``"rise-above"`` when large particles rise for ``c_l`` above the
        equilibrium (``C_2 > 0``, as the source study found), ``"sink-above"`` otherwise.
    outside_validity : bool
        Whether the search reached outside the coefficient set's validity range.
    """

    quantity: str
    solutions: np.ndarray
    search_range: tuple[float, float]
    fixed: dict[str, float]
    reason: str | None
    orientation: np.ndarray
    outside_validity: bool


@dataclass(frozen=True)
class Equilibrium:
    """``c_l,eq`` and directions of one pair (result of :func:`equilibrium_for`).

    Attributes
    ----------
    R_d, R_rho : float
        The pair.
    c_eq : float
        Equilibrium concentration in ``(0, 1)``, NaN when there is none.
    ratio : float
        ``-C_1/C_2`` unrestricted (where it is outside ``(0, 1)`` the pair is uni-directional).
    pair_class : str
        ``"bidirectional"``, ``"rising"``, ``"sinking"`` or ``"neutral"``.
    direction : str or None
        Direction at the requested ``c_l`` (``"rising"``, ``"mixed"``, ``"sinking"``), if one was given.
    below, above : str
        Direction just below and just above ``c_l,eq`` (or over all ``c_l`` when uni-directional).
    C_1, C_2 : float
        The coefficients at the pair.
    """

    R_d: float
    R_rho: float
    c_eq: float
    ratio: float
    pair_class: str
    direction: str | None
    below: str
    above: str
    C_1: float
    C_2: float


@dataclass(frozen=True)
class Band:
    """Feed concentrations for which the predicted deposit stays mixed.

    Attributes
    ----------
    c_l : float
        The design feed concentration.
    offset : float
        Predicted ``xbar_l - 0.5`` at ``c_l`` (20-bin, DEM-comparable).
    c_low, c_high : float
        Ends of the interval around ``c_l`` over which ``|xbar_l - 0.5| <= band``
        (NaN when ``c_l`` itself is outside the band).
    drift_down, drift_up : float
        ``c_l - c_low`` and ``c_high - c_l``.
    band : float
        The half-width used (0.015 by default).
    reason : str or None
        Why the band is empty, when it is.
    """

    c_l: float
    offset: float
    c_low: float
    c_high: float
    drift_down: float
    drift_up: float
    band: float
    reason: str | None


def _search_range(
    coefficients: CoefficientSet, quantity: str, search: tuple[float, float] | None
) -> tuple[tuple[float, float], bool]:
    valid = coefficients.validity.R_d if quantity == "R_d" else coefficients.validity.R_rho
    default = DEFAULT_R_D_RANGE if quantity == "R_d" else DEFAULT_R_RHO_RANGE
    if search is None:
        lo = valid[0] if np.isfinite(valid[0]) and valid[0] > 0 else default[0]
        hi = valid[1] if np.isfinite(valid[1]) else default[1]
        if quantity == "R_rho" and not valid[0] > 0:
            lo = default[0]
        search = (lo, hi)
    lo, hi = float(search[0]), float(search[1])
    floor_ok = lo >= 1.0 if quantity == "R_d" else lo > 0.0
    if not (np.isfinite(lo) and np.isfinite(hi) and floor_ok and hi > lo):
        allowed = "1 <= min < max" if quantity == "R_d" else "0 < min < max"
        raise ModelError(f"design: the {quantity} search range [{lo!r}, {hi!r}] is not allowed ({allowed}, finite)")
    outside = lo < valid[0] or hi > valid[1]
    return (lo, hi), outside


def _check_c_design(c_l: float) -> float:
    c = float(c_l)
    if not (np.isfinite(c) and 0.0 <= c <= 1.0):
        raise ModelError(f"design: c_l must lie in [0, 1]; got {c_l!r}")
    return c


def _roots(func, lo: float, hi: float, n: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """All sign changes of ``func`` (vectorised in ``ln``) on ``[lo, hi]``, refined by brentq."""
    from scipy.optimize import brentq

    t = np.linspace(np.log(lo), np.log(hi), n)
    g = func(np.exp(t))
    roots = list(np.exp(t[g == 0.0]))
    s = np.sign(g)
    for i in np.nonzero(s[:-1] * s[1:] < 0.0)[0]:
        r = brentq(lambda u: float(func(np.exp(np.array([u])))[0]), t[i], t[i + 1], xtol=1e-14, rtol=1e-14)
        roots.append(float(np.exp(r)))
    return np.unique(np.asarray(roots, dtype=float))


def _orientation(R_d: np.ndarray, R_rho: np.ndarray, coefficients: CoefficientSet) -> np.ndarray:
    _, C2 = coefficients.evaluate(R_d, R_rho, warn=False)
    return np.where(C2 > 0.0, "rise-above", "sink-above")


def _no_root_reason(g: np.ndarray, quantity: str, rng: tuple[float, float], c: float) -> str:
    if np.all(g > 0.0):
        return (
            f"C_1 + C_2 c_l > 0 over {quantity} in [{rng[0]:g}, {rng[1]:g}]: at c_l = {c:g} large particles "
            f"rise for every {quantity} in range (C_1 + C_2 c_l from {g.min():.3g} to {g.max():.3g})"
        )
    if np.all(g < 0.0):
        return (
            f"C_1 + C_2 c_l < 0 over {quantity} in [{rng[0]:g}, {rng[1]:g}]: at c_l = {c:g} large particles "
            f"sink for every {quantity} in range (C_1 + C_2 c_l from {g.min():.3g} to {g.max():.3g})"
        )
    return f"C_1 + C_2 c_l touches zero without changing sign over {quantity} in [{rng[0]:g}, {rng[1]:g}]"


def size_ratio_for(
    R_rho: float,
    c_l: float,
    coefficients: CoefficientSet,
    search: tuple[float, float] | None = None,
    n_scan: int = N_SCAN,
) -> Inversion:
    """Every size ratio ``R_d`` for which a mixture with ``R_rho`` does not segregate at ``c_l``.

    Parameters
    ----------
    R_rho : float
        Density ratio ``rho_l / rho_s`` (> 0).
    c_l : float
        Feed volume concentration of large particles, in ``[0, 1]``.
    coefficients : CoefficientSet
        Source of ``C_1`` and ``C_2``.
    search : (float, float), optional
        ``R_d`` interval to search; default the set's validity range.
    n_scan : int
        Points of the bracketing scan.

    Returns
    -------
    Inversion

    Examples
    --------
    >>> from granmix.model.coefficients import CoefficientSet, Validity
    >>> prov = dict(source="example", method="closed form", date="2000-01-01", engine="none", scene="none")
    >>> cs = CoefficientSet.polynomial([[0.0], [-1.0]], [[1.0]], prov, Validity((1, 3), (0.5, 5), (0, 1)))
    >>> round(float(size_ratio_for(2.0, 0.4, cs).solutions[0]), 10)   # ln R_d = 0.4
    1.4918246976
    """
    if not (np.isfinite(R_rho) and R_rho > 0.0):
        raise ModelError(f"design: R_rho = rho_l/rho_s must be > 0; got {R_rho!r}")
    c = _check_c_design(c_l)
    rng, outside = _search_range(coefficients, "R_d", search)

    def g(rd: np.ndarray) -> np.ndarray:
        C1, C2 = coefficients.evaluate(rd, np.full_like(rd, R_rho), warn=False)
        return C1 + C2 * c

    coefficients.warn_outside(np.array(rng), np.array([R_rho, R_rho]), c)
    sol = _roots(g, rng[0], rng[1], n_scan)
    reason = None if sol.size else _no_root_reason(g(np.exp(np.linspace(np.log(rng[0]), np.log(rng[1]), n_scan))), "R_d", rng, c)
    return Inversion("R_d", sol, rng, {"R_rho": float(R_rho), "c_l": c}, reason,
                     _orientation(sol, np.full_like(sol, R_rho), coefficients), outside)


def density_ratio_for(
    R_d: float,
    c_l: float,
    coefficients: CoefficientSet,
    search: tuple[float, float] | None = None,
    n_scan: int = N_SCAN,
) -> Inversion:
    """Every density ratio ``R_rho`` for which a mixture with ``R_d`` does not segregate at ``c_l``.

    Parameters
    ----------
    R_d : float
        Size ratio ``d_l / d_s`` (>= 1).
    c_l : float
        Feed volume concentration of large particles, in ``[0, 1]``.
    coefficients : CoefficientSet
        Source of ``C_1`` and ``C_2``.
    search : (float, float), optional
        ``R_rho`` interval to search; default the set's validity range.
    n_scan : int
        Points of the bracketing scan.

    Returns
    -------
    Inversion
    """
    if not (np.isfinite(R_d) and R_d >= 1.0):
        raise ModelError(f"design: R_d = d_l/d_s must be >= 1; got {R_d!r}")
    c = _check_c_design(c_l)
    rng, outside = _search_range(coefficients, "R_rho", search)

    def g(rr: np.ndarray) -> np.ndarray:
        C1, C2 = coefficients.evaluate(np.full_like(rr, R_d), rr, warn=False)
        return C1 + C2 * c

    coefficients.warn_outside(np.array([R_d, R_d]), np.array(rng), c)
    sol = _roots(g, rng[0], rng[1], n_scan)
    reason = None if sol.size else _no_root_reason(g(np.exp(np.linspace(np.log(rng[0]), np.log(rng[1]), n_scan))), "R_rho", rng, c)
    return Inversion("R_rho", sol, rng, {"R_d": float(R_d), "c_l": c}, reason,
                     _orientation(np.full_like(sol, R_d), sol, coefficients), outside)


def equilibrium_for(
    R_d: float, R_rho: float, coefficients: CoefficientSet, c_l: float | None = None
) -> Equilibrium:
    """``c_l,eq`` and the segregation direction of a pair.

    Parameters
    ----------
    R_d : float
        Size ratio (>= 1).
    R_rho : float
        Density ratio (> 0).
    coefficients : CoefficientSet
        Source of ``C_1`` and ``C_2``.
    c_l : float, optional
        Concentration at which to report the direction.

    Returns
    -------
    Equilibrium
    """
    if not (np.isfinite(R_d) and R_d >= 1.0):
        raise ModelError(f"design: R_d = d_l/d_s must be >= 1; got {R_d!r}")
    if not (np.isfinite(R_rho) and R_rho > 0.0):
        raise ModelError(f"design: R_rho = rho_l/rho_s must be > 0; got {R_rho!r}")
    C1, C2 = (float(v) for v in coefficients.evaluate(R_d, R_rho, c_l=c_l))
    ratio = float(equilibrium_ratio(R_d, R_rho, coefficients, warn=False))
    pair = str(classify_pair(R_d, R_rho, coefficients, warn=False))
    direction = None
    if c_l is not None:
        direction = str(classify_direction(_check_c_design(c_l), R_d, R_rho, coefficients, warn=False))
    if pair == "bidirectional":
        c_eq = ratio
        up = "rising" if C2 > 0.0 else "sinking"
        down = "sinking" if C2 > 0.0 else "rising"
        below, above = down, up
    else:
        c_eq = float("nan")
        below = above = {"rising": "rising", "sinking": "sinking"}.get(pair, "mixed")
    return Equilibrium(float(R_d), float(R_rho), c_eq, ratio, pair, direction, below, above, C1, C2)


def robustness_band(
    R_d: float,
    R_rho: float,
    c_l: float,
    coefficients: CoefficientSet,
    *,
    L: float,
    delta: float,
    d_s: float,
    band: float = MIXED_BAND,
    n_scan: int = 41,
    nx: int | None = None,
    nz: int | None = None,
) -> Band:
    """How far the feed concentration may drift before the deposit is predicted to segregate.

    The continuum heap model (:func:`granmix.model.continuum.solve_heap`) is evaluated for
    feeds on a scan of ``c`` in ``[0.0025, 1]`` in one batched call; the ends of the
    interval containing ``c_l`` on which ``|xbar_l - 0.5| <= band`` are refined by
    :func:`scipy.optimize.brentq` (to 1e-4 in ``c``).

    Parameters
    ----------
    R_d, R_rho : float
        The pair (>= 1, > 0).
    c_l : float
        Design feed concentration in ``(0, 1]``.
    coefficients : CoefficientSet
        Source of ``C_1`` and ``C_2``.
    L : float
        Heap length, m.
    delta : float
        Flowing-layer thickness, m.
    d_s : float
        Small-particle diameter, m.
    band : float
        Half-width of the mixed band of ``xbar_l - 0.5`` (dimensionless).
    n_scan : int
        Feeds in the scan.
    nx, nz : int, optional
        Continuum grid (default: the solver's default grid).

    Returns
    -------
    Band
    """
    from scipy.optimize import brentq

    from granmix.model import continuum

    c = _check_c_design(c_l)
    if c <= 0.0:
        raise ModelError("design: the robustness band needs c_l > 0 (xbar_l is undefined without large particles)")
    if not (np.isfinite(band) and band > 0.0):
        raise ModelError(f"design: band must be > 0; got {band!r}")
    nx_, nz_ = nx or continuum.DEFAULT_NX, nz or continuum.DEFAULT_NZ

    def offsets(cs: np.ndarray) -> np.ndarray:
        sol = continuum.solve_heap(R_d, R_rho, cs, coefficients, L=L, delta=delta, d_s=d_s, warn=False, nx=nx_, nz=nz_)
        return sol.offset

    cs = np.unique(np.concatenate([np.linspace(0.0025, 1.0, n_scan), [c]]))
    off = offsets(cs)
    i0 = int(np.searchsorted(cs, c))
    off0 = float(off[i0])
    if abs(off0) > band:
        return Band(c, off0, float("nan"), float("nan"), float("nan"), float("nan"), band,
                    f"the design itself is predicted to segregate: xbar_l - 0.5 = {off0:+.4f} is outside +-{band:g}")

    def excess(u: float) -> float:
        return abs(float(offsets(np.array([u]))[0])) - band

    ends = []
    for step in (-1, 1):
        j = i0
        while 0 <= j + step < cs.size and abs(off[j + step]) <= band:
            j += step
        if not 0 <= j + step < cs.size:
            ends.append(float(cs[j]) if step > 0 else float(cs[j]))
            continue
        a, b = sorted((float(cs[j]), float(cs[j + step])))
        ends.append(brentq(excess, a, b, xtol=1e-4))
    lo, hi = ends
    return Band(c, off0, lo, hi, c - lo, hi - c, band, None)
