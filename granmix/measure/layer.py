"""The flowing layer of a periodic chute run: per-bin ``c_l``, shear rate and ``w_l`` in time windows.

Physics brief §7. A chute run (:mod:`granmix.scenes.chute`) is binned normal to its
base; per frame :func:`granmix.measure.kinematics.frame_kinematics` gives the volumes
and velocity sums, per time block :func:`~granmix.measure.kinematics.combine_kinematics`
the local large-particle volume concentration ``c_l``, the shear rate
``gamma_dot = du/dz`` and the segregation velocity ``w_l`` (mean normal velocity of the
large particles minus the mixture's, by volume). Per time window the block means give
the values and their scatter the standard errors (:func:`measure_run`), so velocity
correlations shorter than a block do not make the errors optimistic. :func:`select_bins`
keeps the dense, sheared bins a calibration fits (:mod:`granmix.studies.calibration`).

Examples
--------
>>> y, se = _window_stats(np.array([[0.02], [0.04]]), np.array([[10.0], [10.0]]), 0.002)
>>> float(y[0]), round(float(se[0]), 6)
(1.5, 0.5)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.core.errors import AnalysisError
from granmix.measure.kinematics import mean_se

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from granmix.measure.kinematics import FrameKinematics

#: Mixture diffusion coefficient prefactor A of D = A gamma_dot dbar^2 (physics brief §3).
DIFFUSION_A = 0.042
#: Columns of the per-bin measurement table, in order.
TABLE_COLUMNS: tuple[str, ...] = (
    "case", "role", "R_d", "R_rho", "c_l0", "seed", "t_lo", "t_hi", "z_d_l",
    "n_blocks", "n_large", "n_small", "solid_fraction",
    "c_l", "c_l_se", "shear_rate", "shear_rate_se", "w_l", "w_l_se", "dcdz",
    "y", "y_se", "y_diffusion",
)
#: The measured columns of :data:`TABLE_COLUMNS` that are floats per bin.
_VALUE_COLUMNS: tuple[str, ...] = TABLE_COLUMNS[TABLE_COLUMNS.index("c_l"):]
#: Tolerance on frame times when sorting frames into windows and blocks, s.
_T_EPS = 1e-9


def _window_stats(blocks_w: np.ndarray, blocks_g: np.ndarray, d_s: float) -> tuple[np.ndarray, np.ndarray]:
    """``y = mean(w) / (mean(g) d_s)`` per bin and its standard error from block scatter.

    ``blocks_w``, ``blocks_g`` are (B, M) arrays of per-block ``w_l`` (m/s) and shear
    rate (1/s); ``d_s`` is the small diameter, m. The error is the delta-method one with
    the block covariance of ``w`` and ``g``; bins with fewer than two blocks get NaN.
    """
    ok = np.isfinite(blocks_w) & np.isfinite(blocks_g)
    B = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(ok, blocks_w, 0.0).sum(axis=0) / B
        g = np.where(ok, blocks_g, 0.0).sum(axis=0) / B
        dw = np.where(ok, blocks_w - w, 0.0)
        dg = np.where(ok, blocks_g - g, 0.0)
        var_w = (dw**2).sum(axis=0) / (B - 1) / B
        var_g = (dg**2).sum(axis=0) / (B - 1) / B
        cov = (dw * dg).sum(axis=0) / (B - 1) / B
        y = w / (g * d_s)
        var_y = (var_w + (y * d_s) ** 2 * var_g - 2.0 * y * d_s * cov) / (g * d_s) ** 2
    y = np.where(B >= 2, y, np.nan)
    return y, np.sqrt(np.where(B >= 2, np.maximum(var_y, 0.0), np.nan))


def _layer_frames(
    run_dir: Path, derived: dict[str, Any], t_start: float, along_edges: np.ndarray, normal_edges: np.ndarray
) -> list[tuple[float, FrameKinematics]]:
    """``(time, per-frame sums)`` of every dumped frame from ``t_start`` (s) on; the frozen base left out."""
    from granmix.measure.dumps import dump_files, read_frames
    from granmix.measure.kinematics import frame_kinematics

    dt, z0 = derived["dt"], derived["base"]["top"]
    vol_of_type = {int(t): math.pi / 6.0 * v["diameter"] ** 3 for t, v in derived["types"].items()}
    large_types = [int(t) for t, v in derived["types"].items() if v["species"] == "large"]
    files = dump_files(run_dir)
    if not files:
        raise AnalysisError(f"{run_dir}: no dump files in post/")
    frames = []
    for fr in read_frames(files, columns=["type", "x", "z", "vx", "vz"]):
        t = fr.timestep * dt
        if t < t_start - _T_EPS:
            continue
        typ = fr["type"].astype(int)
        keep = typ != derived["wall_type"]
        typ = typ[keep]
        volume = np.vectorize(vol_of_type.get, otypes=[float])(typ) if typ.size else np.zeros(0)
        fk = frame_kinematics(fr["x"][keep], fr["z"][keep], fr["vx"][keep], fr["vz"][keep], np.isin(typ, large_types),
                              volume, (z0, 0.0), along_edges, normal_edges, timestep=fr.timestep)
        frames.append((t, fk))
    if not frames:
        raise AnalysisError(f"{run_dir}: no frame after t_start = {t_start} s")
    return frames


def _window_bins(
    in_w: Sequence[tuple[float, FrameKinematics]], t_lo: float, window: float, block: float,
    along_edges: np.ndarray, normal_edges: np.ndarray, d_s: float, d_l: float, bin_volume: np.ndarray,
) -> dict[str, np.ndarray] | None:
    """Per-bin values and errors of one window from its frames (``None`` below two filled blocks).

    Keys: the measured columns of :data:`TABLE_COLUMNS` (``n_blocks`` ... ``y_diffusion``).
    """
    from granmix.measure.kinematics import combine_kinematics

    blocks = []
    for ib in range(max(1, int(round(window / block)))):
        b_lo, b_hi = t_lo + ib * block, t_lo + (ib + 1) * block
        fb = [f for t, f in in_w if b_lo - _T_EPS <= t < b_hi - _T_EPS]
        if fb:
            blocks.append(combine_kinematics(fb, along_edges, normal_edges))
    if len(blocks) < 2:
        return None
    c_b = np.stack([k.c_l[0] for k in blocks])
    g_b = np.stack([k.shear_rate[0] for k in blocks])
    w_b = np.stack([k.w_l[0] for k in blocks])
    c_m, c_se, _ = mean_se(c_b)
    g_m, g_se, _ = mean_se(g_b)
    w_m, w_se, nb = mean_se(w_b)
    y, y_se = _window_stats(w_b, g_b, d_s)
    centres = 0.5 * (normal_edges[1:] + normal_edges[:-1])
    dcdz = np.gradient(c_m, centres) if centres.size > 1 else np.zeros_like(c_m)
    dbar = c_m * d_l + (1.0 - c_m) * d_s
    with np.errstate(invalid="ignore", divide="ignore"):
        y_diff = DIFFUSION_A * dbar**2 * dcdz / (c_m * d_s)
    return {
        "n_blocks": nb, "n_large": np.sum([f.n_large[0] for _, f in in_w], axis=0),
        "n_small": np.sum([f.n_small[0] for _, f in in_w], axis=0),
        "solid_fraction": np.sum([f.v_all[0] for _, f in in_w], axis=0) / (len(in_w) * bin_volume),
        "c_l": c_m, "c_l_se": c_se, "shear_rate": g_m, "shear_rate_se": g_se, "w_l": w_m, "w_l_se": w_se,
        "dcdz": dcdz, "y": y, "y_se": y_se, "y_diffusion": y_diff,
    }


def measure_run(
    rundir: str | Path,
    *,
    t_start: float = 0.5,
    window: float = 0.5,
    block: float = 0.05,
    bin_width: float = 1.0,
) -> "pd.DataFrame":
    """Per-bin ``c_l``, shear rate and ``w_l`` of one chute run, in time windows.

    Parameters
    ----------
    rundir : str or Path
        A finished chute run directory (:func:`granmix.runs.rundir.render` with
        ``scene_type="chute"``, then run). Its ``case.json``, when present, names the
        case and its role.
    t_start : float
        Frames before this simulated time are skipped (settling, start of flow), s.
    window : float
        Length of the time windows, s; each window gives one row per bin.
    block : float
        Length of the time blocks within a window, s. Means over blocks give the
        values; their scatter gives the standard errors, so velocity correlations
        shorter than a block do not make the errors optimistic.
    bin_width : float
        Bin thickness normal to the base, in large diameters.

    Returns
    -------
    pandas.DataFrame
        One row per (window, bin) with both species present, columns
        :data:`TABLE_COLUMNS` (``z_d_l``: bin centre above the base's top in ``d_l``;
        ``w_l`` m/s, ``shear_rate`` 1/s, ``dcdz`` 1/m; ``y = w_l / (gamma_dot d_s)``
        and its error ``y_se``; ``y_diffusion = A dbar^2 (dc_l/dz) / (c_l d_s)``, the
        Fickian part the relative velocity lacks, dimensionless).
    """
    import pandas as pd

    from granmix.runs.rundir import has_case_record, is_finished, load_run, read_case_record

    run_dir = Path(rundir)
    if not is_finished(run_dir):
        raise AnalysisError(f"{run_dir}: no run.json; the run has not finished (run it with `granmix calibrate run`)")
    scene, derived = load_run(run_dir)
    if derived.get("kind") != "chute":
        raise AnalysisError(f"{run_dir}: not a chute run directory (derived.kind = {derived.get('kind')!r})")
    case = read_case_record(run_dir) if has_case_record(run_dir) else {}
    sp = scene["species"]
    d_s, d_l = sp["d_s"], sp["R_d"] * sp["d_s"]
    length, gap = derived["geometry"]["length"], derived["geometry"]["gap"]
    top = derived["geometry"]["box_hi"][2] - derived["base"]["top"]
    normal_edges = np.arange(0.0, top + bin_width * d_l, bin_width * d_l)
    along_edges = np.array([0.0, length])
    frames = _layer_frames(run_dir, derived, t_start, along_edges, normal_edges)
    t_end = derived["steps_total"] * derived["dt"]
    bin_volume = length * gap * np.diff(normal_edges)
    centres = 0.5 * (normal_edges[1:] + normal_edges[:-1])
    key = {"case": case.get("id", run_dir.name), "role": case.get("role", ""), "R_d": sp["R_d"], "R_rho": sp["R_rho"],
           "c_l0": scene["mixture"]["c_l"], "seed": scene["run"]["seed"]}
    rows = []
    for iw in range(max(1, int(math.floor((t_end - t_start) / window + 1e-6)))):
        t_lo, t_hi = t_start + iw * window, t_start + (iw + 1) * window
        in_w = [(t, f) for t, f in frames if t_lo - _T_EPS <= t < t_hi - _T_EPS]
        b = _window_bins(in_w, t_lo, window, block, along_edges, normal_edges, d_s, d_l, bin_volume)
        if b is None:
            continue
        for j in range(centres.size):
            if not (b["n_large"][j] > 0 and b["n_small"][j] > 0 and np.isfinite(b["y"][j])):
                continue
            rows.append({**key, "t_lo": round(t_lo, 6), "t_hi": round(t_hi, 6), "z_d_l": centres[j] / d_l,
                         **{k: b[k][j] for k in _VALUE_COLUMNS},
                         "n_blocks": int(b["n_blocks"][j]), "n_large": int(b["n_large"][j]),
                         "n_small": int(b["n_small"][j]), "solid_fraction": b["solid_fraction"][j]})
    return pd.DataFrame(rows, columns=list(TABLE_COLUMNS))


def select_bins(
    table: "pd.DataFrame",
    *,
    min_solid_fraction: float = 0.45,
    min_shear_rate: float = 0.1,
    diffusion_correction: bool = True,
    flux_weights: bool = False,
) -> "pd.DataFrame":
    """Rows of a measurement table used in the fit, with the fitted quantity ``y_fit``
    and the error its fit weights it by, ``y_fit_se``.

    A bin is used when it is dense (solid fraction at least ``min_solid_fraction``,
    which drops the dilute surface), sheared (shear rate at least ``min_shear_rate``
    times the largest shear rate among the dense bins of its run, which drops the
    creeping bed), and has a finite, positive error from at least three blocks.

    Parameters
    ----------
    table : pandas.DataFrame
        Rows of :func:`measure_run` (columns :data:`TABLE_COLUMNS`).
    min_solid_fraction : float
        Smallest solid fraction of a used bin (dimensionless).
    min_shear_rate : float
        Smallest shear rate of a used bin, as a fraction of its run's largest dense-bin one.
    diffusion_correction : bool
        Fit ``y + y_diffusion`` instead of ``y``.
    flux_weights : bool
        Weight each bin by its share of the along-surface flux as well as by its error:
        ``y_fit_se = y_se sqrt(<f> / f)`` with ``f = solid_fraction * u_m_s`` and ``<f>``
        its mean over the run's used bins, so the fit follows the bins that carry the
        material the deposit is laid from (bins that do not move forward are dropped).
        Heap tables only (they carry ``u_m_s``); ``y_se`` keeps the measured error.

    Returns
    -------
    pandas.DataFrame
        The used rows with added ``y_fit`` and ``y_fit_se`` columns.

    Raises
    ------
    AnalysisError
        When ``flux_weights`` is asked of a table without the along-surface speed ``u_m_s``.
    """
    t = table.copy()
    dense = t["solid_fraction"] >= min_solid_fraction
    gmax = t["shear_rate"].where(dense).groupby(t["case"]).transform("max")
    ok = (
        dense
        & (t["shear_rate"] >= min_shear_rate * gmax)
        & (t["n_blocks"] >= 3)
        & np.isfinite(t["y"]) & np.isfinite(t["y_se"]) & (t["y_se"] > 0)
    )
    if flux_weights:
        if "u_m_s" not in t:
            raise AnalysisError("flux weights need the along-surface speed u_m_s of a heap layer table "
                                "(granmix calibrate measure-heap); this table has none")
        ok &= np.isfinite(t["u_m_s"]) & (t["u_m_s"] > 0)
    t = t[ok].copy()
    t["y_fit"] = t["y"] + (t["y_diffusion"].fillna(0.0) if diffusion_correction else 0.0)
    t["y_fit_se"] = t["y_se"]
    if flux_weights:
        flux = t["solid_fraction"] * t["u_m_s"]
        t["y_fit_se"] = t["y_se"] * np.sqrt(flux.groupby(t["case"]).transform("mean") / flux)
    return t
