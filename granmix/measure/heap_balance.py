"""The large species' mass balance in a heap's flowing layer: the segregation velocity the
layer's own evolution along the surface implies, against the one measured directly.

The heap calibration (:mod:`granmix.measure.heap_layer`) measures ``w_l`` directly, as the
mean surface-normal velocity of the large particles minus the mixture's in each bin. The
same frames give a second, independent estimate from conservation of volume. In the frame
of the fitted free surface, with ``s`` the distance along it (m), ``n`` the distance normal
to it (m; 0 at the surface, negative below) and the layer statistically steady there, the
large species and the mixture obey ``d(phi c u_L)/ds + d(phi c w_L)/dn = 0`` and
``d(phi u)/ds + d(phi w)/dn = 0`` (``phi`` the solid fraction, ``c`` the large volume
concentration, ``u_L`` and ``u`` the along-surface velocities of the large particles and
of the mixture, m/s). Integrated from above the surface, where nothing crosses, down to a
bin's centre ``n``::

    phi c w_l |_n = d/ds G_L(n) - c(n) d/ds G(n),
    G(n) = int_n phi u dn',   G_L(n) = int_n phi c u_L dn',   w_l = w_L - w   (m/s).

``w_l`` so found is the net normal transport of the large species relative to the mixture
that the layer needs to change its concentration profile along the surface as it does
(segregation and diffusion together, as the direct ``w_l``); the two agree when the layer
is steady and the direct estimate is unbiased. The continuum model (physics brief §6) is
this balance with ``u_L = u``.

Estimates. The frames of the steady range are split into time blocks as for the heap
table (:func:`granmix.measure.heap_layer.measure_heap_run`, its default blocks). Per block
and bin the fluxes are time means of the frames' volume-weighted sums (``phi u`` and
``phi c u_L`` from the sums of volume times along-surface velocity of all and of the large
particles, ``phi`` and ``phi c`` from the volumes, over the frames and the bin's volume),
so a bin that holds particles in some frames only counts as often as it does. The
integrals start in a bin above the fitted surface line (:data:`CAP_D_L` large diameters
high): the line follows the tops of the dense columns, so some centres lie above it. Per
pair of neighbouring along bins, the ``s`` derivatives are differences between the two
bins' centres (the along bins are ranges of the foot ``x_f`` of a particle on the surface
line, so their centres lie ``dx_f / cos(theta)`` apart along it, ``theta`` the median
surface angle), and ``c``, ``phi c``, the shear rate and the direct ``w_l`` are the two
bins' means. Values and standard errors are the mean and scatter over blocks. A pair is
used only when its upstream bin starts at or beyond the feed region
(``geometry.feed_length``, m; the scene schema's default where the scene has none), where
particles are added to the layer and the balance does not hold.

The per-run summary averages ``y = w_l / (gamma_dot d_s)`` (dimensionless) of both
estimates over the used pairs' sheared bins (block-mean shear rate at least
``min_shear_rate`` times the largest) below the surface bin, block by block: the surface
bin is only partly reached by particle centres, the large ones' least, so half its flux is
not the flux above its centre, which the integral to a bin's centre takes it to be. ``y``
and ``y_balance`` are the means of the block averages with their standard errors; ``z`` is
the mean difference ``y_balance - y`` over its standard error, both from the blocks' own
differences (the two estimates share the blocks and the shear rate). ``u_l_over_u`` is
the large species' along-surface flux in those bins over what it would be at the
mixture's speed (1 when the large particles move with the mixture, as the model assumes).
``t_lo``, ``t_hi`` are the time range (s), ``c_l0`` the feed's large volume fraction.

Examples
--------
>>> SUMMARY_COLUMNS[-6:]
('y_balance', 'y_balance_se', 'z', 'u_l_over_u', 'along_bins', 'min_shear_rate')
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.core.errors import AnalysisError
from granmix.measure import heap_layer
from granmix.measure.kinematics import combine_kinematics, mean_se

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["BINS_COLUMNS", "CAP_D_L", "SUMMARY_COLUMNS", "layer_balance"]

#: Per (along pair, normal bin) rows: ``x_m`` the boundary between the two along bins (m, as
#: the foot's streamwise position), ``z_d_l`` the normal bin's centre in large diameters,
#: ``used`` whether the summary takes it, ``c_l`` and ``shear_rate`` (1/s) the pair's means,
#: ``w_l`` and ``w_l_balance`` (m/s) the direct and the balance estimate with standard
#: errors over blocks.
BINS_COLUMNS: tuple[str, ...] = ("case", "R_d", "R_rho", "c_l0", "t_lo", "t_hi", "x_m", "z_d_l", "used",
                                 "n_blocks", "c_l", "shear_rate", "w_l", "w_l_se", "w_l_balance", "w_l_balance_se")
#: Per-run summary rows (module docstring), with the settings they were measured with.
SUMMARY_COLUMNS: tuple[str, ...] = ("case", "R_d", "R_rho", "c_l0", "t_lo", "t_hi", "n_blocks", "bins",
                                    "y", "y_se", "y_balance", "y_balance_se", "z", "u_l_over_u",
                                    "along_bins", "min_shear_rate")
#: Height of the bin above the fitted surface line, in large diameters: the line is fitted to
#: the tops of the dense columns, so some centres lie above it, and the integrals from the
#: surface must hold their flux.
CAP_D_L: float = 3.0
#: ``f`` of the speed threshold ``f sqrt(g d_s)`` of the frame pass (the heap table's).
_THRESHOLD_FACTOR = heap_layer.DEFAULT_THRESHOLD_FACTOR


def _feed_length(run_dir: Path) -> float:
    """The scene's ``geometry.feed_length`` (m); the scene schema's default when it records none."""
    from granmix.core.schema import load_schema, schema_defaults
    from granmix.runs.rundir import read_scene_doc

    geometry = (read_scene_doc(run_dir).get("scene") or {}).get("geometry") or {}
    if "feed_length" not in geometry:
        return float(schema_defaults(load_schema("scene"))["geometry"]["feed_length"])
    value = geometry["feed_length"]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
        raise AnalysisError(f"{run_dir}: scene.json scene.geometry.feed_length = {value!r}: allowed a number >= 0 m")
    return float(value)


def _check_settings(run_dir: Path, along_bins: int, min_shear_rate: float) -> None:
    """Refuse the balance's own settings out of range."""
    if not (isinstance(along_bins, int) and along_bins >= 3):
        raise AnalysisError(f"{run_dir}: along_bins = {along_bins!r}: allowed an integer >= 3 (the balance needs "
                            "a pair of along bins beyond the feed region)")
    if not 0 < min_shear_rate <= 1:
        raise AnalysisError(f"{run_dir}: min_shear_rate = {min_shear_rate!r}: allowed 0 < f <= 1 "
                            "(a fraction of the largest shear rate)")


def _check_feed(run_dir: Path, along_bins: int, feed: float, length: float) -> None:
    """Refuse along bins that leave no pair beyond the feed region, before any frame is read."""
    if feed >= length:
        raise AnalysisError(f"{run_dir}: geometry.feed_length = {feed:g} m is not shorter than the heap "
                            f"({length:g} m): no along bin lies beyond the feed region")
    # the pair (n - 2, n - 1) starts at (n - 2) L / n >= feed  <=>  n >= 2 / (1 - feed / L)
    least = max(3, math.ceil(2.0 / (1.0 - feed / length) - 1e-9))
    if along_bins < least:
        raise AnalysisError(f"{run_dir}: along_bins = {along_bins}: no pair of along bins starts beyond the feed "
                            f"region (geometry.feed_length = {feed:g} m of {length:g} m); allowed >= {least}")


def _block_fields(frames: list[Any], plan: Any, bin_volume: np.ndarray) -> dict[str, np.ndarray]:
    """One block's per-bin fields, (A, M + 1) arrays with the cap: time-mean fluxes ``phi u``,
    ``phi c u_L`` (m/s), ``phi``, ``phi c``, ``c``, and the direct ``w_l`` (m/s) and shear rate (1/s)."""
    k = combine_kinematics(frames, plan.k_along, plan.k_normal)
    per = len(frames) * bin_volume
    v_all, v_l = (np.sum([getattr(f, name) for f in frames], axis=0) for name in ("v_all", "v_large"))
    vu_all, vu_l = (np.sum([getattr(f, name) for f in frames], axis=0) for name in ("vu_all", "vu_large"))
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.where(v_all > 0, v_l / v_all, np.nan)
    return {"flux": vu_all / per, "flux_l": vu_l / per, "phi": v_all / per, "phi_c": v_l / per, "c": c,
            "w_l": k.w_l, "shear": k.shear_rate}


def _pair_balance(f: dict[str, np.ndarray], along_edges: np.ndarray, dn: np.ndarray,
                  angle: float) -> dict[str, np.ndarray]:
    """Per (along pair, normal bin), (A - 1, M + 1) arrays: the balance ``w_l`` (m/s), the pair
    means, and the large species' along flux at its own and at the mixture's speed (m/s)."""
    flux, flux_l = f["flux"] * dn, f["flux_l"] * dn
    # integrals from the top (the cap bin) down to each bin's centre
    G = np.cumsum(flux[:, ::-1], axis=1)[:, ::-1] - 0.5 * flux
    G_L = np.cumsum(flux_l[:, ::-1], axis=1)[:, ::-1] - 0.5 * flux_l
    ds = (np.diff(0.5 * (along_edges[1:] + along_edges[:-1])) / math.cos(angle))[:, None]
    mean = {name: 0.5 * (f[name][1:] + f[name][:-1]) for name in ("c", "phi_c", "w_l", "shear")}
    with np.errstate(invalid="ignore", divide="ignore"):
        wl = (np.diff(G_L, axis=0) / ds - mean["c"] * np.diff(G, axis=0) / ds) / mean["phi_c"]
        u_mix = np.where(f["phi"] > 0, f["flux"] / f["phi"], np.nan)
    at_mixture_speed = f["phi_c"] * u_mix
    return {**mean, "w_l_balance": np.where(mean["phi_c"] > 0, wl, np.nan),
            "flux_l": 0.5 * (f["flux_l"][1:] + f["flux_l"][:-1]),
            "flux_mix": 0.5 * (at_mixture_speed[1:] + at_mixture_speed[:-1])}


def layer_balance(
    rundir: str | Path,
    *,
    t_start: float | None = None,
    t_end: float | None = None,
    along_bins: int = 4,
    normal_bins: int = 10,
    min_shear_rate: float = 0.2,
) -> tuple["pd.DataFrame", dict[str, Any]]:
    """The large species' balance in the steady flowing layer of one heap run.

    Parameters
    ----------
    rundir : str or Path
        A finished heap run directory (as :func:`granmix.measure.heap_layer.measure_heap_run`).
    t_start, t_end : float, optional
        Simulated time range, s; defaults as for the heap table (the deposit analysis'
        steady start, the last frame).
    along_bins : int
        Bins along the surface over the heap length, at least 3 and enough that a pair of
        them lies beyond the feed region.
    normal_bins : int
        Bins normal to the surface, one large diameter each, at least 2 (a bin above the
        surface line is added).
    min_shear_rate : float
        The summary's sheared bins: block-mean shear rate at least this fraction of the
        largest among the used pairs' bins, in (0, 1].

    Returns
    -------
    (pandas.DataFrame, dict)
        The per-bin table (:data:`BINS_COLUMNS`) and the run's summary row (:data:`SUMMARY_COLUMNS`).

    Raises
    ------
    AnalysisError
        When the directory is not a finished heap run, a parameter is out of range, the
        range holds fewer than the heap table's minimum of time blocks, no pair of along
        bins lies beyond the feed region, or no bin of those pairs is sheared below the
        surface bin; the message names the run and the field.
    """
    import pandas as pd

    run_dir = Path(rundir)
    _check_settings(run_dir, along_bins, min_shear_rate)
    heap_layer._check_parameters(run_dir, t_start, t_end, None, along_bins, normal_bins, _THRESHOLD_FACTOR)
    heap = heap_layer._load_heap(run_dir)
    feed = _feed_length(run_dir)
    _check_feed(run_dir, along_bins, feed, heap.scene.heap_length)
    d_l = heap.scene.d_large
    plan, tracks = heap_layer._frame_pass(run_dir, heap.scene, along_bins, normal_bins, _THRESHOLD_FACTOR,
                                          cap=CAP_D_L * d_l)
    assert plan.k_along is not None and plan.k_normal is not None
    use_pair = plan.k_along[:-2] >= feed - 1e-12
    t_lo, t_hi, _, groups, angle = heap_layer._steady_range(run_dir, tracks, t_start, t_end, None)
    bin_volume = np.diff(plan.k_along)[:, None] / math.cos(angle) * np.diff(plan.k_normal)[None, :] * heap.gap
    dn = np.diff(plan.k_normal)[None, :]
    blocks = [_pair_balance(_block_fields([k for i in g if (k := tracks.stats[i].kinematics) is not None],
                                          plan, bin_volume), plan.k_along, dn, angle) for g in groups]
    stacked = {name: np.stack([b[name] for b in blocks]) for name in blocks[0]}
    m = {name: mean_se(v) for name, v in stacked.items()}
    shear = m["shear"][0]
    used = use_pair[:, None] & np.isfinite(m["w_l_balance"][0]) & np.isfinite(m["w_l"][0])
    used[:, -2:] = False  # the surface bin and the one above the line: see the module docstring
    if used.any():
        used &= shear >= min_shear_rate * np.nanmax(np.where(used, shear, np.nan))
    if not used.any():
        raise AnalysisError(f"{run_dir}: no bin of the along pairs beyond the feed region (geometry.feed_length = "
                            f"{feed:g} m) holds both estimates below the surface bin; allowed: a run whose flowing "
                            "layer reaches past the feed region, or more normal_bins")
    centres = (0.5 * (plan.k_normal[1:] + plan.k_normal[:-1]) / d_l)[:-1]
    key = {**{k: heap.key[k] for k in ("case", "R_d", "R_rho", "c_l0")}, "t_lo": round(t_lo, 6), "t_hi": round(t_hi, 6)}
    rows = [{**key, "x_m": float(plan.k_along[a + 1]), "z_d_l": round(float(centres[j]), 9), "used": bool(used[a, j]),
             "n_blocks": int(m["w_l_balance"][2][a, j]), "c_l": float(m["c"][0][a, j]), "shear_rate": float(shear[a, j]),
             "w_l": float(m["w_l"][0][a, j]), "w_l_se": float(m["w_l"][1][a, j]),
             "w_l_balance": float(m["w_l_balance"][0][a, j]), "w_l_balance_se": float(m["w_l_balance"][1][a, j])}
            for a in range(use_pair.size) for j in range(centres.size)]
    summary = _summary(key, stacked, used, heap.d_s, len(groups))
    return pd.DataFrame(rows, columns=list(BINS_COLUMNS)), {**summary, "along_bins": along_bins,
                                                            "min_shear_rate": min_shear_rate}


def _summary(key: dict[str, Any], stacked: dict[str, np.ndarray], used: np.ndarray, d_s: float,
             n_blocks: int) -> dict[str, Any]:
    """The run's summary row: block averages of both ``y`` over the used bins, their means and errors."""
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # bins without a value in every block (NaN means)
        y_direct = stacked["w_l"] / (stacked["shear"] * d_s)
        y_balance = stacked["w_l_balance"] / (stacked["shear"] * d_s)
        per_block = np.array([(np.nanmean(a[used]), np.nanmean(b[used])) for a, b in zip(y_direct, y_balance)])
        flux_l, flux_mix = np.nanmean(stacked["flux_l"], axis=0), np.nanmean(stacked["flux_mix"], axis=0)
    (y, y_se, _), (yb, yb_se, _) = mean_se(per_block[:, 0]), mean_se(per_block[:, 1])
    diff, diff_se, _ = mean_se(per_block[:, 1] - per_block[:, 0])
    z = float(diff / diff_se) if np.isfinite(diff_se) and diff_se > 0 else math.nan
    return {**key, "n_blocks": n_blocks, "bins": int(used.sum()), "y": float(y), "y_se": float(y_se),
            "y_balance": float(yb), "y_balance_se": float(yb_se), "z": z,
            "u_l_over_u": float(np.nansum(flux_l[used]) / np.nansum(flux_mix[used]))}
