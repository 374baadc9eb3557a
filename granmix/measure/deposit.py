"""Deposit analysis of a bounded-heap run: profile, centroid offset and its uncertainty.

Physics brief §5.  The steps, each a function here:

1. **Flowing layer** (:func:`free_surface`, :func:`flowing_layer_bottom`).  A particle
   is *flowing* when its in-plane speed ``sqrt(vx^2 + vz^2)`` is at least
   ``v_th = f * sqrt(g d_s)`` (default ``f = 0.1``; ``d_s`` the small diameter), else
   *slow*.  In each streamwise bin, the free surface is the top of the dense column
   (the equivalent solid height where the volume per slice falls below half its bulk
   value) and the bottom of the flowing layer the 5th percentile of the heights of the
   flowing particles below the surface (at least three needed).  ``delta`` is their difference,
   converted to a depth normal to the surface with the fitted surface angle.
2. **Deposition time** (:func:`deposition_steps`).  Particles are followed by id
   across frames; a particle's deposition step is the first dump from which it is slow
   in every later dump.
3. **Deposit** (:func:`deposit_profile`).  Deposited particles are those slow since
   their deposition step and below the flowing layer in the last frame.  ``P``
   streamwise bins over ``[0, L]``; in each, the depth-averaged *volume* concentration
   of large particles ``c_l,p = V_l,p / V_p``.
4. **Centroid** (:func:`centroid_offset`):
   ``xbar_l = sum_p(x_p c_l,p) / (L sum_p c_l,p)`` and the offset ``xbar_l - 0.5``.
5. **Time windows and uncertainty** (:func:`analyse_run`).  The frames are split into
   windows of deposition time; a window is *steady* when the centroid of all the
   volume it deposited lies within ``STEADY_TOL`` of ``L/2`` (a rising heap deposits
   evenly along its length; the start-up transient builds from the end wall).  The
   deposit from the first window after which every window is steady onward is used,
   unless the caller fixes the time range.  The uncertainty of ``xbar_l`` is the
   jackknife over blocks of deposit laid down in successive time windows
   (see docs/analysis.md).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.core.classify import classify_offset
from granmix.core.constants import GRAVITY, MIXED_BAND
from granmix.core.errors import AnalysisError, ConfigError, DumpFormatError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from granmix.measure.kinematics import Kinematics
    from granmix.measure.parallel import Communicator

__all__ = [
    "G",
    "STEADY_TOL",
    "MIXED_BAND",
    "SceneInfo",
    "Profile",
    "Centroid",
    "load_scene",
    "free_surface",
    "flowing_layer_bottom",
    "deposition_steps",
    "deposit_profile",
    "centroid_offset",
    "jackknife_centroid",
    "analyse_run",
    "RunAnalysis",
]

#: Gravitational acceleration (m/s^2), physics brief §4 (:data:`granmix.core.constants.GRAVITY`).
G: float = GRAVITY
#: A window is steady when its deposited-volume centroid is within this of L/2 (fraction of L).
STEADY_TOL: float = 0.1
#: Default threshold factor f in v_th = f * sqrt(g d_s).
THRESHOLD_FACTOR: float = 0.1


# --------------------------------------------------------------------------- scene


@dataclass(frozen=True)
class SceneInfo:
    """What the analysis needs from ``scene.json["derived"]``.

    Attributes
    ----------
    types : dict of int to (str, float, float)
        Atom type -> (species "small"/"large", diameter (m), density (kg/m^3)).
    dt : float
        Time step (s).
    heap_length : float
        Streamwise length ``L`` binned (m).
    feed_volume_fraction_large : float or None
        Feed ``c_l`` by volume, from the feed mass fraction and the densities.
    d_small : float
        Smallest particle diameter (m), the velocity scale ``sqrt(g d_s)``.
    d_large : float
        Largest particle diameter (m).
    """

    types: dict[int, tuple[str, float, float]]
    dt: float
    heap_length: float
    feed_volume_fraction_large: float | None
    d_small: float
    d_large: float


def load_scene(run_dir: str | os.PathLike[str]) -> SceneInfo:
    """Read ``RUN_DIR/scene.json`` and return the fields the analysis uses.

    Raises
    ------
    AnalysisError
        If the file is missing or its ``derived`` block lacks a field.
    """
    from granmix.runs.rundir import SCENE_JSON, read_scene_doc

    path = Path(run_dir) / SCENE_JSON
    try:
        doc = read_scene_doc(run_dir)
    except ConfigError as err:
        raise AnalysisError(f"{err} (docs/run-directory.md)") from err
    d = doc.get("derived")
    if not isinstance(d, dict):
        raise AnalysisError(f"{path}: has no 'derived' block")

    def need(key: str) -> Any:
        if key not in d:
            raise AnalysisError(f"{path}: derived.{key} is missing")
        return d[key]

    raw_types = need("types")
    types: dict[int, tuple[str, float, float]] = {}
    try:
        for key, val in raw_types.items():
            species = val["species"]
            if species not in ("small", "large"):
                raise AnalysisError(f"{path}: derived.types.{key}.species is {species!r}; "
                                    f"allowed: 'small', 'large'")
            types[int(key)] = (species, float(val["diameter"]), float(val["density"]))
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        raise AnalysisError(f"{path}: derived.types must map type -> {{species, diameter, density}} "
                            f"({err!r})") from err
    if not types:
        raise AnalysisError(f"{path}: derived.types is empty")
    dt = float(need("dt"))
    length = float(need("heap_length"))
    if not (dt > 0 and length > 0):
        raise AnalysisError(f"{path}: derived.dt ({dt}) and derived.heap_length ({length}) must be > 0")
    feed = None
    w = d.get("feed_mass_fraction_large")
    if w is not None:
        rho = {sp: dens for sp, _, dens in types.values()}
        w = float(w)
        if w <= 0:
            feed = 0.0
        elif w >= 1:
            feed = 1.0
        else:
            feed = (w / rho["large"]) / (w / rho["large"] + (1 - w) / rho["small"])
    diam = [dd for _, dd, _ in types.values()]
    return SceneInfo(types=types, dt=dt, heap_length=length, feed_volume_fraction_large=feed,
                     d_small=min(diam), d_large=max(diam))


# --------------------------------------------------------------------------- binning helpers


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


def _bin_index(x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Bin of each x; -1 outside [edges[0], edges[-1]] (the last edge belongs to the last bin)."""
    nb = edges.size - 1
    idx = np.searchsorted(edges, x, side="right") - 1
    idx[x == edges[-1]] = nb - 1
    idx[(idx < 0) | (idx >= nb)] = -1
    return idx


def _kth_of_flagged(z_sorted: np.ndarray, b_sorted: np.ndarray, flag_sorted: np.ndarray, nb: int,
                    quantile: float, min_count: int) -> np.ndarray:
    """Per bin, the ``quantile`` element (ascending) of the flagged particles, given
    particles sorted by (bin, z); NaN for bins with fewer than min_count flagged."""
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
    idx = _bin_index(x, edges) if _bins is None else _bins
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
    idx = _bin_index(x, edges)
    order = np.lexsort((z, idx))
    return _kth_of_flagged(z[order], idx[order], flowing[order], edges.size - 1, quantile, min_count)


def deposition_steps(first_seen: np.ndarray, last_flowing: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Deposition step of each particle: the first dump from which it stays slow.

    Parameters
    ----------
    first_seen : (N,) ndarray of int64
        First step at which each particle appears (a huge value if never seen).
    last_flowing : (N,) ndarray of int64
        Last step at which each particle was flowing (-1 if never).
    steps : (F,) ndarray of int64
        All dump steps, strictly increasing.

    Returns
    -------
    (N,) ndarray of int64
        The deposition step, or -1 where the particle is flowing in the last dump or
        was never seen.
    """
    first_seen = check_1d("first_seen", first_seen)
    last_flowing = check_1d("last_flowing", last_flowing, first_seen.shape[0])
    steps = check_1d("steps", steps)
    if steps.size == 0:
        raise AnalysisError("deposition steps need at least one dump step")
    if np.any(np.diff(steps) <= 0):
        raise AnalysisError("dump steps must be strictly increasing")
    nxt = np.searchsorted(steps, last_flowing, side="right")
    out = np.full(first_seen.shape, -1, dtype=np.int64)
    ok = nxt < steps.size
    out[ok] = steps[nxt[ok]]
    out = np.where(ok, np.maximum(out, first_seen), -1)
    out[first_seen > steps[-1]] = -1
    return out


# --------------------------------------------------------------------------- profile and centroid


@dataclass(frozen=True)
class Profile:
    """Streamwise deposit profile.

    Attributes
    ----------
    edges : (P + 1,) ndarray
        Bin edges (m).
    n_small, n_large : (P,) ndarray of int64
        Deposited particle counts.
    v_small, v_large : (P,) ndarray
        Deposited volumes (m^3).
    """

    edges: np.ndarray
    n_small: np.ndarray
    n_large: np.ndarray
    v_small: np.ndarray
    v_large: np.ndarray

    @property
    def centres(self) -> np.ndarray:
        """Bin centres ``x_p`` (m), (P,) ndarray."""
        return 0.5 * (self.edges[1:] + self.edges[:-1])

    @property
    def heap_length(self) -> float:
        """``L`` (m)."""
        return float(self.edges[-1] - self.edges[0])

    @property
    def c_l(self) -> np.ndarray:
        """Depth-averaged volume concentration of large particles, (P,); NaN in empty bins."""
        v = self.v_small + self.v_large
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(v > 0, self.v_large / v, np.nan)

    def to_pandas(self) -> "pd.DataFrame":
        """One row per bin, the table written to profile.csv."""
        import pandas as pd

        c = self.c_l
        return pd.DataFrame({
            "bin": np.arange(c.size),
            "x_lo_m": self.edges[:-1], "x_hi_m": self.edges[1:], "x_centre_m": self.centres,
            "x_over_L": self.centres / self.heap_length,
            "n_small": self.n_small, "n_large": self.n_large,
            "volume_small_m3": self.v_small, "volume_large_m3": self.v_large,
            "c_l": c,
        })


def deposit_profile(x: np.ndarray, is_large: np.ndarray, volume: np.ndarray, heap_length: float,
                    bins: int = 20) -> Profile:
    """Bin a deposit streamwise and measure its large-particle volume concentration.

    Parameters
    ----------
    x : (N,) ndarray
        Streamwise positions of the deposited particles (m); those outside
        ``[0, L]`` are left out.
    is_large : (N,) ndarray of bool
        True for the large species.
    volume : (N,) ndarray
        Particle volumes (m^3).
    heap_length : float
        ``L`` (m).
    bins : int
        Number of uniform bins ``P``.

    Returns
    -------
    Profile

    Examples
    --------
    >>> import numpy as np
    >>> p = deposit_profile(np.array([0.1, 0.1, 0.9]), np.array([True, False, True]),
    ...                     np.array([8.0, 1.0, 8.0]), heap_length=1.0, bins=2)
    >>> p.c_l.round(3).tolist()
    [0.889, 1.0]
    """
    x = check_1d("x", x)
    n = x.shape[0]
    is_large = check_1d("is_large", is_large, n).astype(bool)
    volume = check_1d("volume", volume, n).astype(float)
    if np.any(~np.isfinite(volume)) or np.any(volume <= 0):
        raise AnalysisError("particle volumes must be finite and > 0 m^3")
    edges = bin_edges(heap_length, bins)
    idx = _bin_index(x, edges)
    ok = idx >= 0
    lg = is_large & ok
    sm = ~is_large & ok
    return Profile(
        edges=edges,
        n_small=np.bincount(idx[sm], minlength=bins).astype(np.int64),
        n_large=np.bincount(idx[lg], minlength=bins).astype(np.int64),
        v_small=np.bincount(idx[sm], weights=volume[sm], minlength=bins),
        v_large=np.bincount(idx[lg], weights=volume[lg], minlength=bins),
    )


@dataclass(frozen=True)
class Centroid:
    """Normalised centroid of the large particles and its offset from 0.5."""

    xbar_l: float
    offset: float


def centroid_offset(c_l: np.ndarray, x_centres: np.ndarray, heap_length: float) -> Centroid:
    """Centroid ``xbar_l`` of the large particles over the heap, and ``xbar_l - 0.5``.

    ``xbar_l = sum_p(x_p c_l,p) / (L sum_p c_l,p)`` (physics brief §5); empty bins
    (NaN) contribute nothing.

    Parameters
    ----------
    c_l : (P,) ndarray
        Depth-averaged volume concentration of large particles per bin.
    x_centres : (P,) ndarray
        Bin centres (m).
    heap_length : float
        ``L`` (m).

    Returns
    -------
    Centroid

    Raises
    ------
    AnalysisError
        If no bin holds large particles (``xbar_l`` is then undefined).

    Examples
    --------
    >>> round(centroid_offset(np.full(20, 0.3), (np.arange(20) + 0.5) / 20, 1.0).xbar_l, 12)
    0.5
    """
    c = check_1d("c_l", c_l).astype(float)
    xc = check_1d("x_centres", x_centres, c.shape[0]).astype(float)
    c = np.where(np.isfinite(c), c, 0.0)
    total = c.sum()
    if not total > 0:
        raise AnalysisError("no large particles in the deposit: xbar_l is undefined")
    xbar = float(np.sum(xc * c) / total / heap_length)
    return Centroid(xbar_l=xbar, offset=xbar - 0.5)


def _xbar_from_volumes(v_large: np.ndarray, v_all: np.ndarray, centres: np.ndarray, length: float) -> float:
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.where(v_all > 0, v_large / v_all, 0.0)
    total = c.sum()
    if not total > 0:
        return float("nan")
    return float(np.sum(centres * c) / total / length)


def jackknife_centroid(v_large: np.ndarray, v_all: np.ndarray, centres: np.ndarray,
                       heap_length: float) -> dict[str, Any]:
    """Delete-one-block jackknife of ``xbar_l`` and of the mean deposit concentration.

    Parameters
    ----------
    v_large, v_all : (B, P) ndarray
        Deposited large and total volume (m^3) per time block and streamwise bin.
    centres : (P,) ndarray
        Bin centres (m).
    heap_length : float
        ``L`` (m).

    Returns
    -------
    dict
        ``xbar_l``, ``xbar_l_se`` (jackknife), ``xbar_l_blocks`` (each block alone),
        ``xbar_l_se_batch`` (standard deviation of the block values over sqrt(B)),
        ``c_deposit`` and ``c_deposit_se``; standard errors are NaN when B < 2.
    """
    v_large = np.asarray(v_large, dtype=float)
    v_all = np.asarray(v_all, dtype=float)
    if v_large.ndim != 2 or v_large.shape != v_all.shape:
        raise AnalysisError(f"v_large and v_all must be (B, P) arrays of one shape, got "
                            f"{v_large.shape} and {v_all.shape}")
    nb = v_large.shape[0]
    tl, ta = v_large.sum(axis=0), v_all.sum(axis=0)
    full = _xbar_from_volumes(tl, ta, centres, heap_length)
    c_full = float(tl.sum() / ta.sum()) if ta.sum() > 0 else float("nan")
    blocks = [_xbar_from_volumes(v_large[b], v_all[b], centres, heap_length) for b in range(nb)]
    se = float("nan")
    c_se = float("nan")
    se_batch = float("nan")
    if nb >= 2:
        loo = np.array([_xbar_from_volumes(tl - v_large[b], ta - v_all[b], centres, heap_length)
                        for b in range(nb)])
        cl = np.array([(tl.sum() - v_large[b].sum()) / (ta.sum() - v_all[b].sum())
                       if ta.sum() - v_all[b].sum() > 0 else np.nan for b in range(nb)])
        if np.all(np.isfinite(loo)):
            se = float(np.sqrt((nb - 1) / nb * np.sum((loo - loo.mean()) ** 2)))
        if np.all(np.isfinite(cl)):
            c_se = float(np.sqrt((nb - 1) / nb * np.sum((cl - cl.mean()) ** 2)))
        bl = np.array(blocks)
        if np.all(np.isfinite(bl)):
            se_batch = float(bl.std(ddof=1) / np.sqrt(nb))
    return {"xbar_l": full, "xbar_l_se": se, "xbar_l_blocks": blocks, "xbar_l_se_batch": se_batch,
            "c_deposit": c_full, "c_deposit_se": c_se}


# --------------------------------------------------------------------------- whole run


@dataclass
class _FrameStats:
    timestep: int
    z_surface: np.ndarray           # (P,)
    z_bottom: np.ndarray            # (T, P) one row per threshold
    slope: float                    # fitted surface slope dz/dx (NaN if not fitted)
    n_particles: int
    n_unknown_type: int
    kinematics: Any = None


@dataclass
class RunAnalysis:
    """Result of :func:`analyse_run` (on rank 0).

    Attributes
    ----------
    metrics : dict
        Everything written to metrics.json.
    profile : Profile
        The deposit profile of the selected time range.
    kinematics : Kinematics or None
        Local segregation kinematics, when requested.
    """

    metrics: dict[str, Any]
    profile: Profile
    kinematics: "Kinematics | None" = None


def _grow(a: np.ndarray, n: int, fill: int) -> np.ndarray:
    if a.size >= n:
        return a
    out = np.full(max(n, 2 * a.size), fill, dtype=a.dtype)
    out[:a.size] = a
    return out


_BIG = np.iinfo(np.int64).max


def analyse_run(
    run_dir: str | os.PathLike[str],
    bins: int = 20,
    threshold: float | None = None,
    threshold_factor: float = THRESHOLD_FACTOR,
    blocks: int = 8,
    t_start: float | None = None,
    t_end: float | None = None,
    kinematics: bool = False,
    kinematics_along_bins: int = 4,
    kinematics_normal_bins: int = 10,
    require_finished: bool = True,
    dumps: Sequence[str | os.PathLike[str]] | None = None,
    comm: "Communicator | None" = None,
) -> RunAnalysis | None:
    """Measure a heap run's deposit: profile, ``xbar_l`` with uncertainty, ``delta``.

    Parameters
    ----------
    run_dir : path
        The run directory (docs/run-directory.md).
    bins : int
        Number of streamwise bins ``P`` over ``[0, L]``.
    threshold : float, optional
        Speed threshold ``v_th`` (m/s) separating flowing from slow particles.
        Default ``threshold_factor * sqrt(g d_s)``.
    threshold_factor : float
        ``f`` in the default threshold.
    blocks : int
        Number of time blocks for the jackknife (and of windows for the transient
        detection).
    t_start, t_end : float, optional
        Use only deposit laid down in ``[t_start, t_end]`` (s of simulated time).
        When neither is given, the start-up transient is detected and excluded.
    kinematics : bool
        Also measure local segregation kinematics in the flowing layer.
    kinematics_along_bins, kinematics_normal_bins : int
        Bins along the surface (over the heap length) and normal to it (of thickness
        ``d_l``, from the surface down).
    require_finished : bool
        Refuse a directory without run.json.
    dumps : sequence of paths, optional
        Dump files to read instead of ``RUN_DIR/post/dump.*.liggghts[.gz]``.
    comm : Communicator, optional
        Share frames among MPI ranks (granmix.measure.parallel.world()); default serial.

    Returns
    -------
    RunAnalysis on rank 0, None on the other ranks.
    """
    from granmix.measure.dumps import dump_files, read_frames
    from granmix.measure.parallel import Communicator

    wall0 = time.perf_counter()
    comm = comm or Communicator(None)
    run_dir = Path(run_dir)
    scene = load_scene(run_dir)
    from granmix.runs.rundir import is_finished, read_run_record

    run_info: dict[str, Any] = read_run_record(run_dir) if is_finished(run_dir) else {}
    if not run_info and require_finished:
        raise AnalysisError(f"{run_dir}: no run.json, so the run has not finished "
                            f"(docs/run-directory.md); pass --allow-unfinished to analyse it anyway")
    files = [Path(p) for p in dumps] if dumps is not None else dump_files(run_dir)
    if not files:
        raise AnalysisError(f"{run_dir}: no dump files post/dump.<step>.liggghts[.gz]")
    if blocks < 1:
        raise AnalysisError(f"blocks must be >= 1, got {blocks}")
    if t_start is not None and t_end is not None and not t_end > t_start:
        raise AnalysisError(f"t_end ({t_end} s) must be after t_start ({t_start} s)")

    v_th = threshold if threshold is not None else threshold_factor * math.sqrt(G * scene.d_small)
    if not v_th > 0:
        raise AnalysisError(f"the speed threshold must be > 0 m/s, got {v_th}")
    thresholds = np.array([v_th, 0.5 * v_th, 2.0 * v_th])
    edges = bin_edges(scene.heap_length, bins)
    type_ids = np.array(sorted(scene.types), dtype=np.int64)
    tmax = int(type_ids.max())
    large_of_type = np.zeros(tmax + 1, dtype=bool)
    known_type = np.zeros(tmax + 1, dtype=bool)
    radius_of_type = np.zeros(tmax + 1)
    for t, (sp, dd, _) in scene.types.items():
        large_of_type[t] = sp == "large"
        known_type[t] = True
        radius_of_type[t] = 0.5 * dd
    k_along = np.linspace(0.0, scene.heap_length, kinematics_along_bins + 1)
    k_normal = np.linspace(-kinematics_normal_bins * scene.d_large, 0.0, kinematics_normal_bins + 1)

    # Which frames does this rank convert?  With several files, whole files are shared;
    # with one multi-frame file, frames are shared round-robin.
    share_files = len(files) >= comm.size
    my_files = [f for i, f in enumerate(files) if comm.owns(i)] if share_files else files
    select = None if share_files else comm.owns

    first_seen = np.full(0, _BIG, dtype=np.int64)
    last_flow = np.full((thresholds.size, 0), -1, dtype=np.int64)
    stats: list[_FrameStats] = []
    last_frame: dict[str, Any] | None = None
    error: BaseException | None = None
    try:
        columns_needed = ("id", "type", "x", "z", "vx", "vz")
        for frame in read_frames(my_files, columns=columns_needed, optional_columns=("radius",),
                                 select=select):
            ids = frame["id"].astype(np.int64)
            types = frame["type"].astype(np.int64)
            known = (types >= 0) & (types <= tmax)
            known[known] = known_type[types[known]]
            n_unknown = int((~known).sum())
            if n_unknown:
                ids, types = ids[known], types[known]
                x, z = frame["x"][known], frame["z"][known]
                vx, vz = frame["vx"][known], frame["vz"][known]
                r = frame["radius"][known] if "radius" in frame else radius_of_type[types]
            else:  # the usual case: no copies
                x, z, vx, vz = frame["x"], frame["z"], frame["vx"], frame["vz"]
                r = frame["radius"] if "radius" in frame else radius_of_type[types]
            if ids.size and ids.min() < 0:
                raise DumpFormatError(f"{frame.path}: line {frame.line}: negative particle id {ids.min()}")
            speed = np.hypot(vx, vz)
            n_need = int(ids.max()) + 1 if ids.size else 0
            if n_need > first_seen.size:
                first_seen = _grow(first_seen, n_need, _BIG)
                grown = np.full((thresholds.size, first_seen.size), -1, dtype=np.int64)
                grown[:, :last_flow.shape[1]] = last_flow
                last_flow = grown
            step = frame.timestep
            first_seen[ids] = np.minimum(first_seen[ids], step)
            zb = np.empty((thresholds.size, bins))
            vol = 4.0 / 3.0 * np.pi * r ** 3
            pb = _bin_index(x, edges)
            zs = free_surface(x, z, vol, edges, scene.d_large, _bins=pb)
            ok = np.isfinite(zs)
            zs_of = np.where(pb >= 0, zs[np.clip(pb, 0, bins - 1)], np.nan)
            under = ~(z > zs_of)  # at or below the surface (NaN surface: keep)
            order = np.lexsort((z, pb))
            z_o, b_o, u_o = z[order], pb[order], under[order]
            for k, vt in enumerate(thresholds):
                fl = speed >= vt
                last_flow[k, ids[fl]] = step
                zb[k] = _kth_of_flagged(z_o, b_o, fl[order] & u_o, bins, 0.05, 3)
            slope = float(np.polyfit(0.5 * (edges[1:] + edges[:-1])[ok], zs[ok], 1)[0]) if ok.sum() >= 2 else float("nan")
            kin = None
            if kinematics and ok.sum() >= 2:
                from granmix.measure.kinematics import frame_kinematics

                b, a = np.polyfit(0.5 * (edges[1:] + edges[:-1])[ok], zs[ok], 1)
                lg = large_of_type[types]
                kin = frame_kinematics(x, z, vx, vz, lg, vol, (float(a), float(b)),
                                       k_along, k_normal, timestep=step)
            stats.append(_FrameStats(step, zs, zb, slope, int(ids.size), n_unknown, kin))
            if last_frame is None or step > last_frame["timestep"]:
                last_frame = {"timestep": step, "ids": ids, "types": types, "x": x, "z": z, "r": r,
                              "speed": speed, "path": frame.path}
    except BaseException as err:  # every rank must learn of a failure, or the others hang
        error = err
    comm.agree(error)

    # Reduce: sizes, then exact integer min/max.
    n_ids = comm.allreduce_int(first_seen.size, "max")
    first_seen = _grow(first_seen, n_ids, _BIG)[:n_ids]
    lf = np.full((thresholds.size, n_ids), -1, dtype=np.int64)
    lf[:, :last_flow.shape[1]] = last_flow[:, :n_ids]
    first_seen_all = comm.reduce_array(np.ascontiguousarray(first_seen), "min")
    last_flow_all = comm.reduce_array(lf, "max")
    gathered = comm.gather(stats)
    my_last = last_frame["timestep"] if last_frame is not None else -1
    last_step = comm.allreduce_int(my_last, "max")
    owner = comm.gather(comm.rank if my_last == last_step else comm.size)
    owner_rank = comm.bcast(min(owner) if owner is not None else 0)
    final = comm.send_to_root(last_frame if comm.rank == owner_rank else None, owner_rank)
    if not comm.is_root:
        return None
    assert gathered is not None and first_seen_all is not None and last_flow_all is not None
    all_stats = sorted((s for part in gathered for s in part), key=lambda s: s.timestep)
    if not all_stats or final is None:
        raise AnalysisError(f"{run_dir}: the dump files hold no frames")
    steps = np.array([s.timestep for s in all_stats], dtype=np.int64)
    dup = steps[1:][np.diff(steps) == 0]
    if dup.size:
        raise AnalysisError(f"{run_dir}: two dump frames have the same timestep {int(dup[0])}")
    times = steps * scene.dt

    return _finish(run_dir, scene, run_info, edges, thresholds, all_stats, steps, times,
                   first_seen_all, last_flow_all, final, blocks, t_start, t_end,
                   kinematics, k_along, k_normal, comm.size, wall0, threshold is None, threshold_factor)


def _finish(run_dir: Path, scene: SceneInfo, run_info: dict[str, Any], edges: np.ndarray,
            thresholds: np.ndarray, stats: list[_FrameStats], steps: np.ndarray, times: np.ndarray,
            first_seen: np.ndarray, last_flow: np.ndarray, final: dict[str, Any], blocks: int,
            t_start: float | None, t_end: float | None, kinematics: bool, k_along: np.ndarray,
            k_normal: np.ndarray, ranks: int, wall0: float, default_threshold: bool,
            threshold_factor: float) -> RunAnalysis:
    L = scene.heap_length
    bins = edges.size - 1
    centres = 0.5 * (edges[1:] + edges[:-1])
    nf = steps.size
    fid = final["ids"]
    large_of = {t: sp == "large" for t, (sp, _, _) in scene.types.items()}
    lg = np.array([large_of[int(t)] for t in final["types"]], dtype=bool) if fid.size else np.zeros(0, bool)
    vol = 4.0 / 3.0 * np.pi * final["r"] ** 3
    pbin = _bin_index(final["x"].copy(), edges)

    def deposit_frames(k: int) -> np.ndarray:
        """Frame index of deposition of each final-frame particle (-1: not deposited)."""
        dep = deposition_steps(first_seen[fid], last_flow[k, fid], steps)
        zb = stats[-1].z_bottom[k]
        below = np.ones(fid.size, dtype=bool)
        inb = pbin >= 0
        zlim = zb[pbin[inb]]
        below[inb] = ~(np.isfinite(zlim) & (final["z"][inb] >= zlim))
        ok = (dep >= 0) & below & inb
        out = np.full(fid.size, -1, dtype=np.int64)
        out[ok] = np.searchsorted(steps, dep[ok])
        return out

    dep_frame = [deposit_frames(k) for k in range(thresholds.size)]

    def volumes_by_group(df: np.ndarray, groups: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        vl = np.zeros((len(groups), bins))
        va = np.zeros((len(groups), bins))
        for g, frames in enumerate(groups):
            m = np.isin(df, frames) & (pbin >= 0)
            va[g] = np.bincount(pbin[m], weights=vol[m], minlength=bins)
            ml = m & lg
            vl[g] = np.bincount(pbin[ml], weights=vol[ml], minlength=bins)
        return vl, va

    # Windows over all frames: the time series, and the transient detection.
    n_win = min(blocks, nf)
    windows = [w for w in np.array_split(np.arange(nf), n_win) if w.size]
    wl, wa = volumes_by_group(dep_frame[0], windows)
    series = []
    steady = []
    for g, w in enumerate(windows):
        vtot = wa[g].sum()
        xv = float(np.sum(centres * wa[g]) / vtot / L) if vtot > 0 else float("nan")
        is_steady = bool(vtot > 0 and abs(xv - 0.5) <= STEADY_TOL)
        steady.append(is_steady)
        series.append({
            "t_start_s": float(times[w[0] - 1]) if w[0] > 0 else 0.0,
            "t_end_s": float(times[w[-1]]),
            "frames": [int(w[0]), int(w[-1])],
            "n_deposited": int(np.isin(dep_frame[0], w).sum()),
            "deposit_centroid": xv,
            "steady": is_steady,
            "xbar_l": _xbar_from_volumes(wl[g], wa[g], centres, L),
        })
    selection: dict[str, Any]
    if t_start is not None or t_end is not None:
        lo = -math.inf if t_start is None else t_start
        hi = math.inf if t_end is None else t_end
        chosen = np.flatnonzero((times >= lo) & (times <= hi))
        selection = {"method": "time range given", "t_start_s": t_start, "t_end_s": t_end}
        if chosen.size == 0:
            raise AnalysisError(f"no dump frame lies in the requested time range [{t_start}, {t_end}] s; "
                                f"frames span {times[0]:.6g} to {times[-1]:.6g} s")
    else:
        first_steady = None
        for g in range(len(windows)):
            if all(steady[h] or series[h]["n_deposited"] == 0 for h in range(g, len(windows))) and steady[g]:
                first_steady = g
                break
        if first_steady is None:
            chosen = np.arange(nf)
            selection = {"method": "no steady window found: all deposit used", "steady": False}
        else:
            chosen = np.arange(windows[first_steady][0], nf)
            selection = {"method": "transient excluded automatically", "steady": True,
                         "windows_excluded": first_steady}
        selection["t_start_s"] = float(times[chosen[0] - 1]) if chosen[0] > 0 else 0.0
        selection["t_end_s"] = float(times[-1])
    n_blk = min(blocks, chosen.size)
    groups = [g for g in np.array_split(chosen, n_blk) if g.size]

    def measure(k: int) -> tuple[dict[str, Any], np.ndarray, np.ndarray]:
        vl, va = volumes_by_group(dep_frame[k], groups)
        return jackknife_centroid(vl, va, centres, L), vl, va

    main, vl, va = measure(0)
    sens = {name: measure(k)[0]["xbar_l"] for name, k in (("half", 1), ("double", 2))}
    m_sel = np.isin(dep_frame[0], chosen) & (pbin >= 0)
    profile = Profile(
        edges=edges,
        n_small=np.bincount(pbin[m_sel & ~lg], minlength=bins).astype(np.int64),
        n_large=np.bincount(pbin[m_sel & lg], minlength=bins).astype(np.int64),
        v_small=va.sum(axis=0) - vl.sum(axis=0),
        v_large=vl.sum(axis=0),
    )
    if not m_sel.any():
        raise AnalysisError(f"{run_dir}: no deposited particles in the selected time range "
                            f"[{selection.get('t_start_s')}, {selection.get('t_end_s')}] s")
    if profile.v_large.sum() > 0:
        cen = centroid_offset(profile.c_l, centres, L)
    else:  # a pure small feed: the centroid is undefined, the rest is still measured
        cen = Centroid(xbar_l=float("nan"), offset=float("nan"))
    m_all = (dep_frame[0] >= 0) & (pbin >= 0)
    all_prof = deposit_profile(final["x"][m_all], lg[m_all], vol[m_all], L, bins)
    xbar_all = _xbar_from_volumes(all_prof.v_large, all_prof.v_small + all_prof.v_large, centres, L)

    # Flowing layer over the selected frames.
    sel_stats = [stats[i] for i in chosen]
    depth = np.concatenate([s.z_surface - s.z_bottom[0] for s in sel_stats])
    depth = depth[np.isfinite(depth)]
    slopes = np.array([s.slope for s in sel_stats])
    slopes = slopes[np.isfinite(slopes)]
    angle = float(np.degrees(np.arctan(-np.median(slopes)))) if slopes.size else float("nan")
    if depth.size:
        dv = float(np.median(depth))
        q25, q75 = (float(v) for v in np.percentile(depth, [25, 75]))
    else:
        dv = q25 = q75 = float("nan")
    cosang = math.cos(math.radians(angle)) if math.isfinite(angle) else float("nan")

    se = main["xbar_l_se"]
    c_feed = scene.feed_volume_fraction_large
    offset = cen.offset
    cls = classify_offset(offset, se)
    wall = run_info.get("wall_time_s")
    metrics: dict[str, Any] = {
        "xbar_l": cen.xbar_l,
        "offset": offset,
        "xbar_l_se": se,
        "uncertainty": {
            "method": "delete-one-block jackknife over deposit laid down in successive time windows",
            "blocks": len(groups),
            "xbar_l_blocks": main["xbar_l_blocks"],
            "xbar_l_se_batch_means": main["xbar_l_se_batch"],
        },
        "class": cls,
        "mixed_band": MIXED_BAND,
        "bins": bins,
        "heap_length_m": L,
        "deposit": {
            "n_particles": int(m_sel.sum()),
            "n_large": int((m_sel & lg).sum()),
            "n_small": int((m_sel & ~lg).sum()),
            "volume_m3": float(va.sum()),
            "c_deposit": main["c_deposit"],
            "c_deposit_se": main["c_deposit_se"],
            "c_bins_mean": float(np.nanmean(profile.c_l)),
            "c_feed": c_feed,
            "mass_balance_z": (float((main["c_deposit"] - c_feed) / main["c_deposit_se"])
                               if c_feed is not None and main["c_deposit_se"] > 0 else None),
        },
        "selection": selection,
        "xbar_l_whole_deposit": xbar_all,
        "windows": series,
        "flowing_layer": {
            "criterion": ("flowing: in-plane speed sqrt(vx^2 + vz^2) >= v_th; free surface per streamwise "
                          "bin: equivalent solid height of the dense column (slices of one large diameter "
                          "holding at least half the bulk volume); flowing-layer bottom: 5th percentile of "
                          "the heights of flowing particles below the surface, per bin"),
            "threshold_m_s": float(thresholds[0]),
            "threshold_rule": (f"{threshold_factor} * sqrt(g d_s)" if default_threshold else "given"),
            "delta_m": dv * cosang if math.isfinite(dv) else float("nan"),
            "delta_vertical_m": dv,
            "delta_vertical_iqr_m": [q25, q75],
            "delta_over_d_l": dv * cosang / scene.d_large if math.isfinite(dv) else float("nan"),
            "surface_angle_deg": angle,
            "sensitivity": {
                "threshold_half_m_s": float(thresholds[1]),
                "threshold_double_m_s": float(thresholds[2]),
                "xbar_l_half": sens["half"],
                "xbar_l_double": sens["double"],
                "dxbar_l_half": sens["half"] - main["xbar_l"],
                "dxbar_l_double": sens["double"] - main["xbar_l"],
            },
        },
        "frames": {
            "n": int(nf), "first_step": int(steps[0]), "last_step": int(steps[-1]),
            "particles_last": int(fid.size),
            "unknown_type_rows_last": int(stats[-1].n_unknown_type),
        },
        "simulated_time_s": float(times[-1]),
        "run_wall_time_s": float(wall) if isinstance(wall, (int, float)) else None,
        "analysis_wall_time_s": time.perf_counter() - wall0,
        "analysis_ranks": ranks,
    }
    kin = None
    if kinematics:
        from granmix.measure.kinematics import combine_kinematics

        per = [s.kinematics for s in sel_stats if s.kinematics is not None]
        if not per:
            raise AnalysisError(f"{run_dir}: no frame allowed a surface fit for the kinematics")
        kin = combine_kinematics(per, k_along, k_normal)
        metrics["kinematics"] = {"frames": len(per), "along_bins": int(k_along.size - 1),
                                 "normal_bins": int(k_normal.size - 1),
                                 "normal_bin_m": float(k_normal[1] - k_normal[0])}
    return RunAnalysis(metrics=metrics, profile=profile, kinematics=kin)
