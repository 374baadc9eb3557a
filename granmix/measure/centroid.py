"""The deposit of a heap: deposition times, streamwise profile, centroid and its uncertainty.

Physics brief §5, steps 2 to 5, on arrays (the run-level analysis that feeds them is
:func:`granmix.measure.deposit.analyse_run`):

- :func:`deposition_steps`: particles are followed by id across frames; a particle's
  deposition step is the first dump from which it is slow in every later dump.
- :func:`deposit_profile`: ``P`` streamwise bins over ``[0, L]``; in each, the
  depth-averaged *volume* concentration of large particles ``c_l,p = V_l,p / V_p``.
- :func:`centroid_offset`: ``xbar_l = sum_p(x_p c_l,p) / (L sum_p c_l,p)`` and the
  offset ``xbar_l - 0.5``.
- :func:`jackknife_centroid`: the uncertainty of ``xbar_l``, a delete-one-block
  jackknife over blocks of deposit laid down in successive time windows
  (see docs/analysis.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.core.errors import AnalysisError
from granmix.measure.surface import bin_edges, bin_index, check_1d

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = [
    "Profile",
    "Centroid",
    "deposition_steps",
    "deposit_profile",
    "centroid_offset",
    "xbar_from_volumes",
    "jackknife_centroid",
]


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
            "x_over_L": (self.centres - self.edges[0]) / self.heap_length,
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
    idx = bin_index(x, edges)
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


def xbar_from_volumes(v_large: np.ndarray, v_all: np.ndarray, centres: np.ndarray, length: float) -> float:
    """``xbar_l`` of binned volumes; NaN when no bin holds large particles.

    Parameters
    ----------
    v_large, v_all : (P,) ndarray
        Large and total volume per streamwise bin (m^3); empty bins count as ``c_l = 0``.
    centres : (P,) ndarray
        Bin centres (m).
    length : float
        ``L`` (m).

    Returns
    -------
    float
        ``sum_p(x_p c_l,p) / (L sum_p c_l,p)``.

    Examples
    --------
    >>> xbar_from_volumes(np.array([0.0, 1.0]), np.array([2.0, 2.0]), np.array([0.25, 0.75]), 1.0)
    0.75
    """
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
    full = xbar_from_volumes(tl, ta, centres, heap_length)
    c_full = float(tl.sum() / ta.sum()) if ta.sum() > 0 else float("nan")
    blocks = [xbar_from_volumes(v_large[b], v_all[b], centres, heap_length) for b in range(nb)]
    se = float("nan")
    c_se = float("nan")
    se_batch = float("nan")
    if nb >= 2:
        loo = np.array([xbar_from_volumes(tl - v_large[b], ta - v_all[b], centres, heap_length)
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
