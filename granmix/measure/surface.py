"""Geometry of one frame of a heap: streamwise bins, free surface, flowing-layer bottom.

Physics brief §5, step 1.  A particle is *flowing* when its in-plane speed
``sqrt(vx^2 + vz^2)`` is at least a threshold ``v_th``, else *slow*.  In each
streamwise bin the free surface (:func:`free_surface`) is the top of the dense column
(the equivalent solid height where the volume per slice falls below half its bulk
value) and the bottom of the flowing layer (:func:`flowing_layer_bottom`) the 5th
percentile of the heights of the flowing particles below the surface (at least three
needed).  The deposit analysis (:mod:`granmix.measure.deposit`) and the kinematics
(:mod:`granmix.measure.kinematics`) both measure frames with these functions.
"""

from __future__ import annotations

import math

import numpy as np

from granmix.core.errors import AnalysisError

__all__ = [
    "check_1d",
    "bin_edges",
    "bin_index",
    "kth_of_flagged",
    "free_surface",
    "flowing_layer_bottom",
]


def check_1d(name: str, a: np.ndarray, n: int | None = None) -> np.ndarray:
    """``a`` as an (N,) array, of length ``n`` when given; AnalysisError otherwise."""
    a = np.asarray(a)
    if a.ndim != 1:
        raise AnalysisError(f"{name} must be an (N,) array, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise AnalysisError(f"{name} must have length N = {n} like x, got {a.shape[0]}")
    return a


def bin_edges(heap_length: float, bins: int) -> np.ndarray:
    """Uniform streamwise edges over ``[0, L]``: (bins + 1,) ndarray (m)."""
    if bins < 1:
        raise AnalysisError(f"the number of streamwise bins must be >= 1, got {bins}")
    if not heap_length > 0:
        raise AnalysisError(f"heap_length must be > 0 m, got {heap_length}")
    return np.linspace(0.0, heap_length, bins + 1)


def bin_index(x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Streamwise bin of each position.

    Parameters
    ----------
    x : (N,) ndarray
        Positions (m).
    edges : (P + 1,) ndarray
        Increasing bin edges (m).

    Returns
    -------
    (N,) ndarray of int64
        Bin index in ``0 .. P - 1``; -1 outside ``[edges[0], edges[-1]]`` (the last
        edge belongs to the last bin).

    Examples
    --------
    >>> bin_index(np.array([-0.1, 0.0, 0.5, 1.0, 1.5]), np.array([0.0, 0.5, 1.0])).tolist()
    [-1, 0, 1, 1, -1]
    """
    nb = edges.size - 1
    idx = np.searchsorted(edges, x, side="right") - 1
    idx[x == edges[-1]] = nb - 1
    idx[(idx < 0) | (idx >= nb)] = -1
    return idx


def kth_of_flagged(z_sorted: np.ndarray, b_sorted: np.ndarray, flag_sorted: np.ndarray, nb: int,
                    quantile: float, min_count: int) -> np.ndarray:
    """Per bin, the ``quantile`` element (ascending) of the heights of flagged particles.

    Parameters
    ----------
    z_sorted : (N,) ndarray
        Heights (m) of particles sorted by (bin, height).
    b_sorted : (N,) ndarray of int64
        Their bins (:func:`bin_index`; -1 is left out).
    flag_sorted : (N,) ndarray of bool
        Which particles count.
    nb : int
        Number of bins ``P``.
    quantile : float
        In ``[0, 1)``: the element ``floor(quantile (n - 1))`` of the ``n`` flagged heights.
    min_count : int
        Bins with fewer flagged particles get NaN.

    Returns
    -------
    (P,) ndarray
        Height (m) per bin, NaN where too few particles are flagged.
    """
    out = np.full(nb, np.nan)
    sel = np.flatnonzero(flag_sorted & (b_sorted >= 0))
    if sel.size == 0:
        return out
    bs = b_sorted[sel]
    counts = np.bincount(bs, minlength=nb)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ok = counts >= max(1, min_count)
    pick = starts[ok] + np.floor(quantile * (counts[ok] - 1)).astype(np.int64)
    out[ok] = z_sorted[sel[pick]]
    return out


def free_surface(x: np.ndarray, z: np.ndarray, volume: np.ndarray, edges: np.ndarray,
                 slice_thickness: float, fraction: float = 0.5,
                 _bins: np.ndarray | None = None) -> np.ndarray:
    """Free-surface height in each streamwise bin, from the solid volume per height.

    In each bin the particle volume is histogrammed in horizontal slices of thickness
    ``h`` (by particle centre), on a grid of multiples of ``h``.  The dense column is
    the run of slices holding at least ``fraction`` of the bulk value, starting from
    the lowest such slice and ending at the first two consecutive slices below it; the bulk value is the median over the run's
    inner slices (found iteratively from the 90th percentile of the occupied slices).
    With ``j`` the top slice of the run, the surface is the equivalent solid height
    ``z_lo(j) + h (v_j + v_{j+1}) / v_bulk``.  For a column of uniform packing up to
    height ``H`` this returns ``H`` exactly.  Material above a dilute gap (particles
    packed in the feed insertion region, a falling feed stream, bouncing particles) is
    not part of the column and does not move it.

    Parameters
    ----------
    x, z : (N,) ndarray
        Particle centres (m).
    volume : (N,) ndarray
        Particle volumes (m^3).
    edges : (P + 1,) ndarray
        Streamwise bin edges (m).
    slice_thickness : float
        ``h`` (m); about one large diameter.
    fraction : float
        Fraction of the bulk volume per slice that counts as dense.

    Returns
    -------
    (P,) ndarray
        Surface height (m); NaN where a bin holds no dense column.
    """
    x = check_1d("x", x)
    z = check_1d("z", z, x.shape[0])
    volume = check_1d("volume", volume, x.shape[0])
    if not slice_thickness > 0:
        raise AnalysisError(f"slice_thickness must be > 0 m, got {slice_thickness}")
    if not 0 < fraction < 1:
        raise AnalysisError(f"fraction must be in (0, 1), got {fraction}")
    nb = edges.size - 1
    out = np.full(nb, np.nan)
    idx = bin_index(x, edges) if _bins is None else _bins
    ok = (idx >= 0) & np.isfinite(z)
    if not ok.any():
        return out
    h = float(slice_thickness)
    z0 = math.floor(float(np.min(z[ok])) / h) * h  # slices on a fixed grid, multiples of h
    js = np.floor((z[ok] - z0) / h).astype(np.int64)
    ns = int(js.max()) + 2
    hist = np.bincount(idx[ok] * ns + js, weights=volume[ok], minlength=nb * ns).reshape(nb, ns)
    for p in range(nb):
        v = hist[p]
        occ = np.flatnonzero(v > 0)
        if occ.size == 0:
            continue
        bulk = float(np.percentile(v[occ], 90))
        top = -1
        for _ in range(3):
            lo, top = _dense_run(v, fraction * bulk)
            if top < 0:
                break
            run = v[lo:top + 1]
            new_bulk = float(np.median(run[1:-1])) if run.size >= 3 else float(run.max())
            if new_bulk == bulk:
                break
            bulk = new_bulk
        if top < 0 or not bulk > 0:
            continue
        above = v[top + 1] if top + 1 < ns else 0.0
        out[p] = z0 + top * h + h * (v[top] + above) / bulk
    return out


def _dense_run(v: np.ndarray, limit: float) -> tuple[int, int]:
    """First and last slice of the run of slices >= limit that starts at the lowest such
    slice and ends below the first two consecutive slices under the limit (a single
    thin slice is counting noise: a slice holds only a handful of particles);
    (-1, -1) if there is none."""
    dense = v >= limit
    if not dense.any():
        return -1, -1
    lo = int(np.argmax(dense))
    d = dense[lo:]
    gap2 = np.flatnonzero(~d[:-1] & ~d[1:]) if d.size >= 2 else np.zeros(0, dtype=np.int64)
    end = int(gap2[0]) if gap2.size else d.size
    top = lo + int(np.flatnonzero(d[:end]).max())
    return lo, top


def flowing_layer_bottom(x: np.ndarray, z: np.ndarray, flowing: np.ndarray, edges: np.ndarray,
                         quantile: float = 0.05, min_count: int = 3) -> np.ndarray:
    """Height of the bottom of the flowing layer in each streamwise bin.

    Parameters
    ----------
    x, z : (N,) ndarray
        Particle centres (m).
    flowing : (N,) ndarray of bool
        True for particles at or above the speed threshold.
    edges : (P + 1,) ndarray
        Bin edges (m).
    quantile : float
        The bottom is this quantile of the flowing particles' heights in the bin.
    min_count : int
        Bins with fewer flowing particles get NaN (no flowing layer).

    Returns
    -------
    (P,) ndarray
        Height (m), NaN where the bin has no flowing layer.
    """
    x = check_1d("x", x)
    z = check_1d("z", z, x.shape[0])
    flowing = check_1d("flowing", flowing, x.shape[0]).astype(bool)
    if not 0 <= quantile < 1:
        raise AnalysisError(f"quantile must be in [0, 1), got {quantile}")
    idx = bin_index(x, edges)
    order = np.lexsort((z, idx))
    return kth_of_flagged(z[order], idx[order], flowing[order], edges.size - 1, quantile, min_count)
