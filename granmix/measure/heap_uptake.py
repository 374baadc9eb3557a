"""What the bed of a heap takes from its flowing layer: the deposit's concentration against
the layer's at its bottom.

The continuum heap model (physics brief §6; :func:`granmix.model.continuum.solve_heap`)
lets the bed grow by taking the layer's material at the concentration of the layer's
lowest cell: the deposit at ``x`` is what the layer carries at its bottom there. Nothing
in the model sorts particles as they come to rest. A DEM bed could do that (small
particles caught in the bed's surface while large ones roll on), and the deposit would
then be more sorted than the layer above it. This module measures both sides of that rule
over the steady part of a finished heap run, in the heap table's time blocks
(:func:`granmix.measure.heap_layer.measure_heap_run`: its frame pass finds the surface,
the layer's bottom and when each particle came to rest; a second read of the frames
takes the layer's particles):

- ``c_deposit``: the large volume fraction of the particles deposited, in the block's
  frames, in an along bin (by streamwise position ``x``, m): deposited as the deposit
  analysis decides (:mod:`granmix.measure.heap_metrics`: slow from that frame on, below
  the last frame's flowing layer);
- ``c_bottom``: the large volume fraction of the *flowing* particles (in-plane speed at
  least the threshold ``v_th``) whose centres lie within ``band`` large diameters above
  the layer's bottom, measured normal to the surface (``band d_l / cos(theta)`` vertically,
  ``theta`` the median surface angle), the bottom being the frame's ``z_bottom`` of the
  particle's streamwise surface bin (as ``granmix analyse`` finds it): the layer's lowest
  cell, with the bed below it left out by the speed, not by a depth, so that the deposit
  itself cannot enter it;
- ``c_layer``: the concentration of the layer's flux, the speed-weighted large volume
  fraction of all its flowing particles, ``sum v_L |u| / sum v |u|``: what the layer carries
  on average. It is the contrast: a bed that took the layer's average would deposit it.

Per along bin, values are the means over the blocks and errors their scatter (consecutive
dump frames are correlated; the deposit of neighbouring blocks is not); ``diff`` is
``c_deposit - c_bottom`` with its error from the blocks' own differences (both come from
the same blocks) and ``z = diff / diff_se``. A bed that takes what the layer brings to it
gives ``diff`` within its errors of nought at every along bin; a sorting bed, ``diff < 0``
where the large particles are carried away from the bed (rising mixtures).

Examples
--------
>>> UPTAKE_COLUMNS[6:10]
('x_lo_m', 'x_hi_m', 'n_blocks', 'n_deposited')
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.core.errors import AnalysisError
from granmix.measure import heap_layer
from granmix.measure.kinematics import mean_se

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["UPTAKE_COLUMNS", "deposit_uptake"]

#: One row per along bin: the case, its time range (s), the along bin (m, streamwise positions),
#: the blocks with both a deposit and a bottom band there, the particles deposited there in
#: the range, the layer depth (m; the mean over blocks of each block's median), and the three
#: concentrations with standard errors over blocks (each over the blocks that have it), the
#: difference ``c_deposit - c_bottom`` over the blocks with both, its error and significance.
UPTAKE_COLUMNS: tuple[str, ...] = ("case", "R_d", "R_rho", "c_l0", "t_lo", "t_hi", "x_lo_m", "x_hi_m", "n_blocks",
                                   "n_deposited", "delta_m", "c_deposit", "c_deposit_se", "c_bottom", "c_bottom_se",
                                   "c_layer", "c_layer_se", "diff", "diff_se", "z")
#: ``f`` of the speed threshold ``f sqrt(g d_s)`` of the frame pass (the heap table's).
THRESHOLD_FACTOR = heap_layer.DEFAULT_THRESHOLD_FACTOR


def _block_frames(groups: list[list[int]], inside: list[int]) -> list[np.ndarray]:
    """All frames of the range per time block: the first block from the range's first frame,
    each later one from its first frame with kinematics, each up to the frame before the next
    block's first (the last block to the range's last frame), frame indices."""
    starts = [inside[0]] + [g[0] for g in groups[1:]] + [inside[-1] + 1]
    return [np.arange(starts[b], starts[b + 1]) for b in range(len(groups))]


def _surface_line(stats: Any, centres: np.ndarray) -> tuple[float, float] | None:
    """``(a, b)`` of the frame's fitted surface line ``z = a + b x`` (m, dimensionless), as the
    frame pass fits it through the surface bins; None without two of them."""
    ok = np.isfinite(stats.z_surface)
    if ok.sum() < 2:
        return None
    b, a = np.polyfit(centres[ok], stats.z_surface[ok], 1)
    return float(a), float(b)


def _layer_sums(run_dir: Path, plan: Any, tracks: Any, frames: list[np.ndarray], along_edges: np.ndarray,
                band: float) -> np.ndarray:
    """Per block and along bin, (B, A, 4): the volumes (m^3) of the bottom band's flowing particles,
    large and all, and the speed-weighted volumes (m^4/s) of all flowing particles, large and all.

    The band is measured normal to the frame's fitted surface line: the flowing particles
    whose normal coordinate lies less than ``band`` (m) above the layer's bottom of their
    streamwise surface bin, the :data:`~granmix.measure.heap_input.BOTTOM_QUANTILE` of the
    flowing particles' normal coordinates there (the flowing particles below it included)."""
    from granmix.measure.dumps import dump_files, read_frames
    from granmix.measure.heap_input import BOTTOM_MIN_COUNT, BOTTOM_QUANTILE, _known_rows
    from granmix.measure.surface import bin_index, kth_of_flagged

    block_of = {int(i): b for b, f in enumerate(frames) for i in f}
    steps = {int(tracks.steps[i]): i for i in block_of}
    n_a, n_p = along_edges.size - 1, plan.edges.size - 1
    centres = 0.5 * (plan.edges[1:] + plan.edges[:-1])
    out = np.zeros((len(frames), n_a, 4))
    v_th = float(plan.thresholds[0])
    # the frames of the range only are converted (the pass counted frames over the files in this order)
    for frame in read_frames(dump_files(run_dir), columns=("id", "type", "x", "z", "vx", "vz"),
                             optional_columns=("radius",), select=block_of.__contains__):
        i = steps.get(frame.timestep)
        line = None if i is None else _surface_line(tracks.stats[i], centres)
        if i is None or line is None:
            continue
        rows = _known_rows(frame, plan)
        a_s, b_s = line
        n = (rows.z - a_s - b_s * rows.x) / math.hypot(1.0, b_s)
        speed = np.hypot(rows.vx, rows.vz)
        p = bin_index(rows.x, plan.edges)
        a = bin_index(rows.x, along_edges)
        flowing = (speed >= v_th) & (a >= 0) & (p >= 0)
        order = np.lexsort((n, p))
        bottom = kth_of_flagged(n[order], p[order], flowing[order], n_p, BOTTOM_QUANTILE, BOTTOM_MIN_COUNT)
        n_bottom = np.where(p >= 0, bottom[np.clip(p, 0, n_p - 1)], np.nan)
        with np.errstate(invalid="ignore"):
            in_band = flowing & (n < n_bottom + band)
        volume = 4.0 / 3.0 * np.pi * rows.r ** 3
        large = plan.large_of_type[rows.types]
        for col, (mask, weight) in enumerate(((in_band & large, volume), (in_band, volume),
                                              (flowing & large, volume * speed), (flowing, volume * speed))):
            out[block_of[i], :, col] += np.bincount(a[mask], weights=weight[mask], minlength=n_a)
    return out


def deposit_uptake(
    rundir: str | Path,
    *,
    t_start: float | None = None,
    t_end: float | None = None,
    along_bins: int = 4,
    band: float = 0.5,
) -> "pd.DataFrame":
    """The deposit's concentration against the flowing layer's at its bottom, per along bin.

    Parameters
    ----------
    rundir : str or Path
        A finished heap run directory (as :func:`granmix.measure.heap_layer.measure_heap_run`).
    t_start, t_end : float, optional
        Simulated time range, s; defaults as for the heap table (the deposit analysis'
        steady start, the last frame).
    along_bins : int
        Bins along the heap length ``[0, L]`` by streamwise position, at least 1.
    band : float
        Thickness of the layer's bottom band normal to the surface, in large diameters, > 0.

    Returns
    -------
    pandas.DataFrame
        One row per along bin, columns :data:`UPTAKE_COLUMNS` (module docstring).

    Raises
    ------
    AnalysisError
        When the directory is not a finished heap run, a parameter is out of range, the
        range holds fewer than the heap table's minimum of time blocks, or no particle was
        deposited in it; the message names the run and the field.
    """
    import pandas as pd

    import dataclasses

    from granmix.measure.heap_metrics import _deposit
    from granmix.measure.surface import bin_index

    run_dir = Path(rundir)
    if isinstance(band, bool) or not (isinstance(band, (int, float)) and math.isfinite(band) and band > 0):
        raise AnalysisError(f"{run_dir}: band = {band!r}: allowed a number > 0 (large diameters)")
    heap_layer._check_parameters(run_dir, t_start, t_end, None, along_bins, 2, THRESHOLD_FACTOR)
    heap = heap_layer._load_heap(run_dir)
    plan, tracks = heap_layer._frame_pass(run_dir, heap.scene, along_bins, 2, THRESHOLD_FACTOR)
    t_lo, t_hi, inside, groups, angle = heap_layer._steady_range(run_dir, tracks, t_start, t_end, None)
    frames = _block_frames(groups, inside)
    edges = np.linspace(0.0, heap.scene.heap_length, along_bins + 1)
    dep = _deposit(tracks, plan)
    along = bin_index(dep.x, edges)
    volumes = dataclasses.replace(dep, bin=np.where(dep.bin >= 0, along, -1)).volumes(0, frames, along_bins)
    n_dep = np.bincount(along[np.isin(dep.frame[0], np.concatenate(frames)) & (dep.bin >= 0) & (along >= 0)],
                        minlength=along_bins)
    if not n_dep.any():
        raise AnalysisError(f"{run_dir}: no particle was deposited in the time range {t_lo:.6g} to {t_hi:.6g} s; "
                            "allowed: a range in which the heap grows (an earlier t_start)")
    sums = _layer_sums(run_dir, plan, tracks, frames, edges, band * heap.scene.d_large)
    delta = np.stack([heap_layer._layer_depth([tracks.stats[i] for i in f], plan, edges, angle) for f in frames])
    v_dep = np.stack(volumes, axis=-1)  # (B, A, 2): large, all
    stacked = {"c_deposit": _ratio(v_dep[..., 0], v_dep[..., 1]), "c_bottom": _ratio(sums[..., 0], sums[..., 1]),
               "c_layer": _ratio(sums[..., 2], sums[..., 3]), "delta": delta}
    stacked["diff"] = stacked["c_deposit"] - stacked["c_bottom"]
    m = {k: mean_se(v) for k, v in stacked.items()}
    key = {**{k: heap.key[k] for k in ("case", "R_d", "R_rho", "c_l0")}, "t_lo": round(t_lo, 6), "t_hi": round(t_hi, 6)}
    rows = []
    for a in range(along_bins):
        diff, diff_se = float(m["diff"][0][a]), float(m["diff"][1][a])
        rows.append({**key, "x_lo_m": float(edges[a]), "x_hi_m": float(edges[a + 1]),
                     "n_blocks": int(m["diff"][2][a]), "n_deposited": int(n_dep[a]), "delta_m": float(m["delta"][0][a]),
                     **{f"{k}{s}": float(m[k][i][a]) for k in ("c_deposit", "c_bottom", "c_layer")
                        for i, s in ((0, ""), (1, "_se"))},
                     "diff": diff, "diff_se": diff_se,
                     "z": diff / diff_se if math.isfinite(diff_se) and diff_se > 0 else math.nan})
    return pd.DataFrame(rows, columns=list(UPTAKE_COLUMNS))


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """``num / den`` where ``den > 0``, NaN elsewhere."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)
