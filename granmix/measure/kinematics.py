"""Local segregation kinematics in the flowing layer, for calibrating C_1 and C_2.

Physics brief §7: inside the flowing layer, measure the local large-particle volume
concentration ``c_l``, the shear rate ``du/dn`` and the segregation velocity ``w_l``
(mean surface-normal velocity of the large particles minus the mixture's), binned
along and normal to the free surface, each with counts and standard errors.

Geometry.  In each frame the free surface is fitted by a straight line
``z_s(x) = a + b x`` (heap surfaces are close to planar).  With
``g = sqrt(1 + b^2)`` the unit tangent is ``t = (1, b) / g`` (pointing in +x, i.e.
downslope for ``b < 0``) and the upward unit normal ``n = (-b, 1) / g``.  A particle at
``(x, z)`` with velocity ``(vx, vz)`` has

- along-surface position given by the streamwise coordinate of its foot on the
  surface line, ``x_f = (x + b (z - a)) / g^2`` (so that along-surface bins cover the
  heap length ``[0, L]`` whatever the slope),
- normal coordinate ``n = (z - a - b x) / g`` (0 at the surface, negative below),
- along-surface velocity ``u = (vx + b vz) / g`` and normal velocity
  ``w = (vz - b vx) / g``.

Estimates.  Per frame and bin: ``c_l = V_l / V`` (volumes), the mixture velocities
``u_mix``, ``w_mix`` are volume-weighted means over all particles, ``w_L`` and ``u_L`` the
volume-weighted means over the large ones, ``w_l = w_L - w_mix``; the shear rate is the
normal derivative of ``u_mix`` between neighbouring normal bins (central differences,
one-sided at the edges of the occupied range), taken at the bins' volume-weighted
mean ``n`` rather than their centres, because the bin at the free surface (and at
the bottom of the binned range) is only partly filled by particle centres.  Over frames, each quantity is the mean
of its per-frame values and its standard error is their standard deviation over the
square root of the number of frames that had a value.  Frames are treated as
independent samples, which holds when they are further apart in time than the
velocity correlation time (a few collision times in dense flow); closer frames make
the standard error optimistic.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from granmix.core.errors import AnalysisError
from granmix.measure.surface import check_1d, free_surface

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = [
    "FrameKinematics",
    "Kinematics",
    "fit_surface",
    "frame_kinematics",
    "combine_kinematics",
]


def fit_surface(x: np.ndarray, z: np.ndarray, volume: np.ndarray, edges: np.ndarray,
                slice_thickness: float) -> tuple[float, float]:
    """Fit the free surface ``z_s(x) = a + b x`` of one frame.

    The surface height in each streamwise bin is that of
    :func:`granmix.measure.surface.free_surface` (top of the dense column); a least-squares
    line is fitted through the bins that have one.

    Parameters
    ----------
    x, z : (N,) ndarray
        Particle centres (m).
    volume : (N,) ndarray
        Particle volumes (m^3).
    edges : (P + 1,) ndarray
        Streamwise bin edges (m), increasing.
    slice_thickness : float
        Height of the slices the surface is found with (m), about one large diameter.

    Returns
    -------
    a : float
        Surface height at ``x = 0`` (m).
    b : float
        Surface slope ``dz_s/dx`` (dimensionless; negative when the surface falls away
        from the feed).
    """
    x = check_1d("x", x)
    z = check_1d("z", z, x.shape[0])
    zs = free_surface(x, z, volume, edges, slice_thickness)
    centres = 0.5 * (edges[1:] + edges[:-1])
    ok = np.isfinite(zs)
    if ok.sum() < 2:
        raise AnalysisError(f"the free surface needs at least 2 streamwise bins with a dense "
                            f"column; found {int(ok.sum())}")
    b, a = np.polyfit(centres[ok], zs[ok], 1)
    return float(a), float(b)


@dataclass(frozen=True)
class FrameKinematics:
    """Per-bin sums of one frame, shape (n_along, n_normal) each.

    Attributes
    ----------
    timestep : int
        The frame's step.
    n_large, n_small : (A, M) ndarray of int64
        Particle counts.
    v_large, v_all : (A, M) ndarray
        Particle volume sums (m^3).
    vu_all, vu_large : (A, M) ndarray
        Sums of volume times along-surface velocity, all and large (m^4/s).
    vn_all : (A, M) ndarray
        Sum of volume times normal coordinate (m^4).
    vw_all, vw_large : (A, M) ndarray
        Sums of volume times surface-normal velocity, all and large (m^4/s).
    """

    timestep: int
    n_large: np.ndarray
    n_small: np.ndarray
    v_large: np.ndarray
    v_all: np.ndarray
    vu_all: np.ndarray
    vn_all: np.ndarray
    vw_all: np.ndarray
    vw_large: np.ndarray
    vu_large: np.ndarray


def frame_kinematics(
    x: np.ndarray,
    z: np.ndarray,
    vx: np.ndarray,
    vz: np.ndarray,
    is_large: np.ndarray,
    volume: np.ndarray,
    surface: tuple[float, float],
    along_edges: np.ndarray,
    normal_edges: np.ndarray,
    timestep: int = 0,
) -> FrameKinematics:
    """Bin one frame's particles along and normal to the free surface.

    Parameters
    ----------
    x, z : (N,) ndarray
        Particle centres (m).
    vx, vz : (N,) ndarray
        Velocities (m/s).
    is_large : (N,) ndarray of bool
        True for the large species.
    volume : (N,) ndarray
        Particle volumes (m^3).
    surface : (float, float)
        ``(a, b)`` of the surface line ``z_s = a + b x`` (m, dimensionless), see
        :func:`fit_surface`.
    along_edges : (A + 1,) ndarray
        Edges of the along-surface position ``x_f`` (m, the streamwise coordinate of the
        foot on the surface line), increasing.
    normal_edges : (M + 1,) ndarray
        Edges of the normal coordinate ``n`` (m), increasing, normally ``<= 0``.
    timestep : int
        Recorded in the result.

    Returns
    -------
    FrameKinematics
    """
    x = check_1d("x", x)
    n_part = x.shape[0]
    z = check_1d("z", z, n_part)
    vx = check_1d("vx", vx, n_part)
    vz = check_1d("vz", vz, n_part)
    is_large = check_1d("is_large", is_large, n_part).astype(bool)
    volume = check_1d("volume", volume, n_part)
    along_edges = np.asarray(along_edges, dtype=float)
    normal_edges = np.asarray(normal_edges, dtype=float)
    for name, e in (("along_edges", along_edges), ("normal_edges", normal_edges)):
        if e.ndim != 1 or e.size < 2 or np.any(np.diff(e) <= 0):
            raise AnalysisError(f"{name} must be an increasing (K + 1,) array with K >= 1")
    a, b = surface
    g = np.hypot(1.0, b)
    s = (x + b * (z - a)) / g ** 2  # streamwise position of the foot on the surface line
    nn = (z - a - b * x) / g
    u = (vx + b * vz) / g
    w = (vz - b * vx) / g
    na, nm = along_edges.size - 1, normal_edges.size - 1
    ia = np.searchsorted(along_edges, s, side="right") - 1
    im = np.searchsorted(normal_edges, nn, side="right") - 1
    inside = (ia >= 0) & (ia < na) & (im >= 0) & (im < nm)
    flat = (ia * nm + im)[inside]
    vol = volume[inside]
    lg = is_large[inside]
    size = na * nm

    def bsum(weights: np.ndarray | None, mask: np.ndarray | None = None) -> np.ndarray:
        idx = flat if mask is None else flat[mask]
        if weights is not None and mask is not None:
            weights = weights[mask]
        return np.bincount(idx, weights=weights, minlength=size).reshape(na, nm)

    return FrameKinematics(
        timestep=int(timestep),
        n_large=bsum(None, lg).astype(np.int64),
        n_small=bsum(None, ~lg).astype(np.int64),
        v_large=bsum(vol, lg),
        v_all=bsum(vol),
        vu_all=bsum(vol * u[inside]),
        vn_all=bsum(vol * nn[inside]),
        vw_all=bsum(vol * w[inside]),
        vw_large=bsum(vol * w[inside], lg),
        vu_large=bsum(vol * u[inside], lg),
    )


@dataclass(frozen=True)
class Kinematics:
    """Local kinematics over a series of frames, arrays of shape (A, M).

    Attributes
    ----------
    along_edges : (A + 1,) ndarray
        Along-surface bin edges, as streamwise positions of the foot on the surface (m).
    normal_edges : (M + 1,) ndarray
        Surface-normal bin edges (m).
    c_l, c_l_se : (A, M) ndarray
        Large-particle volume concentration and its standard error.
    u, u_se : (A, M) ndarray
        Mixture along-surface velocity (m/s) and standard error.
    u_large, u_large_se : (A, M) ndarray
        Along-surface velocity of the large particles (m/s, volume-weighted; NaN where
        none are) and standard error: with ``c_l`` it gives the large species' own
        along-surface flux, which the continuum model takes as the mixture's.
    shear_rate, shear_rate_se : (A, M) ndarray
        ``du/dn`` (1/s) and standard error.
    w_l, w_l_se : (A, M) ndarray
        Segregation velocity of the large particles, positive away from the bed (m/s),
        and standard error.
    n_large, n_small : (A, M) ndarray of int64
        Particle counts summed over frames.
    n_frames : (A, M) ndarray of int64
        Frames contributing a ``w_l`` value (both species present).
    """

    along_edges: np.ndarray
    normal_edges: np.ndarray
    c_l: np.ndarray
    c_l_se: np.ndarray
    u: np.ndarray
    u_se: np.ndarray
    shear_rate: np.ndarray
    shear_rate_se: np.ndarray
    w_l: np.ndarray
    w_l_se: np.ndarray
    u_large: np.ndarray
    u_large_se: np.ndarray
    n_large: np.ndarray
    n_small: np.ndarray
    n_frames: np.ndarray = field(repr=False)

    def to_pandas(self) -> "pd.DataFrame":
        """One row per bin: centres (m) and every quantity with its standard error."""
        import pandas as pd

        sc = 0.5 * (self.along_edges[1:] + self.along_edges[:-1])
        nc = 0.5 * (self.normal_edges[1:] + self.normal_edges[:-1])
        S, N = np.meshgrid(sc, nc, indexing="ij")
        cols = {
            "x_surface_m": S.ravel(), "n_m": N.ravel(),
            "n_large": self.n_large.ravel(), "n_small": self.n_small.ravel(),
            "n_frames": self.n_frames.ravel(),
            "c_l": self.c_l.ravel(), "c_l_se": self.c_l_se.ravel(),
            "u_m_s": self.u.ravel(), "u_se_m_s": self.u_se.ravel(),
            "shear_rate_1_s": self.shear_rate.ravel(), "shear_rate_se_1_s": self.shear_rate_se.ravel(),
            "w_l_m_s": self.w_l.ravel(), "w_l_se_m_s": self.w_l_se.ravel(),
            "u_large_m_s": self.u_large.ravel(), "u_large_se_m_s": self.u_large_se.ravel(),
        }
        return pd.DataFrame(cols)


def mean_se(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean, standard error and count over axis 0, ignoring NaN (SE NaN below 2 values)."""
    ok = np.isfinite(samples)
    count = ok.sum(axis=0)
    filled = np.where(ok, samples, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = filled.sum(axis=0) / count
        dev = np.where(ok, samples - mean, 0.0)
        var = (dev ** 2).sum(axis=0) / (count - 1)
        se = np.sqrt(var / count)
    mean = np.where(count > 0, mean, np.nan)
    se = np.where(count > 1, se, np.nan)
    return mean, se, count.astype(np.int64)


def _normal_gradient(u: np.ndarray, n: np.ndarray) -> np.ndarray:
    """d u / d n along the last axis, with u and its abscissa n of the same shape;
    central where both neighbours exist, else one-sided; NaN where u is NaN."""
    grad = np.full(u.shape, np.nan)
    m = u.shape[-1]
    if m < 2:
        return grad
    nan = np.full(u.shape[:-1], np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        for j in range(m):
            cen = (u[..., j + 1] - u[..., j - 1]) / (n[..., j + 1] - n[..., j - 1]) if 0 < j < m - 1 else nan
            fwd = (u[..., j + 1] - u[..., j]) / (n[..., j + 1] - n[..., j]) if j + 1 < m else nan
            bwd = (u[..., j] - u[..., j - 1]) / (n[..., j] - n[..., j - 1]) if j >= 1 else nan
            g = np.where(np.isfinite(cen), cen, np.where(np.isfinite(fwd), fwd, bwd))
            grad[..., j] = np.where(np.isfinite(u[..., j]), g, np.nan)
    return grad


def combine_kinematics(
    frames: Sequence[FrameKinematics],
    along_edges: np.ndarray,
    normal_edges: np.ndarray,
) -> Kinematics:
    """Combine per-frame sums into means and standard errors.

    Parameters
    ----------
    frames : sequence of FrameKinematics
        All with the bins given by the edges; combined in the order given (sort by
        timestep for a reproducible result).
    along_edges : (A + 1,) ndarray
        Along-surface edges (m).
    normal_edges : (M + 1,) ndarray
        Normal edges (m).

    Returns
    -------
    Kinematics
    """
    if not frames:
        raise AnalysisError("segregation kinematics need at least one frame; got none")
    along_edges = np.asarray(along_edges, dtype=float)
    normal_edges = np.asarray(normal_edges, dtype=float)
    shape = (along_edges.size - 1, normal_edges.size - 1)
    for f in frames:
        if f.v_all.shape != shape:
            raise AnalysisError(f"frame {f.timestep} has bins of shape {f.v_all.shape}, expected {shape}")
    v_all = np.stack([f.v_all for f in frames])
    v_l = np.stack([f.v_large for f in frames])
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.where(v_all > 0, v_l / v_all, np.nan)
        u = np.where(v_all > 0, np.stack([f.vu_all for f in frames]) / v_all, np.nan)
        n_mean = np.where(v_all > 0, np.stack([f.vn_all for f in frames]) / v_all, np.nan)
        w_mix = np.where(v_all > 0, np.stack([f.vw_all for f in frames]) / v_all, np.nan)
        w_large = np.where(v_l > 0, np.stack([f.vw_large for f in frames]) / v_l, np.nan)
        u_large = np.where(v_l > 0, np.stack([f.vu_large for f in frames]) / v_l, np.nan)
    both = (v_l > 0) & (v_all - v_l > 0)
    w_l = np.where(both, w_large - w_mix, np.nan)
    shear = _normal_gradient(u, n_mean)
    c_m, c_se, _ = mean_se(c)
    u_m, u_se, _ = mean_se(u)
    g_m, g_se, _ = mean_se(shear)
    w_m, w_se, n_fr = mean_se(w_l)
    ul_m, ul_se, _ = mean_se(u_large)
    return Kinematics(
        along_edges=along_edges, normal_edges=normal_edges,
        c_l=c_m, c_l_se=c_se, u=u_m, u_se=u_se, shear_rate=g_m, shear_rate_se=g_se,
        w_l=w_m, w_l_se=w_se, u_large=ul_m, u_large_se=ul_se,
        n_large=np.sum([f.n_large for f in frames], axis=0).astype(np.int64),
        n_small=np.sum([f.n_small for f in frames], axis=0).astype(np.int64),
        n_frames=n_fr,
    )
