"""From the tracked frames of a heap run to ``metrics.json``.

Physics brief §5, step 5, given the frame pass of :mod:`granmix.measure.heap_input`:
the frames are split into windows of deposition time; a window is *steady* when the
centroid of all the volume it deposited lies within :data:`STEADY_TOL` of ``L/2`` (a
rising heap deposits evenly along its length; the start-up transient builds from the
end wall).  The deposit from the first window after which every window is steady
onward is used, unless the caller fixes the time range.  Its profile and centroid are
measured (:mod:`granmix.measure.centroid`), with the jackknife over time blocks, the
sensitivity to the speed threshold, the flowing-layer depth ``delta`` and, when asked
for, the kinematics; :func:`finish` assembles all of it into the metrics dictionary.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from granmix.core.classify import classify_offset
from granmix.core.constants import MIXED_BAND
from granmix.core.errors import AnalysisError
from granmix.measure.centroid import (
    Centroid,
    Profile,
    centroid_offset,
    deposit_profile,
    deposition_steps,
    jackknife_centroid,
    xbar_from_volumes,
)
from granmix.measure.heap_input import FramePlan, FrameStats, SceneInfo, Tracks
from granmix.measure.kinematics import Kinematics, combine_kinematics
from granmix.measure.surface import bin_index

__all__ = ["STEADY_TOL", "Request", "finish"]

#: A window is steady when its deposited-volume centroid is within this of L/2 (fraction of L).
STEADY_TOL: float = 0.1

#: How the flowing layer is found, as metrics.json states it.
LAYER_CRITERION = (
    "flowing: in-plane speed sqrt(vx^2 + vz^2) >= v_th; free surface per streamwise "
    "bin: equivalent solid height of the dense column (slices of one large diameter "
    "holding at least half the bulk volume); flowing-layer bottom: 5th percentile of "
    "the heights of flowing particles below the surface, per bin")


@dataclass(frozen=True)
class Request:
    """What the caller asked of the metrics.

    Attributes
    ----------
    blocks : int
        Number of time blocks of the jackknife (and of windows of the transient detection).
    t_start, t_end : float or None
        The time range of deposit used (s); both None: the transient is detected.
    threshold_rule : str
        How the speed threshold was set, as metrics.json states it.
    started : float
        ``time.perf_counter()`` when the analysis began.
    steady_tol : float
        A window is steady when its deposit centroid lies within this of ``L/2``
        (fraction of the measured length).
    x_start : float
        The deposit is measured from the first bin edge at or past this streamwise
        position (m; 0: the whole heap, the feed zone included), over the rest of the
        heap, ``xbar_l`` normalised on that range.
    t_delay : float
        With the transient detected: start this much later than the detected steady
        start (s), on a window boundary of the dumps.
    t_delay_fraction : float
        Likewise, a fraction of the time from the detected steady start to the last dump
        (added to ``t_delay``).
    """

    blocks: int
    t_start: float | None
    t_end: float | None
    threshold_rule: str
    started: float
    steady_tol: float = STEADY_TOL
    x_start: float = 0.0
    t_delay: float = 0.0
    t_delay_fraction: float = 0.0


@dataclass(frozen=True)
class _Deposit:
    """The last frame's particles, binned, and when each was deposited."""

    x: np.ndarray
    is_large: np.ndarray
    volume: np.ndarray
    bin: np.ndarray               # streamwise bin, -1 outside [0, L]
    frame: list[np.ndarray]       # per threshold: frame index of deposition (-1: not deposited)

    def volumes(self, k: int, groups: list[np.ndarray], bins: int) -> tuple[np.ndarray, np.ndarray]:
        """Large and total volume (m^3), (G, P), deposited (threshold ``k``) in each group of frames."""
        vl = np.zeros((len(groups), bins))
        va = np.zeros((len(groups), bins))
        for g, frames in enumerate(groups):
            m = np.isin(self.frame[k], frames) & (self.bin >= 0)
            va[g] = np.bincount(self.bin[m], weights=self.volume[m], minlength=bins)
            ml = m & self.is_large
            vl[g] = np.bincount(self.bin[ml], weights=self.volume[ml], minlength=bins)
        return vl, va


def _deposit(tracks: Tracks, plan: FramePlan) -> _Deposit:
    """Deposition frame, per threshold, of each particle of the last frame: it stays slow
    from that frame on and lies below the flowing layer of the last frame."""
    final = tracks.final
    fid = final.ids
    pbin = bin_index(final.x, plan.edges)
    frames = []
    for k in range(plan.thresholds.size):
        dep = deposition_steps(tracks.first_seen[fid], tracks.last_flow[k, fid], tracks.steps)
        zb = tracks.stats[-1].z_bottom[k]
        below = np.ones(fid.size, dtype=bool)
        inb = pbin >= 0
        zlim = zb[pbin[inb]]
        below[inb] = ~(np.isfinite(zlim) & (final.z[inb] >= zlim))
        ok = (dep >= 0) & below & inb
        out = np.full(fid.size, -1, dtype=np.int64)
        out[ok] = np.searchsorted(tracks.steps, dep[ok])
        frames.append(out)
    return _Deposit(x=final.x, is_large=plan.large_of_type[final.types],
                    volume=4.0 / 3.0 * np.pi * final.r ** 3, bin=pbin, frame=frames)


def _past(dep: _Deposit, plan: FramePlan, length: float,
          x_start: float) -> tuple[_Deposit, FramePlan, float, np.ndarray]:
    """The deposit and the bins from the first bin edge at or past ``x_start`` (m).

    Positions are returned from that edge, so the centroid of what is left is measured
    on its own length; also returned: that length (m) and the bins' real edges (m).
    """
    if x_start <= 0.0:
        return dep, plan, length, plan.edges
    p0 = int(np.searchsorted(plan.edges, x_start - 1e-9 * length))
    if p0 > plan.bins - 2:
        raise AnalysisError(f"x_start = {x_start} m leaves fewer than 2 of the {plan.bins} streamwise bins of "
                            f"[0, {length}] m; allowed: 0 <= x_start <= {plan.edges[-3]:.6g} m")
    x0 = float(plan.edges[p0])
    shifted = np.where(dep.bin >= p0, dep.bin - p0, -1)
    return (replace(dep, x=dep.x - x0, bin=shifted), replace(plan, edges=plan.edges[p0:] - x0),
            length - x0, plan.edges[p0:])


def _windows(dep: _Deposit, times: np.ndarray, blocks: int, plan: FramePlan,
             length: float, steady_tol: float = STEADY_TOL) -> tuple[list[np.ndarray], list[dict[str, Any]]]:
    """The time windows over all frames and their series entries of metrics.json."""
    nf = times.size
    windows = [w for w in np.array_split(np.arange(nf), min(blocks, nf)) if w.size]
    wl, wa = dep.volumes(0, windows, plan.bins)
    series = []
    for g, w in enumerate(windows):
        vtot = wa[g].sum()
        xv = float(np.sum(plan.centres * wa[g]) / vtot / length) if vtot > 0 else float("nan")
        series.append({
            "t_start_s": float(times[w[0] - 1]) if w[0] > 0 else 0.0,
            "t_end_s": float(times[w[-1]]),
            "frames": [int(w[0]), int(w[-1])],
            "n_deposited": int(np.isin(dep.frame[0], w).sum()),
            "deposit_centroid": xv,
            "steady": bool(vtot > 0 and abs(xv - 0.5) <= steady_tol),
            "xbar_l": xbar_from_volumes(wl[g], wa[g], plan.centres, length),
        })
    return windows, series


def _select(times: np.ndarray, windows: list[np.ndarray], series: list[dict[str, Any]],
            request: Request) -> tuple[np.ndarray, dict[str, Any]]:
    """The frames whose deposit is measured, and how they were chosen."""
    t_start, t_end = request.t_start, request.t_end
    selection: dict[str, Any]
    if t_start is not None or t_end is not None:
        lo = -math.inf if t_start is None else t_start
        hi = math.inf if t_end is None else t_end
        chosen = np.flatnonzero((times >= lo) & (times <= hi))
        selection = {"method": "time range given", "t_start_s": t_start, "t_end_s": t_end}
        if chosen.size == 0:
            raise AnalysisError(f"no dump frame lies in the requested time range [{t_start}, {t_end}] s; "
                                f"frames span {times[0]:.6g} to {times[-1]:.6g} s")
        return chosen, selection
    steady = [s["steady"] for s in series]
    first_steady = None
    for g in range(len(windows)):
        if all(steady[h] or series[h]["n_deposited"] == 0 for h in range(g, len(windows))) and steady[g]:
            first_steady = g
            break
    if first_steady is None:
        chosen = np.arange(times.size)
        selection = {"method": "no steady window found: all deposit used", "steady": False}
    else:
        chosen = np.arange(windows[first_steady][0], times.size)
        selection = {"method": "transient excluded automatically", "steady": True,
                     "windows_excluded": first_steady}
    selection["t_start_s"] = float(times[chosen[0] - 1]) if chosen[0] > 0 else 0.0
    delay = request.t_delay + request.t_delay_fraction * (float(times[-1]) - selection["t_start_s"])
    if delay > 0.0:
        start = selection["t_start_s"] + delay
        begins = np.where(chosen > 0, times[np.maximum(chosen - 1, 0)], 0.0)
        chosen = chosen[begins >= start - 1e-9]
        if chosen.size == 0:
            raise AnalysisError(f"starting {delay:.6g} s after the steady start "
                                f"({selection['t_start_s']:.6g} s) leaves no frame; the last is at {times[-1]:.6g} s")
        selection["t_delay_s"] = delay
        selection["t_start_s"] = float(times[chosen[0] - 1])
    selection["t_end_s"] = float(times[-1])
    return chosen, selection


@dataclass(frozen=True)
class _Measured:
    """The selected deposit: jackknife, threshold sensitivity, profile and centroid."""

    blocks: int
    main: dict[str, Any]          # jackknife_centroid of the threshold used
    sens: dict[str, float]        # xbar_l at half and double the threshold
    total_volume: float           # m^3
    selected: np.ndarray          # which last-frame particles are in the deposit
    profile: Profile
    centroid: Centroid


def _measure(run_dir: Path, dep: _Deposit, chosen: np.ndarray, selection: dict[str, Any],
             blocks: int, plan: FramePlan, length: float) -> _Measured:
    """Measure the deposit laid down in the ``chosen`` frames."""
    bins, centres = plan.bins, plan.centres
    groups = [g for g in np.array_split(chosen, min(blocks, chosen.size)) if g.size]
    vl, va = dep.volumes(0, groups, bins)
    main = jackknife_centroid(vl, va, centres, length)
    sens = {name: jackknife_centroid(*dep.volumes(k, groups, bins), centres, length)["xbar_l"]
            for name, k in (("half", 1), ("double", 2))}
    m_sel = np.isin(dep.frame[0], chosen) & (dep.bin >= 0)
    lg = dep.is_large
    profile = Profile(
        edges=plan.edges,
        n_small=np.bincount(dep.bin[m_sel & ~lg], minlength=bins).astype(np.int64),
        n_large=np.bincount(dep.bin[m_sel & lg], minlength=bins).astype(np.int64),
        v_small=va.sum(axis=0) - vl.sum(axis=0),
        v_large=vl.sum(axis=0),
    )
    if not m_sel.any():
        raise AnalysisError(f"{run_dir}: no deposited particles in the selected time range "
                            f"[{selection.get('t_start_s')}, {selection.get('t_end_s')}] s")
    if profile.v_large.sum() > 0:
        cen = centroid_offset(profile.c_l, centres, length)
    else:  # a pure small feed: the centroid is undefined, the rest is still measured
        cen = Centroid(xbar_l=float("nan"), offset=float("nan"))
    return _Measured(blocks=len(groups), main=main, sens=sens, total_volume=float(va.sum()),
                     selected=m_sel, profile=profile, centroid=cen)


def _whole_deposit_xbar(dep: _Deposit, plan: FramePlan, length: float) -> float:
    """``xbar_l`` of all the deposit, the start-up transient included."""
    m_all = (dep.frame[0] >= 0) & (dep.bin >= 0)
    prof = deposit_profile(dep.x[m_all], dep.is_large[m_all], dep.volume[m_all], length, plan.bins)
    return xbar_from_volumes(prof.v_large, prof.v_small + prof.v_large, plan.centres, length)


def _deposit_block(m: _Measured, dep: _Deposit, c_feed: float | None) -> dict[str, Any]:
    """The ``deposit`` entry of metrics.json."""
    main, sel, lg = m.main, m.selected, dep.is_large
    return {
        "n_particles": int(sel.sum()),
        "n_large": int((sel & lg).sum()),
        "n_small": int((sel & ~lg).sum()),
        "volume_m3": m.total_volume,
        "c_deposit": main["c_deposit"],
        "c_deposit_se": main["c_deposit_se"],
        "c_bins_mean": float(np.nanmean(m.profile.c_l)),
        "c_feed": c_feed,
        "mass_balance_z": (float((main["c_deposit"] - c_feed) / main["c_deposit_se"])
                           if c_feed is not None and main["c_deposit_se"] > 0 else None),
    }


def _layer_block(stats: list[FrameStats], m: _Measured, plan: FramePlan, request: Request,
                 d_large: float) -> dict[str, Any]:
    """The ``flowing_layer`` entry of metrics.json, over the frames ``stats``."""
    depth = np.concatenate([s.z_surface - s.z_bottom[0] for s in stats])
    depth = depth[np.isfinite(depth)]
    slopes = np.array([s.slope for s in stats])
    slopes = slopes[np.isfinite(slopes)]
    angle = float(np.degrees(np.arctan(-np.median(slopes)))) if slopes.size else float("nan")
    if depth.size:
        dv = float(np.median(depth))
        q25, q75 = (float(v) for v in np.percentile(depth, [25, 75]))
    else:
        dv = q25 = q75 = float("nan")
    cosang = math.cos(math.radians(angle)) if math.isfinite(angle) else float("nan")
    thresholds, sens, xbar = plan.thresholds, m.sens, m.main["xbar_l"]
    speeds = np.concatenate([s.surface_speed for s in stats if s.surface_speed is not None] or [np.zeros(0)])
    speeds = speeds[np.isfinite(speeds)]
    surface = (float(np.median(speeds)), [float(v) for v in np.percentile(speeds, [25, 75])]) if speeds.size \
        else (float("nan"), [float("nan"), float("nan")])
    return {
        "criterion": LAYER_CRITERION,
        "threshold_m_s": float(thresholds[0]),
        "threshold_rule": request.threshold_rule,
        "delta_m": dv * cosang if math.isfinite(dv) else float("nan"),
        "delta_vertical_m": dv,
        "delta_vertical_iqr_m": [q25, q75],
        "delta_over_d_l": dv * cosang / d_large if math.isfinite(dv) else float("nan"),
        "surface_angle_deg": angle,
        "surface_speed_m_s": surface[0],
        "surface_speed_iqr_m_s": surface[1],
        "sensitivity": {
            "threshold_half_m_s": float(thresholds[1]),
            "threshold_double_m_s": float(thresholds[2]),
            "xbar_l_half": sens["half"],
            "xbar_l_double": sens["double"],
            "dxbar_l_half": sens["half"] - xbar,
            "dxbar_l_double": sens["double"] - xbar,
        },
    }


def finish(run_dir: Path, scene: SceneInfo, plan: FramePlan, tracks: Tracks, request: Request,
           run_info: dict[str, Any]) -> tuple[dict[str, Any], Profile, Kinematics | None]:
    """Measure the deposit and the flowing layer of the tracked frames.

    Parameters
    ----------
    run_dir : Path
        The run directory (for messages).
    scene : SceneInfo
        The scene's particle types, heap length and feed.
    plan : FramePlan
        What the frame pass measured.
    tracks : Tracks
        The frame pass, on rank 0.
    request : Request
        Time range, blocks and threshold rule.
    run_info : dict
        ``run.json`` (empty for an unfinished run).

    Returns
    -------
    metrics : dict
        Everything written to metrics.json.
    profile : Profile
        The deposit profile of the selected time range.
    kinematics : Kinematics or None
        When the plan measured kinematics.
    """
    full_plan = plan  # the conventions were checked before the frames were read (deposit._check_variant)
    dep, plan, L, real_edges = _past(_deposit(tracks, full_plan), full_plan, scene.heap_length, request.x_start)
    windows, series = _windows(dep, tracks.times, request.blocks, plan, L, request.steady_tol)
    chosen, selection = _select(tracks.times, windows, series, request)
    m = _measure(run_dir, dep, chosen, selection, request.blocks, plan, L)
    m = replace(m, profile=replace(m.profile, edges=real_edges))
    selection["steady_tol"] = request.steady_tol
    sel_stats = [tracks.stats[i] for i in chosen]
    main = m.main
    wall = run_info.get("wall_time_s")
    metrics: dict[str, Any] = {
        "xbar_l": m.centroid.xbar_l,
        "offset": m.centroid.offset,
        "xbar_l_se": main["xbar_l_se"],
        "uncertainty": {
            "method": "delete-one-block jackknife over deposit laid down in successive time windows",
            "blocks": m.blocks,
            "xbar_l_blocks": main["xbar_l_blocks"],
            "xbar_l_se_batch_means": main["xbar_l_se_batch"],
        },
        "class": classify_offset(m.centroid.offset, main["xbar_l_se"]),
        "mixed_band": MIXED_BAND,
        "bins": plan.bins,
        "heap_length_m": scene.heap_length,
        "measured_from_m": float(real_edges[0]),
        "deposit": _deposit_block(m, dep, scene.feed_volume_fraction_large),
        "selection": selection,
        "xbar_l_whole_deposit": _whole_deposit_xbar(dep, plan, L),
        "windows": series,
        "flowing_layer": _layer_block(sel_stats, m, full_plan, request, scene.d_large),
        "frames": {
            "n": int(tracks.steps.size), "first_step": int(tracks.steps[0]),
            "last_step": int(tracks.steps[-1]), "particles_last": int(tracks.final.ids.size),
            "unknown_type_rows_last": int(tracks.stats[-1].n_unknown_type),
        },
        "simulated_time_s": float(tracks.times[-1]),
        "run_wall_time_s": float(wall) if isinstance(wall, (int, float)) else None,
        "analysis_wall_time_s": time.perf_counter() - request.started,
        "analysis_ranks": tracks.ranks,
    }
    kin = None
    if plan.k_along is not None and plan.k_normal is not None:
        per = [s.kinematics for s in sel_stats if s.kinematics is not None]
        if not per:
            raise AnalysisError(f"{run_dir}: no frame allowed a surface fit for the kinematics")
        kin = combine_kinematics(per, plan.k_along, plan.k_normal)
        metrics["kinematics"] = {"frames": len(per), "along_bins": int(plan.k_along.size - 1),
                                 "normal_bins": int(plan.k_normal.size - 1),
                                 "normal_bin_m": float(plan.k_normal[1] - plan.k_normal[0])}
    return metrics, m.profile, kin
