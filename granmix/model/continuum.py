"""Continuum advection-diffusion-segregation model of a bounded heap.

The steady model of physics brief §6 (after Fan et al., J. Fluid Mech. 741, 2014)
is solved for the concentration ``c(x, z)`` of large particles in the flowing
layer of a quasi-2D bounded heap, in the frame rising with the free surface::

    u = (2 q / delta) (1 - x/L) (1 + z/delta)
    w = (2 q / (L delta)) (z + z^2 / (2 delta))
    d(u c)/dx + d((w + w_l) c)/dz = d/dz (D dc/dz)

with ``w_l = gamma_dot d_s (1 - c)(C_1 + C_2 c)`` and
``D = A gamma_dot dbar^2``, ``dbar = d_s (1 + (R_d - 1) c)``.

Scaling ``X = x / L`` and ``Z = z / delta`` removes ``q`` and leaves::

    d/dX[(1 - X)(1 + Z) c] + d/dZ[W(Z) c]
        + (1 - X) d/dZ[Lam S(c) - Dn G(c) dc/dZ] = 0

with ``W = Z + Z^2/2``, ``S(c) = c (1 - c)(C_1 + C_2 c)``,
``G(c) = (1 + (R_d - 1) c)^2``, the segregation number ``Lam = L d_s / delta^2``
and the diffusion number ``Dn = A L d_s^2 / delta^3``.

Numerical scheme
----------------
``X`` is a time-like marching coordinate (``u > 0`` for ``X < 1``).  The layer is cut
into ``nz`` finite volumes in ``Z``; the semi-discrete equations are

    d/dX[(1 - X) m_j c_j] = -(F_{j+1} - F_j)

where ``m_j`` is the exact integral of ``1 + Z`` over cell ``j`` (so the discrete flow
is exactly divergence free) and ``F`` the total normal flux through a face: zero at
the free surface, the deposition flux ``W(-1) c_0 = -c_0 / 2`` at the bed (the bed
carries no segregation or diffusion flux), and at interior faces the central flux of
``W c + (1 - X) Lam S(c)`` minus the diffusion flux (a difference of the Kirchhoff
potential ``Phi(c) = int_0^c G``), plus just enough numerical viscosity,
``nu(c) = max(|H'(c)| - 2 (1 - X) Dn G(c) / h, 0)`` integrated exactly between the
two cell values (``H = W c + (1 - X) Lam S``), to make the flux monotone.  Where
diffusion resolves the cell (cell Peclet number below 2) the flux is the central,
second-order one; across sharp fronts it becomes the Engquist-Osher upwind flux.

The march uses ``nx`` uniform steps of the L-stable, second-order TR-BDF2 method
(trapezoidal stage to ``X + (2 - sqrt 2) dX``, then BDF2).  A step is accepted only if
every stage converges and stays in ``[0, 1]``; otherwise it is halved (up to
:data:`_MAX_SPLITS` times) and, as a last resort, taken with implicit Euler.  This
happens at the feed discontinuity and in the draining end ``x -> L``.  Each stage is a
tridiagonal nonlinear system solved by Newton's method for all batch points at once.

Why it is bounded and conservative
----------------------------------
Every face flux is non-decreasing in the concentration below the face and
non-increasing in the one above, so the Jacobian of an implicit-Euler step is an
M-matrix and the step map is order preserving; ``c = 0`` and ``c = 1`` are exact
discrete solutions (``S(0) = S(1) = 0``, discrete divergence-free flow), so an
implicit-Euler step keeps ``[0, 1]`` for any step size.  TR-BDF2 steps carry no such
guarantee and are therefore checked, and replaced when they leave ``[0, 1]``.  No
value is ever clipped: the reported ``c_min`` and ``c_max`` are the converged values,
and a violation beyond :data:`BOUND_TOLERANCE` raises
:class:`~granmix.core.errors.ModelError`.  Summing the cell equations telescopes the
interior fluxes, so the layer content falls exactly by what goes through the bed;
the deposit of a TR-BDF2 step is the same positive combination of bed fluxes that
its stages use, so ``sum(dX c_dep) = c_feed`` to the Newton tolerance.  The singular
end ``x -> L`` needs no special treatment: the storage coefficient ``1 - X`` vanishes
in the last step, whose equations remain a non-singular M-matrix system (the bed
outflow), and everything left in the layer is deposited.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from granmix.core.errors import ModelError
from granmix.model.profiles import SpeedProfile, linear

if TYPE_CHECKING:  # pragma: no cover
    from granmix.model.coefficients import CoefficientSet

#: Mixture diffusion constant ``A`` of ``D = A gamma_dot dbar^2`` (Schlick et al. 2015).
A_DIFFUSION = 0.042
#: Number of streamwise bins of the DEM-comparable deposit profile (physics brief §5).
N_BINS = 20
#: Default number of implicit steps in ``x`` (from the convergence study, docs/continuum.md).
DEFAULT_NX = 40
#: Default number of finite volumes across the flowing layer.
DEFAULT_NZ = 80
#: Largest out-of-range excursion of a converged concentration that is accepted as round-off.
BOUND_TOLERANCE = 1e-9

_NEWTON_TOL = 1e-12
# TR-BDF2 constants (gamma = 2 - sqrt 2): BDF2 stage y1 = A yg + B y0 + C dX f1, and the
# weights of the bed concentrations in the deposit of a step (positive, summing to 1).
_GAMMA = 2.0 - np.sqrt(2.0)
_BDF_A = 1.0 / (_GAMMA * (2.0 - _GAMMA))
_BDF_B = -((1.0 - _GAMMA) ** 2) / (_GAMMA * (2.0 - _GAMMA))
_BDF_C = (1.0 - _GAMMA) / (2.0 - _GAMMA)
_DEP_0 = 0.5 / (2.0 - _GAMMA)
_DEP_1 = _BDF_C
_NEWTON_MAXIT = 30
_NEWTON_MAXIT_2ND = 8
_MAX_HALVINGS = 12
#: Halvings of a second-order step before an implicit-Euler step is used instead.
_MAX_SPLITS = 4


@dataclass(frozen=True)
class HeapSolution:
    """Result of :func:`solve_heap` for a batch of ``B`` points.

    Attributes
    ----------
    x_edges : (nx + 1,) ndarray
        Edges of the deposition intervals along the heap, m (``0`` to ``L``).
    c_dep : (B, nx) ndarray
        Volume concentration of large particles deposited on each interval.
    xbar : (B,) ndarray
        Centroid of the deposited large particles from the continuous profile,
        ``int x c_dep dx / int c_dep dx / L`` (NaN when nothing large is fed).
    bin_centres : (20,) ndarray
        Centres ``x_p`` of the streamwise bins of physics brief §5, m.
    c_bins : (B, 20) ndarray
        Mean deposited concentration in each bin, the analogue of the DEM ``c_l,p``.
    xbar_binned : (B,) ndarray
        ``sum(x_p c_p) / sum(c_p) / L`` over the bins: the value to compare with DEM.
    offset : (B,) ndarray
        ``xbar_binned - 0.5``.
    mean_deposit : (B,) ndarray
        ``int c_dep dx / L``; equals the feed concentration by mass balance.
    mass_balance_error : (B,) ndarray
        ``|mean_deposit - c_feed|``.
    c_min, c_max : (B,) ndarray
        Smallest and largest concentration met anywhere in the layer (not clipped).
    segregation_number : (B,) ndarray
        ``L d_s / delta^2``.
    diffusion_number : (B,) ndarray
        ``A L d_s^2 / delta^3``.
    c_feed : (B,) ndarray
        Feed concentrations the points were solved for.
    newton_iterations : int
        Total Newton iterations spent (all points together).
    """

    x_edges: np.ndarray
    c_dep: np.ndarray
    xbar: np.ndarray
    bin_centres: np.ndarray
    c_bins: np.ndarray
    xbar_binned: np.ndarray
    offset: np.ndarray
    mean_deposit: np.ndarray
    mass_balance_error: np.ndarray
    c_min: np.ndarray
    c_max: np.ndarray
    segregation_number: np.ndarray
    diffusion_number: np.ndarray
    c_feed: np.ndarray
    newton_iterations: int = field(default=0)

    @property
    def x_centres(self) -> np.ndarray:
        """Midpoints of the deposition intervals, m, shape (nx,)."""
        return 0.5 * (self.x_edges[1:] + self.x_edges[:-1])


# ----------------------------------------------------------------------------- fluxes


class _Segregation:
    """Cubic segregation flux ``S(c) = c (1 - c)(C_1 + C_2 c)`` for a batch (B, 1)."""

    def __init__(self, C1: np.ndarray, C2: np.ndarray) -> None:
        self.C1 = C1
        self.C2 = C2
        # S'(c) = a c^2 + b c + k with a = -3 C2, b = 2 (C2 - C1), k = C1;
        # its discriminant 4 (C1^2 + C1 C2 + C2^2) is never negative.
        a = -3.0 * C2
        b = 2.0 * (C2 - C1)
        k = C1
        disc = np.sqrt(np.maximum(b * b - 4.0 * a * k, 0.0))
        qq = -0.5 * (b + np.where(b >= 0.0, disc, -disc))
        with np.errstate(divide="ignore", invalid="ignore"):
            r1 = np.where(a != 0.0, qq / a, np.inf)
            r2 = np.where(qq != 0.0, k / qq, np.inf)
        both_zero = (C1 == 0.0) & (C2 == 0.0)
        r1 = np.where(both_zero | ~np.isfinite(r1), np.inf, r1)
        r2 = np.where(both_zero | ~np.isfinite(r2), np.inf, r2)
        self.r_lo = np.minimum(r1, r2)
        self.r_hi = np.maximum(r1, r2)

    def S(self, c: np.ndarray) -> np.ndarray:
        return c * (1.0 - c) * (self.C1 + self.C2 * c)

    def dS(self, c: np.ndarray) -> np.ndarray:
        return self.C1 + 2.0 * (self.C2 - self.C1) * c - 3.0 * self.C2 * c * c

    def split(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return ``P+(c) = int_0^c max(S', 0)`` and ``P-(c) = int_0^c min(S', 0)``."""
        lo = np.minimum(c, 0.0)
        hi = np.maximum(c, 0.0)
        t1 = np.clip(self.r_lo, lo, hi)
        t2 = np.clip(self.r_hi, lo, hi)
        s_lo, s1, s2, s_hi = self.S(lo), self.S(t1), self.S(t2), self.S(hi)
        variation = np.abs(s1 - s_lo) + np.abs(s2 - s1) + np.abs(s_hi - s2)
        signed = np.where(c >= 0.0, variation, -variation)
        s = self.S(c)
        return 0.5 * (s + signed), 0.5 * (s - signed)


def _positive_part_integral(
    alpha: np.ndarray, beta: np.ndarray, gamma: np.ndarray, a: np.ndarray, b: np.ndarray
) -> np.ndarray:
    """``int_a^b max(p, 0) dc`` for the quadratic ``p = alpha c^2 + beta c + gamma`` (elementwise)."""
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    disc = beta * beta - 4.0 * alpha * gamma
    real = disc >= 0.0
    sq = np.sqrt(np.where(real, disc, 0.0))
    qq = -0.5 * (beta + np.where(beta >= 0.0, sq, -sq))
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = np.where(real & (alpha != 0.0), qq / alpha, np.inf)
        r2 = np.where(real & (qq != 0.0), gamma / qq, np.inf)
    r1 = np.where(np.isfinite(r1), r1, np.inf)
    r2 = np.where(np.isfinite(r2), r2, np.inf)
    t1 = np.clip(np.minimum(r1, r2), lo, hi)
    t2 = np.clip(np.maximum(r1, r2), lo, hi)

    def prim(c: np.ndarray) -> np.ndarray:
        return c * (gamma + c * (0.5 * beta + c * alpha / 3.0))

    def piece(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        mid = 0.5 * (u + v)
        positive = (alpha * mid * mid + beta * mid + gamma) > 0.0
        return np.where(positive, prim(v) - prim(u), 0.0)

    total = piece(lo, t1) + piece(t1, t2) + piece(t2, hi)
    return np.where(b >= a, total, -total)


def _kirchhoff(c: np.ndarray, k: np.ndarray) -> np.ndarray:
    """``Phi(c) = int_0^c (1 + k s)^2 ds`` with ``k = R_d - 1``."""
    return c * (1.0 + c * (k + c * k * k / 3.0))


# ----------------------------------------------------------------------------- grids


def x_grid(nx: int) -> np.ndarray:
    """Dimensionless step edges ``X_i`` in ``[0, 1]`` used by the marching solver.

    The steps are uniform in ``X`` (graded grids were tried and were less accurate).

    Parameters
    ----------
    nx : int
        Number of implicit steps.

    Returns
    -------
    (nx + 1,) ndarray
        Edges from 0 to 1.
    """
    return np.linspace(0.0, 1.0, nx + 1)


# ----------------------------------------------------------------------------- core solver


class _Layer:
    """The finite volumes across the flowing layer for a batch of ``B`` points.

    Parameters
    ----------
    lam, dn, kk : (B, 1) ndarray
        Segregation number, diffusion number and ``R_d - 1``.
    seg : _Segregation
        The segregation flux of the batch.
    nz : int
        Number of finite volumes ``N`` across the layer.
    profile : SpeedProfile
        The speed shape ``g`` (:mod:`granmix.model.profiles`); ``lam`` and ``dn`` are
        scaled at each interior face by its shear ``g'`` (1 for the linear shape).
    """

    def __init__(self, lam: np.ndarray, dn: np.ndarray, kk: np.ndarray, seg: _Segregation, nz: int,
                 profile: SpeedProfile) -> None:
        self.kk, self.seg = kk, seg
        self.B = lam.shape[0]
        self.N = N = int(nz)
        self.h = 1.0 / N
        Zf = -1.0 + self.h * np.arange(N + 1)
        Wf = profile.W(Zf)
        Wf[0], Wf[-1] = -0.5, 0.0
        self.Wf = Wf
        self.m = np.diff(Wf)  # exact integral of g over each cell: the discrete flow is divergence free
        self.Wint = Wf[1:-1]  # W at the interior faces 1..N-1 (all < 0)
        shear = profile.shear(Zf[1:-1])
        self.lam, self.dn = lam * shear, dn * shear  # (B, N-1): the face values

    def rate(self, cn: np.ndarray, Xs: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Net outward normal flux ``r_j`` of every cell (``d/dX[(1-X) m c] = -r``) and its
        tridiagonal Jacobian: ``r, sub, diag, sup``, each (B, N)."""
        lam, dn, kk, h, Wint = self.lam, self.dn, self.kk, self.h, self.Wint
        s_ = 1.0 - Xs
        lo_c = cn[:, :-1]  # cell below each interior face
        up_c = cn[:, 1:]  # cell above each interior face
        Sc = self.seg.S(cn)
        dSc = self.seg.dS(cn)
        phi = _kirchhoff(cn, kk)
        G = (1.0 + kk * cn) ** 2
        # central flux: normal advection + segregation - diffusion (Kirchhoff potential), at each face's shear
        F = 0.5 * Wint * (lo_c + up_c) + s_ * (0.5 * lam * (Sc[:, :-1] + Sc[:, 1:]) - dn * (phi[:, 1:] - phi[:, :-1]) / h)
        visc = _Viscosity(self, s_, lo_c, up_c)
        if visc.any:
            F = F - 0.5 * visc.face_integral(lo_c, up_c, F)
        Ffull = np.zeros((self.B, self.N + 1))
        Ffull[:, 1:-1] = F
        Ffull[:, 0] = self.Wf[0] * cn[:, 0]  # deposition through the bed, with the bottom-cell concentration
        r = np.diff(Ffull, axis=1)
        # dF/d(lower cell) >= 0 and dF/d(upper cell) <= 0: the flux is monotone
        dF_lo = 0.5 * Wint + s_ * (0.5 * lam * dSc[:, :-1] + dn * G[:, :-1] / h) + 0.5 * visc.nu(lo_c)
        dF_up = 0.5 * Wint + s_ * (0.5 * lam * dSc[:, 1:] - dn * G[:, 1:] / h) - 0.5 * visc.nu(up_c)
        diag = np.zeros_like(cn)
        diag[:, 0] -= self.Wf[0]
        diag[:, :-1] += dF_lo
        diag[:, 1:] -= dF_up
        sup = np.zeros_like(cn)  # dr_j / dc_{j+1}
        sup[:, :-1] = dF_up
        sub = np.zeros_like(cn)  # dr_j / dc_{j-1}
        sub[:, 1:] = -dF_lo
        return r, sub, diag, sup


class _Viscosity:
    """Monotonicity-restoring viscosity of the interior faces at one ``X``.

    ``nu(c) = max(|H'(c)| - 2 s Dn G(c) / h, 0)`` with ``H(c) = W c + s Lam S(c)`` and
    ``s = 1 - X``; ``H' = e0 + e1 c + e2 c^2`` and ``2 s Dn G / h = g0 + g1 c + g2 c^2``.
    It vanishes on faces where ``|H'|`` cannot exceed ``2 s Dn G / h`` between the two
    cell values (a cheap bound); it is integrated only on the others (``act``).
    """

    def __init__(self, layer: _Layer, s_: float, lo_c: np.ndarray, up_c: np.ndarray) -> None:
        lam, dn, kk, h = layer.lam, layer.dn, layer.kk, layer.h
        C1f, C2f = layer.seg.C1, layer.seg.C2
        e0 = layer.Wint + s_ * lam * C1f
        e1 = np.broadcast_to(s_ * lam * 2.0 * (C2f - C1f), e0.shape)
        e2 = np.broadcast_to(-3.0 * s_ * lam * C2f, e0.shape)
        g0 = 2.0 * s_ * dn / h
        g1 = 2.0 * g0 * kk
        g2 = g0 * kk * kk
        g0 = np.broadcast_to(g0, e0.shape)
        g1 = np.broadcast_to(g1, e0.shape)
        g2 = np.broadcast_to(g2, e0.shape)
        mabs = np.maximum(np.abs(lo_c), np.abs(up_c))
        hmax = np.abs(e0) + mabs * (np.abs(e1) + mabs * np.abs(e2))
        gmin = g0 * np.maximum(1.0 + kk * np.minimum(np.minimum(lo_c, up_c), 0.0), 0.0) ** 2
        self.act = act = hmax > gmin
        self.any = bool(np.any(act))
        self._coef = (e0, e1, e2, g0, g1, g2)

    def face_integral(self, lo_c: np.ndarray, up_c: np.ndarray, like: np.ndarray) -> np.ndarray:
        """``int nu`` between the cell values below and above each face (zero where inactive)."""
        act = self.act
        a0, a1, a2, b0, b1, b2 = (v[act] for v in self._coef)
        la, ua = lo_c[act], up_c[act]
        visc = np.zeros_like(like)
        visc[act] = _positive_part_integral(a2 - b2, a1 - b1, a0 - b0, la, ua) + _positive_part_integral(
            -a2 - b2, -a1 - b1, -a0 - b0, la, ua
        )
        return visc

    def nu(self, c: np.ndarray) -> np.ndarray:
        """``nu`` at the face values ``c`` (zero where inactive)."""
        out = np.zeros_like(c)
        if self.any:
            act = self.act
            e0, e1, e2, g0, g1, g2 = self._coef
            ca = c[act]
            out[act] = np.maximum(np.abs(e0[act] + ca * (e1[act] + ca * e2[act])) - (g0[act] + ca * (g1[act] + ca * g2[act])), 0.0)
        return out


@dataclass(frozen=True)
class _Step:
    """One accepted step: the new layer, Newton iterations, extremes met and the deposit ``int c_0 dX``."""

    c: np.ndarray
    iterations: int
    c_min: np.ndarray
    c_max: np.ndarray
    deposited: np.ndarray

    def then(self, later: _Step) -> _Step:
        """This step followed by ``later`` (the two halves of a split step)."""
        return _Step(later.c, self.iterations + later.iterations, np.minimum(self.c_min, later.c_min),
                     np.maximum(self.c_max, later.c_max), self.deposited + later.deposited)


def _in_bounds(c_: np.ndarray) -> bool:
    return bool(np.all(c_ >= -BOUND_TOLERANCE * 1e-3) and np.all(c_ <= 1.0 + BOUND_TOLERANCE * 1e-3))


class _March:
    """The march in ``X``: TR-BDF2 steps, halved or replaced by implicit Euler when needed."""

    def __init__(self, layer: _Layer, second_order: bool) -> None:
        self.layer = layer
        self.second_order = second_order
        self.fallbacks = 0  # steps taken with implicit Euler instead of TR-BDF2
        self.failed_iterations = 0  # Newton iterations of rejected attempts

    def stage(self, guess: np.ndarray, rhs: np.ndarray, Xs: float, theta: float, project: bool,
              maxit: int) -> tuple[np.ndarray, int] | None:
        """Solve ``(1 - Xs) m c + theta r(c, Xs) = rhs`` by Newton's method (None on failure)."""
        from scipy.linalg import solve_banded

        B, N, m = self.layer.B, self.layer.N, self.layer.m
        cn = guess.copy()
        for it in range(1, maxit + 1):
            with np.errstate(all="ignore"):
                r, sub, diag, sup = self.layer.rate(cn, Xs)
            R = (1.0 - Xs) * m * cn + theta * r - rhs
            ab = np.empty((3, B * N))
            ab[0, 0] = 0.0
            ab[0, 1:] = theta * sup.reshape(-1)[:-1]
            ab[1] = ((1.0 - Xs) * m + theta * diag).reshape(-1)
            ab[2, -1] = 0.0
            ab[2, :-1] = theta * sub.reshape(-1)[1:]
            try:
                delta_c = solve_banded((1, 1), ab, -R.reshape(-1), check_finite=False).reshape(B, N)
            except (np.linalg.LinAlgError, ValueError):
                self.failed_iterations += it
                return None
            if not np.all(np.isfinite(delta_c)):
                self.failed_iterations += it
                return None
            trial = cn + delta_c
            if np.max(np.abs(delta_c)) < _NEWTON_TOL:
                return trial, it  # the converged iterate is returned as is, never clipped
            # Safeguard of the iteration only: the exact solution of an implicit-Euler
            # stage lies in [0, 1] (order-preserving scheme), so intermediate iterates
            # are projected onto it; convergence is judged on the unprojected update.
            cn = np.clip(trial, 0.0, 1.0) if project else trial
        self.failed_iterations += maxit
        return None

    def euler(self, cold: np.ndarray, Xa: float, Xb: float, depth: int) -> _Step:
        """Implicit Euler from Xa to Xb (split in halves when Newton fails)."""
        m = self.layer.m
        out = self.stage(cold, (1.0 - Xa) * m * cold, Xb, Xb - Xa, True, _NEWTON_MAXIT)
        if out is not None:
            cn, its = out
            return _Step(cn, its, cn.min(axis=1), cn.max(axis=1), (Xb - Xa) * cn[:, 0])
        if depth >= _MAX_HALVINGS:
            raise ModelError(
                f"continuum: Newton's method did not converge on the step x/L = {Xa:.6g}..{Xb:.6g} "
                f"even after {_MAX_HALVINGS} halvings; refine the grid (nx, nz)"
            )
        Xm = 0.5 * (Xa + Xb)
        first = self.euler(cold, Xa, Xm, depth + 1)
        return first.then(self.euler(first.c, Xm, Xb, depth + 1))

    def trbdf2(self, cold: np.ndarray, Xa: float, Xb: float) -> _Step | None:
        """One TR-BDF2 step; None when a stage fails or leaves [0, 1] (the caller then uses implicit Euler)."""
        m = self.layer.m
        dX = Xb - Xa
        Xg = Xa + _GAMMA * dX
        with np.errstate(all="ignore"):
            r0 = self.layer.rate(cold, Xa)[0]
        y0 = (1.0 - Xa) * m * cold
        out1 = self.stage(cold, y0 - 0.5 * _GAMMA * dX * r0, Xg, 0.5 * _GAMMA * dX, False, _NEWTON_MAXIT_2ND)
        if out1 is None or not _in_bounds(out1[0]):
            return None
        cg, i1 = out1
        yg = (1.0 - Xg) * m * cg
        out2 = self.stage(cg, _BDF_A * yg + _BDF_B * y0, Xb, _BDF_C * dX, False, _NEWTON_MAXIT_2ND)
        if out2 is None or not _in_bounds(out2[0]):
            return None
        cn, i2 = out2
        # deposited amount, from the same combination of bed fluxes as the stages (exact balance)
        deposited = dX * (_DEP_0 * (cold[:, 0] + cg[:, 0]) + _DEP_1 * cn[:, 0])
        return _Step(cn, i1 + i2, np.minimum(cg.min(axis=1), cn.min(axis=1)),
                     np.maximum(cg.max(axis=1), cn.max(axis=1)), deposited)

    def advance(self, cold: np.ndarray, Xa: float, Xb: float, depth: int = 0) -> _Step:
        """Second-order step; where it would leave [0, 1] (the feed discontinuity at X = 0,
        the draining end X -> 1) the step is halved, and after _MAX_SPLITS halvings an
        implicit-Euler step, which is order preserving for any step size, is taken."""
        step = self.trbdf2(cold, Xa, Xb) if self.second_order else None
        if step is not None:
            return step
        if not self.second_order or depth >= _MAX_SPLITS:
            self.fallbacks += int(self.second_order)
            return self.euler(cold, Xa, Xb, 0)
        Xm = 0.5 * (Xa + Xb)
        first = self.advance(cold, Xa, Xm, depth + 1)
        return first.then(self.advance(first.c, Xm, Xb, depth + 1))


def solve_dimensionless(
    segregation_number: np.ndarray | float,
    diffusion_number: np.ndarray | float,
    R_d: np.ndarray | float,
    C_1: np.ndarray | float,
    C_2: np.ndarray | float,
    c_feed: np.ndarray | float,
    nx: int = DEFAULT_NX,
    nz: int = DEFAULT_NZ,
    second_order: bool = True,
    profile: SpeedProfile | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """March the scaled heap equations for a batch of points.

    Parameters
    ----------
    segregation_number : float or (B,) array_like
        ``Lam = L d_s / delta^2`` (dimensionless, >= 0).
    diffusion_number : float or (B,) array_like
        ``Dn = A L d_s^2 / delta^3`` (dimensionless, > 0).
    R_d : float or (B,) array_like
        Size ratio ``d_l / d_s`` (>= 1); sets ``G(c) = (1 + (R_d - 1) c)^2``.
    C_1, C_2 : float or (B,) array_like
        Segregation-velocity coefficients (dimensionless).
    c_feed : float or (B,) array_like
        Feed volume concentration of large particles, in ``[0, 1]``.
    nx, nz : int
        Steps in ``X`` and finite volumes in ``Z``.
    second_order : bool
        Use TR-BDF2 steps (default); ``False`` marches with implicit Euler only.
    profile : SpeedProfile, optional
        Speed shape across the layer (:mod:`granmix.model.profiles`); default linear.

    Returns
    -------
    X_edges : (nx + 1,) ndarray
        Step edges in ``X``.
    c_dep : (B, nx) ndarray
        Deposited concentration on each step.
    c_min, c_max : (B,) ndarray
        Extremes of the converged concentrations over the whole layer.
    iterations : int
        Newton iterations spent.
    """
    lam, dn, rd, C1, C2, cf = np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(v, dtype=float)) for v in (segregation_number, diffusion_number, R_d, C_1, C_2, c_feed))
    )
    if lam.ndim != 1:
        raise ModelError(f"solve_dimensionless: inputs must be scalars or 1-D arrays; got shape {lam.shape}")
    layer = _Layer(lam[:, None], dn[:, None], (rd - 1.0)[:, None], _Segregation(C1[:, None].copy(), C2[:, None].copy()),
                   int(nz), profile or linear())
    march = _March(layer, second_order)
    X = x_grid(int(nx))
    c = np.repeat(cf[:, None], layer.N, axis=1).astype(float)
    c_dep = np.empty((layer.B, X.size - 1))
    c_min = c.min(axis=1)
    c_max = c.max(axis=1)
    iterations = 0
    for i in range(X.size - 1):
        Xa, Xb = float(X[i]), float(X[i + 1])
        step = march.advance(c, Xa, Xb)
        c = step.c
        iterations += step.iterations
        c_min = np.minimum(c_min, step.c_min)
        c_max = np.maximum(c_max, step.c_max)
        c_dep[:, i] = step.deposited / (Xb - Xa)
    return X, c_dep, c_min, c_max, iterations


# ----------------------------------------------------------------------------- public API


def _check_positive(name: str, value: np.ndarray) -> None:
    bad = ~np.isfinite(value) | (value <= 0.0)
    if np.any(bad):
        raise ModelError(f"continuum: {name} must be a finite positive length/rate; got {value[bad].ravel()[0]!r}")


def _as_batch(name: str, value: np.ndarray | float) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1:
        raise ModelError(f"continuum: {name} must be a scalar or a 1-D array (one value per point); got shape {arr.shape}")
    return np.atleast_1d(arr)


def validate_point(R_d: np.ndarray, R_rho: np.ndarray, c_l: np.ndarray, where: str) -> None:
    """Refuse size ratios below 1, non-positive density ratios and concentrations outside [0, 1].

    Parameters
    ----------
    R_d, R_rho, c_l : ndarray
        Size ratio, density ratio and large-particle volume concentration.
    where : str
        Name of the caller, used in the message.

    Raises
    ------
    ModelError
        Naming the first offending value and the allowed range.
    """
    R_d = np.asarray(R_d, dtype=float)
    R_rho = np.asarray(R_rho, dtype=float)
    c_l = np.asarray(c_l, dtype=float)
    bad = ~np.isfinite(R_d) | (R_d < 1.0)
    if np.any(bad):
        raise ModelError(f"{where}: R_d = d_l/d_s must be >= 1 (l is the larger species); got {R_d[bad].ravel()[0]!r}")
    bad = ~np.isfinite(R_rho) | (R_rho <= 0.0)
    if np.any(bad):
        raise ModelError(f"{where}: R_rho = rho_l/rho_s must be > 0; got {R_rho[bad].ravel()[0]!r}")
    bad = ~np.isfinite(c_l) | (c_l < 0.0) | (c_l > 1.0)
    if np.any(bad):
        raise ModelError(f"{where}: c_l must lie in [0, 1]; got {c_l[bad].ravel()[0]!r}")


def diffusion_constant(coefficients: CoefficientSet) -> float:
    """The ``A`` of ``D = A gamma_dot dbar^2`` the model uses with a set (dimensionless): the one
    the set was fitted with (its ``diffusion`` block), else :data:`A_DIFFUSION`."""
    return float(coefficients.diffusion["A"]) if coefficients.diffusion else A_DIFFUSION


def solve_heap(
    R_d: np.ndarray | float,
    R_rho: np.ndarray | float,
    c_feed: np.ndarray | float,
    coefficients: CoefficientSet,
    *,
    L: float,
    delta: float | np.ndarray,
    d_s: float,
    q: float = 2.0e-3,
    A: float | None = None,
    nx: int = DEFAULT_NX,
    nz: int = DEFAULT_NZ,
    warn: bool = True,
    profile: SpeedProfile | None = None,
) -> HeapSolution:
    """Predict the deposit of a bounded heap for a batch of mixtures.

    Parameters
    ----------
    R_d : float or (B,) array_like
        Size ratio ``d_l / d_s`` (>= 1).
    R_rho : float or (B,) array_like
        Density ratio ``rho_l / rho_s`` (> 0).
    c_feed : float or (B,) array_like
        Feed volume concentration of large particles, in ``[0, 1]``.
    coefficients : CoefficientSet
        Source of ``C_1(R_d, R_rho)`` and ``C_2(R_d, R_rho)``.
    L : float
        Heap length (streamwise width), m.
    delta : float or (B,) array_like
        Flowing-layer thickness, m.
    d_s : float
        Diameter of the small particles, m.
    q : float, optional
        2D feed rate, m^2/s.  It cancels from the scaled problem and is only checked.
    A : float, optional
        Diffusion constant of ``D = A gamma_dot dbar^2`` (dimensionless); default: the one
        the coefficient set was fitted with (its ``diffusion`` block), else
        :data:`A_DIFFUSION` (0.042).
    nx, nz : int, optional
        Implicit steps along the heap and finite volumes across the layer; the
        defaults give ``xbar_l`` to better than 1e-3 on the brief's scene (docs/continuum.md).
    warn : bool, optional
        Emit :class:`~granmix.core.errors.ValidityRangeWarning` outside the coefficients' validity range.
    profile : SpeedProfile, optional
        Speed shape across the layer (:mod:`granmix.model.profiles`): linear (default,
        physics brief §6) or exponential with an e-folding length over ``delta``.

    Returns
    -------
    HeapSolution
        Deposit profiles, centroids, the 20-bin profile and the mass-balance check.

    Raises
    ------
    ModelError
        For out-of-domain inputs, a bound violation beyond round-off or a failed solve.

    Examples
    --------
    >>> from granmix.model.coefficients import CoefficientSet
    >>> none = CoefficientSet.constant(0.0, 0.0)
    >>> sol = solve_heap(1.5, 2.0, 0.3, none, L=0.4, delta=0.015, d_s=0.002)
    >>> round(float(sol.xbar_binned[0]), 12)
    0.5
    """
    Rd = _as_batch("R_d", R_d)
    Rr = _as_batch("R_rho", R_rho)
    cf = _as_batch("c_feed", c_feed)
    dl = _as_batch("delta", delta)
    try:
        Rd, Rr, cf, dl = np.broadcast_arrays(Rd, Rr, cf, dl)
    except ValueError as err:
        raise ModelError(f"continuum: R_d, R_rho, c_feed and delta must have one length or be scalars ({err})") from err
    validate_point(Rd, Rr, cf, "continuum")
    if A is None:
        A = diffusion_constant(coefficients)
    for name, value in (("L", L), ("delta", dl), ("d_s", d_s), ("q", q), ("A", A)):
        _check_positive(name, np.atleast_1d(np.asarray(value, dtype=float)))
    if int(nx) < 2 or int(nz) < 2:
        raise ModelError(f"continuum: nx and nz must be >= 2; got nx={nx!r}, nz={nz!r}")
    C1, C2 = coefficients.evaluate(Rd, Rr, c_l=cf, warn=warn)
    lam = L * d_s / dl**2
    dn = A * L * d_s**2 / dl**3
    return _finish(lam, dn, Rd, C1, C2, cf, L, int(nx), int(nz), profile)


def _finish(
    lam: np.ndarray, dn: np.ndarray, Rd: np.ndarray, C1: np.ndarray, C2: np.ndarray, cf: np.ndarray, L: float, nx: int, nz: int,
    profile: SpeedProfile | None = None,
) -> HeapSolution:
    X, c_dep, c_min, c_max, its = solve_dimensionless(lam, dn, Rd, C1, C2, cf, nx=nx, nz=nz, profile=profile)
    lam, dn, cf = np.broadcast_arrays(np.atleast_1d(lam), np.atleast_1d(dn), np.atleast_1d(cf))
    if np.any(c_min < -BOUND_TOLERANCE) or np.any(c_max > 1.0 + BOUND_TOLERANCE):
        k = int(np.argmax(np.maximum(-c_min, c_max - 1.0)))
        raise ModelError(
            f"continuum: concentration left [0, 1] (min {c_min[k]:.3g}, max {c_max[k]:.3g}) at point {k}; "
            "this is a solver failure, please report it with the inputs"
        )
    dX = np.diff(X)
    mean_dep = c_dep @ dX
    first = (c_dep * (0.5 * (X[1:] + X[:-1]) * dX)).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        xbar = np.where(mean_dep > 0.0, first / mean_dep, np.nan)
    c_bins = bin_profile(X, c_dep, N_BINS)
    centres = (np.arange(N_BINS) + 0.5) / N_BINS
    total = c_bins.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        xbin = np.where(total > 0.0, (c_bins * centres).sum(axis=1) / total, np.nan)
    return HeapSolution(
        x_edges=X * L,
        c_dep=c_dep,
        xbar=xbar,
        bin_centres=centres * L,
        c_bins=c_bins,
        xbar_binned=xbin,
        offset=xbin - 0.5,
        mean_deposit=mean_dep,
        mass_balance_error=np.abs(mean_dep - cf),
        c_min=c_min,
        c_max=c_max,
        segregation_number=lam.astype(float),
        diffusion_number=dn.astype(float),
        c_feed=cf.astype(float),
        newton_iterations=its,
    )


def bin_profile(X_edges: np.ndarray, c_dep: np.ndarray, n_bins: int = N_BINS) -> np.ndarray:
    """Average a piecewise-constant deposit profile over uniform bins.

    Parameters
    ----------
    X_edges : (n + 1,) ndarray
        Interval edges, increasing from 0 to 1 (dimensionless ``x / L``).
    c_dep : (B, n) ndarray
        Concentration on each interval.
    n_bins : int
        Number of uniform bins over ``[0, 1]``.

    Returns
    -------
    (B, n_bins) ndarray
        Exact interval-weighted means over each bin.
    """
    cum = np.concatenate([np.zeros((c_dep.shape[0], 1)), np.cumsum(c_dep * np.diff(X_edges), axis=1)], axis=1)
    b = np.linspace(0.0, 1.0, n_bins + 1)
    at = np.stack([np.interp(b, X_edges, row) for row in cum])
    return np.diff(at, axis=1) * n_bins
