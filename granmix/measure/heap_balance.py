"""The large species' mass balance in a heap's flowing layer: the segregation velocity the
layer's own evolution along the surface implies, against the one measured directly.

The heap calibration (:mod:`granmix.measure.heap_layer`) measures ``w_l`` directly, as the
mean surface-normal velocity of the large particles minus the mixture's in each bin. The
same frames give a second, independent estimate from conservation of volume. In the frame
of the fitted free surface, with ``x`` along it, ``n`` normal to it (0 at the surface,
negative below) and the layer statistically steady there, the large species and the
mixture obey ``d(phi c u_L)/dx + d(phi c w_L)/dn = 0`` and ``d(phi u)/dx + d(phi w)/dn = 0``
(``phi`` the solid fraction, ``c`` the large volume concentration, ``u_L`` and ``u`` the
along-surface velocities of the large particles and of the mixture). Integrated from the
surface, where nothing crosses, down to a bin's centre ``n``::

    phi c w_l |_n = d/dx G_L(n) - c(n) d/dx G(n),
    G(n) = int_n^0 phi u dn',   G_L(n) = int_n^0 phi c u_L dn',   w_l = w_L - w.

``w_l`` so found is the net normal transport of the large species relative to the mixture
that the layer needs to change its concentration profile along the surface as it does
(segregation and diffusion together, as the direct ``w_l``); the two agree when the layer
is steady and the direct estimate is unbiased. The continuum model (physics brief §6) is
this balance with ``u_L = u``; a layer whose balance asks for a different ``w_l`` than the
one measured tells the calibration, not the model's form, to look at its measurement.

Estimates. The frames of the steady range are split into time blocks as for the heap
table (:func:`granmix.measure.heap_layer.measure_heap_run`). Per block, per pair of
neighbouring along bins and per normal bin: the fields of each along bin (block means,
:func:`granmix.measure.kinematics.combine_kinematics`; ``phi`` from the bins' particle
volumes), the ``x`` derivatives as differences between the two along bins' centres, and
``c``, ``phi``, the shear rate and the direct ``w_l`` as the two bins' means. The integrals
start in a bin above the fitted surface line (:data:`CAP_D_L` large diameters high): the
line follows the tops of the dense columns, so some centres lie above it. Values and
standard errors are the mean and scatter over blocks. A pair is used only when its
upstream bin starts at or beyond the feed region (``geometry.feed_length``), where
particles are added to the layer and the balance does not hold.

The per-run summary averages ``y = w_l / (gamma_dot d_s)`` of both estimates over the
used pairs' sheared bins (block-mean shear rate at least ``min_shear_rate`` times the
largest) below the surface bin, block by block (the surface bin is only partly reached by
particle centres, the large ones' least, so half its flux is not the flux above its
centre, which the integral to a bin's centre takes it to be), so its error is the scatter of the block averages; ``z`` is
the difference in combined errors. ``u_l_over_u`` is the large species' along-surface flux
in those bins over what it would be at the mixture's speed (1 when the large particles
move with the mixture, as the model assumes).

Examples
--------
>>> SUMMARY_COLUMNS[-6:]
('y', 'y_se', 'y_balance', 'y_balance_se', 'z', 'u_l_over_u')
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.core.errors import AnalysisError
from granmix.measure import heap_layer
from granmix.measure.kinematics import combine_kinematics, mean_se

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["BINS_COLUMNS", "SUMMARY_COLUMNS", "layer_balance"]

#: Per (along pair, normal bin) rows: ``x_m`` the boundary between the two along bins (m),
#: ``z_d_l`` the normal bin's centre in large diameters, ``used`` whether the summary takes it,
#: ``c_l`` and ``shear_rate`` (1/s) the pair's means, ``w_l`` and ``w_l_balance`` (m/s) the
#: direct and the balance estimate with standard errors over blocks.
BINS_COLUMNS: tuple[str, ...] = ("case", "R_d", "R_rho", "c_l0", "t_lo", "t_hi", "x_m", "z_d_l", "used",
                                 "n_blocks", "c_l", "shear_rate", "w_l", "w_l_se", "w_l_balance", "w_l_balance_se")
#: Per-run summary rows (module docstring): ``y`` direct, ``y_balance`` from the balance,
#: dimensionless, with standard errors over blocks.
SUMMARY_COLUMNS: tuple[str, ...] = ("case", "R_d", "R_rho", "c_l0", "t_lo", "t_hi", "n_blocks", "bins",
                                    "y", "y_se", "y_balance", "y_balance_se", "z", "u_l_over_u")


#: Height of the bin above the fitted surface line, in large diameters: the line is fitted to
#: the tops of the dense columns, so some centres lie above it, and the integrals from the
#: surface must hold their flux.
CAP_D_L: float = 3.0


def _frame_pass(run_dir: Path, scene: Any, along_bins: int, normal_bins: int) -> tuple[Any, Any]:
    """One serial pass over the frames as the heap table's, with a bin above the surface line on top."""
    import dataclasses

    from granmix.core.constants import GRAVITY
    from granmix.measure.dumps import dump_files
    from granmix.measure.heap_input import FramePlan, track_frames
    from granmix.measure.parallel import Communicator
    from granmix.measure.retired import read_retired
    from granmix.measure.surface import bin_edges

    files = dump_files(run_dir)
    if not files:
        raise AnalysisError(f"{run_dir}: no dump files post/dump.<step>.liggghts[.gz]")
    v_th = 0.1 * math.sqrt(GRAVITY * scene.d_small)
    plan = FramePlan.build(scene, bin_edges(scene.heap_length, heap_layer.SURFACE_BINS), v_th,
                           (along_bins, normal_bins), retired=read_retired(run_dir))
    assert plan.k_normal is not None
    plan = dataclasses.replace(plan, k_normal=np.r_[plan.k_normal, CAP_D_L * scene.d_large])
    tracks = track_frames(run_dir, files, plan, scene.dt, Communicator(None))
    assert tracks is not None  # serial: rank 0
    return plan, tracks


def _feed_length(run_dir: Path) -> float:
    """The scene's ``geometry.feed_length`` (m); 0 when the scene does not record one."""
    from granmix.runs.rundir import read_scene_doc

    value = ((read_scene_doc(run_dir).get("scene") or {}).get("geometry") or {}).get("feed_length", 0.0)
    return float(value) if isinstance(value, (int, float)) else 0.0


def _block_fields(frames: list[Any], plan: Any, bin_volume: np.ndarray) -> dict[str, np.ndarray]:
    """One block's per-bin fields, (A, M) arrays: c, phi, u, u_L (u where no large particle), w_l, shear rate."""
    k = combine_kinematics(frames, plan.k_along, plan.k_normal)
    phi = np.sum([f.v_all for f in frames], axis=0) / (len(frames) * bin_volume)
    u = np.nan_to_num(k.u)
    return {"c": np.nan_to_num(k.c_l), "phi": phi, "u": u, "u_L": np.where(np.isfinite(k.u_large), k.u_large, u),
            "w_l": k.w_l, "shear": k.shear_rate}


def _pair_balance(f: dict[str, np.ndarray], along_edges: np.ndarray, dn: np.ndarray) -> dict[str, np.ndarray]:
    """Per (along pair, normal bin), (A - 1, M) arrays: the balance ``w_l`` and the pair means."""
    flux, flux_l = f["phi"] * f["u"] * dn, f["phi"] * f["c"] * f["u_L"] * dn
    # integrals from the surface (the last normal bin) down to each bin's centre
    G = np.cumsum(flux[:, ::-1], axis=1)[:, ::-1] - 0.5 * flux
    G_L = np.cumsum(flux_l[:, ::-1], axis=1)[:, ::-1] - 0.5 * flux_l
    hx = np.diff(0.5 * (along_edges[1:] + along_edges[:-1]))[:, None]
    mean = {name: 0.5 * (f[name][1:] + f[name][:-1]) for name in ("c", "phi", "w_l", "shear")}
    with np.errstate(invalid="ignore", divide="ignore"):
        wl = (np.diff(G_L, axis=0) / hx - mean["c"] * np.diff(G, axis=0) / hx) / (mean["phi"] * mean["c"])
        along_flux = (np.where(f["c"] > 0, f["phi"] * f["c"] * f["u_L"], np.nan),
                      np.where(f["c"] > 0, f["phi"] * f["c"] * f["u"], np.nan))
    return {**mean, "w_l_balance": np.where(mean["c"] > 0, wl, np.nan),
            "flux_l": 0.5 * (along_flux[0][1:] + along_flux[0][:-1]),
            "flux_mix": 0.5 * (along_flux[1][1:] + along_flux[1][:-1])}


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
        Bins along the surface over the heap length, at least 3 (a pair of bins beyond
        the feed region is needed).
    normal_bins : int
        Bins normal to the surface, one large diameter each, at least 2.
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
        range holds fewer than the heap table's minimum of time blocks, or no pair of
        along bins lies beyond the feed region; the message names the run and the field.
    """
    import pandas as pd

    run_dir = Path(rundir)
    if not (isinstance(along_bins, int) and along_bins >= 3):
        raise AnalysisError(f"{run_dir}: along_bins = {along_bins!r}: allowed an integer >= 3 (the balance needs "
                            "a pair of along bins beyond the feed region)")
    if not 0 < min_shear_rate <= 1:
        raise AnalysisError(f"{run_dir}: min_shear_rate = {min_shear_rate!r}: allowed 0 < f <= 1 "
                            "(a fraction of the largest shear rate)")
    heap_layer._check_parameters(run_dir, t_start, t_end, None, along_bins, normal_bins, 0.1)
    heap = heap_layer._load_heap(run_dir)
    plan, tracks = _frame_pass(run_dir, heap.scene, along_bins, normal_bins)
    assert plan.k_along is not None and plan.k_normal is not None
    feed = _feed_length(run_dir)
    use_pair = plan.k_along[:-2] >= feed - 1e-12
    if not use_pair.any():
        raise AnalysisError(f"{run_dir}: along_bins = {along_bins}: no pair of along bins starts beyond the feed "
                            f"region (geometry.feed_length = {feed:g} m); allowed: more along bins")
    t_lo = float(t_start) if t_start is not None else heap_layer._steady_start(run_dir, tracks.times)
    t_hi = float(t_end) if t_end is not None else float(tracks.times[-1])
    inside, groups = heap_layer._blocks(run_dir, tracks, t_lo, t_hi, None, defaulted=t_start is None)
    angle = heap_layer._surface_angle([tracks.stats[i] for i in inside])
    bin_volume = np.diff(plan.k_along)[:, None] / math.cos(angle) * np.diff(plan.k_normal)[None, :] * heap.gap
    dn = np.diff(plan.k_normal)[None, :]
    blocks = [_pair_balance(_block_fields([k for i in g if (k := tracks.stats[i].kinematics) is not None],
                                          plan, bin_volume), plan.k_along, dn) for g in groups]
    stacked = {name: np.stack([b[name] for b in blocks]) for name in blocks[0]}
    m = {name: mean_se(v) for name, v in stacked.items()}
    shear = m["shear"][0]
    used = use_pair[:, None] & np.isfinite(m["w_l_balance"][0]) & np.isfinite(m["w_l"][0])
    used[:, -2:] = False  # the surface bin and the one above the line: see the module docstring
    gmax = np.nanmax(np.where(used, shear, np.nan)) if used.any() else math.nan
    used &= shear >= min_shear_rate * gmax
    centres = (0.5 * (plan.k_normal[1:] + plan.k_normal[:-1]) / heap.scene.d_large)[:-1]
    key = {**{k: heap.key[k] for k in ("case", "R_d", "R_rho", "c_l0")}, "t_lo": round(t_lo, 6), "t_hi": round(t_hi, 6)}
    rows = [{**key, "x_m": float(plan.k_along[a + 1]), "z_d_l": round(float(centres[j]), 9), "used": bool(used[a, j]),
             "n_blocks": int(m["w_l_balance"][2][a, j]), "c_l": float(m["c"][0][a, j]), "shear_rate": float(shear[a, j]),
             "w_l": float(m["w_l"][0][a, j]), "w_l_se": float(m["w_l"][1][a, j]),
             "w_l_balance": float(m["w_l_balance"][0][a, j]), "w_l_balance_se": float(m["w_l_balance"][1][a, j])}
            for a in range(use_pair.size) for j in range(centres.size)]
    return pd.DataFrame(rows, columns=list(BINS_COLUMNS)), _summary(key, stacked, used, heap.d_s, len(groups))


def _summary(key: dict[str, Any], stacked: dict[str, np.ndarray], used: np.ndarray, d_s: float,
             n_blocks: int) -> dict[str, Any]:
    """The run's summary row: block averages of both ``y`` over the used bins, their mean and error."""
    import warnings

    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # bins without a value in every block (NaN means)
        y_direct = stacked["w_l"] / (stacked["shear"] * d_s)
        y_balance = stacked["w_l_balance"] / (stacked["shear"] * d_s)
        per_block = [(np.nanmean(a[used]) if used.any() else math.nan, np.nanmean(b[used]) if used.any() else math.nan)
                     for a, b in zip(y_direct, y_balance)]
        flux_l, flux_mix = np.nanmean(stacked["flux_l"], axis=0), np.nanmean(stacked["flux_mix"], axis=0)
    (y, y_se, _), (yb, yb_se, _) = (mean_se(np.array(col)) for col in zip(*per_block))
    ratio = float(np.nansum(flux_l[used]) / np.nansum(flux_mix[used])) if used.any() else math.nan
    z = float((yb - y) / math.hypot(yb_se, y_se)) if np.isfinite(yb_se * y_se) and (yb_se or y_se) else math.nan
    return {**key, "n_blocks": n_blocks, "bins": int(used.sum()), "y": float(y), "y_se": float(y_se),
            "y_balance": float(yb), "y_balance_se": float(yb_se), "z": z, "u_l_over_u": ratio}
