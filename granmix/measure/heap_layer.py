"""The flowing layer of a heap run as a calibration table: per-bin ``c_l``, shear rate and ``w_l``.

Physics brief §7 (the published calibration measures inside the heap's flowing layer)
and §5 (the heap's free surface, flowing layer and steady start). :func:`measure_heap_run`
reads a finished heap run's frames in one pass as ``granmix analyse --kinematics`` does
(:func:`granmix.measure.heap_input.track_frames`: particles a retiring run removed are
put back at rest where they were retired, so the surface fit and the layer depth are the
analysis' own; they lie in the buried deposit, below the flowing layer), bins every frame
along and normal to its fitted free surface (:func:`granmix.measure.kinematics.frame_kinematics`),
and over the steady part of the run gives one row per (along bin, normal bin). The frames
of the time range are split into consecutive time blocks; per block
:func:`~granmix.measure.kinematics.combine_kinematics` gives ``c_l``, ``gamma_dot = du/dn``
and ``w_l`` (means over the block's frames), and the block means give the values and their
scatter the standard errors, because consecutive dump frames are correlated (as
:mod:`granmix.measure.layer` does for the chute). The table goes unchanged into
:func:`granmix.measure.layer.select_bins` and :func:`granmix.studies.calibration.fit.fit_table`.

The table (:data:`HEAP_TABLE_COLUMNS`) has the chute table's columns
(:data:`granmix.measure.layer.TABLE_COLUMNS`) with their names and meanings: ``role``
"heap"; ``c_l0`` the feed's large volume fraction; ``t_lo``, ``t_hi`` the time range used
(s); ``z_d_l`` the bin centre's normal position below the fitted free surface in large
diameters (negative); ``c_l`` the large volume concentration; ``shear_rate`` ``du/dn``
(1/s); ``w_l`` the mean surface-normal velocity of the large particles minus the mixture's,
positive away from the bed (m/s; NaN where a species is missing); ``dcdz`` ``dc_l/dn``
(1/m); ``y = w_l / (gamma_dot d_s)`` and ``y_diffusion`` (dimensionless); ``solid_fraction``
of the bin's volume (the along bin's length on the surface line times one large diameter
times the gap). Then the heap's own:

- ``x_lo_m``, ``x_hi_m``: the along bin, as streamwise positions of the foot on the surface (m);
- ``u_m_s``: the mixture's volume-weighted mean along-surface velocity (m/s);
- ``delta_m``: the median flowing-layer depth normal to the surface at that along bin over
  the same frames, as ``granmix analyse`` measures ``delta`` (m, :func:`_layer_depth`);
- ``inertial_number``: ``I = |gamma_dot| dbar / sqrt(P / rho_p)`` with
  ``dbar = c_l d_l + (1 - c_l) d_s`` (m) and ``rho_p = c_l rho_l + (1 - c_l) rho_s``
  (kg/m^3) the bin's volume-weighted mean diameter and density, and
  ``P = phi rho_p g cos(theta) h`` (Pa) the lithostatic pressure at the depth ``h`` (m)
  of the bin centre below the surface, with ``phi`` the constant
  :data:`PRESSURE_SOLID_FRACTION` (not the bin's measured solid fraction, which the partly
  filled surface bin understates and which is not the overburden's) and ``theta`` the
  median fitted surface angle of the frames; so ``rho_p`` cancels and
  ``I = |gamma_dot| dbar / sqrt(phi g cos(theta) h)``.

Examples
--------
>>> HEAP_TABLE_COLUMNS[-5:]
('x_lo_m', 'x_hi_m', 'inertial_number', 'u_m_s', 'delta_m')
>>> round(float(_inertial_number(10.0, 0.0025, 1000.0, 0.01, math.radians(28.0))), 4)
0.1097
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.core.constants import GRAVITY
from granmix.core.errors import AnalysisError, ConfigError
from granmix.measure.heap_input import FramePlan, FrameStats, SceneInfo, Tracks
from granmix.measure.kinematics import mean_se
from granmix.measure.layer import DIFFUSION_A, TABLE_COLUMNS, _window_stats

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["HEAP_TABLE_COLUMNS", "DEFAULT_BLOCKS", "MIN_BLOCKS", "PRESSURE_SOLID_FRACTION", "keep_previous_bins",
           "measure_heap_run"]

#: Columns of the heap table: the chute table's, then the heap's own.
HEAP_TABLE_COLUMNS: tuple[str, ...] = TABLE_COLUMNS + ("x_lo_m", "x_hi_m", "inertial_number", "u_m_s", "delta_m")
#: Time blocks the frames of the range are split into when no block length is given.
DEFAULT_BLOCKS: int = 8
#: Fewest time blocks (with frames) a measurement accepts: errors need a scatter.
MIN_BLOCKS: int = 3
#: Solid fraction of the overburden in the lithostatic pressure of the inertial number.
PRESSURE_SOLID_FRACTION: float = 0.6
#: Streamwise bins of the free surface and the flowing-layer depth (as ``granmix analyse``).
SURFACE_BINS: int = 20
#: ``f`` of the speed threshold ``v_th = f sqrt(g d_s)`` that separates flowing from slow particles.
DEFAULT_THRESHOLD_FACTOR: float = 0.1
#: Tolerance on frame times, s.
_T_EPS = 1e-9


@dataclass(frozen=True)
class _Heap:
    """What the table needs from a heap run directory."""

    scene: SceneInfo
    key: dict[str, Any]   # case, role, R_d, R_rho, c_l0, seed
    d_s: float            # small diameter, m
    rho: tuple[float, float]  # small and large densities, kg/m^3
    gap: float            # distance between the side plates, m


def _check_parameters(run_dir: Path, t_start: float | None, t_end: float | None, block: float | None,
                      along_bins: int, normal_bins: int, threshold_factor: float) -> None:
    """Refuse parameters out of range before any frame is read."""
    checks = [
        (isinstance(along_bins, int) and not isinstance(along_bins, bool) and along_bins >= 1,
         f"along_bins = {along_bins!r}: allowed an integer >= 1"),
        (isinstance(normal_bins, int) and not isinstance(normal_bins, bool) and normal_bins >= 2,
         f"normal_bins = {normal_bins!r}: allowed an integer >= 2 (the shear rate needs neighbouring bins)"),
        (threshold_factor > 0, f"threshold_factor = {threshold_factor}: allowed > 0 (v_th = f sqrt(g d_s))"),
        (block is None or block > 0, f"block = {block} s: allowed > 0 s, or None for {DEFAULT_BLOCKS} blocks"),
        (t_start is None or (_is_number(t_start) and t_start >= 0), f"t_start = {t_start!r} s: allowed a number >= 0 s"),
        (t_end is None or (_is_number(t_end) and t_end > 0), f"t_end = {t_end!r} s: allowed a number > 0 s"),
        (t_start is None or t_end is None or not (_is_number(t_start) and _is_number(t_end)) or t_end > t_start,
         f"t_end = {t_end} s: allowed > t_start ({t_start} s)"),
    ]
    for ok, message in checks:
        if not ok:
            raise AnalysisError(f"{run_dir}: {message}")


def _is_number(value: Any) -> bool:
    """A finite real number, not a bool."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _load_heap(run_dir: Path) -> _Heap:
    """The scene of a finished heap run; AnalysisError when it is not one."""
    from granmix.measure.heap_input import load_scene
    from granmix.runs.rundir import has_case_record, is_finished, read_case_record, read_scene_doc

    try:
        doc = read_scene_doc(run_dir)
    except ConfigError as err:
        raise AnalysisError(f"{run_dir}: not a heap run directory: {err}") from err
    kind = doc.get("scene_type")
    if kind != "heap":
        raise AnalysisError(f"{run_dir}: not a heap run directory (scene_type = {kind!r}; allowed: 'heap'); "
                            "a chute run is measured by granmix.measure.layer.measure_run")
    if not is_finished(run_dir):
        raise AnalysisError(f"{run_dir}: no run.json; the run has not finished (run it with `granmix run`)")
    scene = load_scene(run_dir)
    sc, derived = _part(doc, "scene"), doc["derived"]
    gap = _part(derived, "geometry").get("gap", _part(sc, "geometry").get("gap"))
    if not (isinstance(gap, (int, float)) and gap > 0):
        raise AnalysisError(f"{run_dir}: scene.json derived.geometry.gap = {gap!r}: allowed a number > 0 m "
                            "(the solid fraction needs the distance between the side plates)")
    rho = {sp: dens for sp, _, dens in scene.types.values()}
    rho_s = rho.get("small", rho.get("large", math.nan))
    rho_l = rho.get("large", rho_s)
    species = _part(sc, "species")
    case = read_case_record(run_dir) if has_case_record(run_dir) else {}
    key = {"case": case.get("id", run_dir.name), "role": "heap",
           "R_d": float(species.get("R_d", scene.d_large / scene.d_small)),
           "R_rho": float(species.get("R_rho", rho_l / rho_s)),
           "c_l0": _part(sc, "feed").get("c_l", scene.feed_volume_fraction_large),
           "seed": _part(sc, "run").get("seed")}
    return _Heap(scene, key, float(species.get("d_s", scene.d_small)), (rho_s, rho_l), float(gap))


def _part(doc: dict[str, Any], key: str) -> dict[str, Any]:
    """``doc[key]`` when it is a mapping, else an empty one."""
    value = doc.get(key)
    return value if isinstance(value, dict) else {}


def _steady_start(run_dir: Path, times: np.ndarray) -> float:
    """The steady start of the deposit analysis, s: metrics.json ``selection.t_start_s``, else
    :func:`granmix.measure.deposit.analyse_run` with its defaults; refused when it found none."""
    from granmix.measure.deposit import analyse_run
    from granmix.runs.rundir import read_metrics

    selection = read_metrics(run_dir, missing_ok=True).get("selection") or {}
    if not isinstance(selection.get("t_start_s"), (int, float)):
        res = analyse_run(run_dir)
        assert res is not None  # serial: rank 0
        selection = res.metrics["selection"]
    if selection.get("steady") is False:
        raise AnalysisError(f"{run_dir}: the deposit analysis found no steady start (selection.method = "
                            f"{selection.get('method')!r}); give t_start, allowed {times[0]:.6g} s <= t_start < "
                            f"{times[-1]:.6g} s (the frames' span)")
    return float(selection["t_start_s"])


def _frame_pass(run_dir: Path, scene: SceneInfo, along_bins: int, normal_bins: int,
                threshold_factor: float, cap: float = 0.0) -> tuple[FramePlan, Tracks]:
    """One serial pass over the dump frames with the kinematics bins, as ``granmix analyse --kinematics``;
    ``cap`` > 0 (m) adds a normal bin that high above the surface line on top."""
    import dataclasses

    from granmix.measure.dumps import dump_files
    from granmix.measure.heap_input import track_frames
    from granmix.measure.parallel import Communicator
    from granmix.measure.retired import read_retired
    from granmix.measure.surface import bin_edges

    files = dump_files(run_dir)
    if not files:
        raise AnalysisError(f"{run_dir}: no dump files post/dump.<step>.liggghts[.gz]")
    v_th = threshold_factor * math.sqrt(GRAVITY * scene.d_small)
    plan = FramePlan.build(scene, bin_edges(scene.heap_length, SURFACE_BINS), v_th, (along_bins, normal_bins),
                           retired=read_retired(run_dir))
    if cap > 0:
        assert plan.k_normal is not None
        plan = dataclasses.replace(plan, k_normal=np.r_[plan.k_normal, cap])
    tracks = track_frames(run_dir, files, plan, scene.dt, Communicator(None))
    assert tracks is not None  # serial: rank 0
    return plan, tracks


def _steady_range(run_dir: Path, tracks: Tracks, t_start: float | None, t_end: float | None,
                  block: float | None) -> tuple[float, float, list[int], list[list[int]], float]:
    """The measured time range of a frame pass: ``t_lo``, ``t_hi`` (s; by default the deposit
    analysis' steady start and the last frame), the frames in it, their time blocks
    (:func:`_blocks`) and the median surface angle over the range (rad)."""
    t_lo = float(t_start) if t_start is not None else _steady_start(run_dir, tracks.times)
    t_hi = float(t_end) if t_end is not None else float(tracks.times[-1])
    inside, groups = _blocks(run_dir, tracks, t_lo, t_hi, block, defaulted=t_start is None)
    return t_lo, t_hi, inside, groups, _surface_angle([tracks.stats[i] for i in inside])


def _blocks(run_dir: Path, tracks: Tracks, t_lo: float, t_hi: float, block: float | None,
            defaulted: bool) -> tuple[list[int], list[list[int]]]:
    """Frames in ``[t_lo, t_hi]`` (``(t_lo, t_hi]`` when ``t_lo`` is the deposit analysis' steady
    start, ``defaulted``: the frames it measured), all of them for the layer depth, and the time
    blocks of those with kinematics (frame indices); AnalysisError below :data:`MIN_BLOCKS` blocks."""
    times = tracks.times
    first = t_lo + _T_EPS if defaulted else t_lo - _T_EPS
    inside = [i for i in range(times.size) if first <= times[i] <= t_hi + _T_EPS]
    kin = [i for i in inside if tracks.stats[i].kinematics is not None]
    if block is None:
        split = np.array_split(np.array(kin, dtype=int), min(DEFAULT_BLOCKS, len(kin))) if kin else []
        groups = [[int(i) for i in g] for g in split if g.size]
    else:
        n_b = max(1, int(math.floor((t_hi - t_lo) / block + 1e-6)))
        which = [min(int(math.floor((times[i] - t_lo) / block + 1e-6)), n_b - 1) for i in kin]
        groups = [[i for i, w in zip(kin, which) if w == b] for b in sorted(set(which))]
    if len(groups) >= MIN_BLOCKS:
        return inside, groups
    usable = [float(times[i]) for i in range(times.size) if tracks.stats[i].kinematics is not None]
    field = "t_start (the steady start of the deposit analysis)" if defaulted else "t_start"
    if block is None:
        limit = f"{field} <= {usable[-MIN_BLOCKS]:.6g} s" if len(usable) >= MIN_BLOCKS else "a run with more frames"
    else:
        latest = t_hi - MIN_BLOCKS * block
        limit = (f"{field} <= t_end - {MIN_BLOCKS} block = {latest:.6g} s, or " if latest >= times[0] else "") + \
            f"block <= (t_end - t_start) / {MIN_BLOCKS} = {(t_hi - t_lo) / MIN_BLOCKS:.6g} s"
    raise AnalysisError(
        f"{run_dir}: the time range t_start = {t_lo:.6g} s to t_end = {t_hi:.6g} s holds {len(kin)} frame(s) with a "
        f"fitted surface in {len(groups)} time block(s) (block = {'default' if block is None else f'{block} s'}); "
        f"at least {MIN_BLOCKS} blocks are needed; allowed: {limit} (frames span {times[0]:.6g} to {times[-1]:.6g} s)")


def _block_values(stats: list[FrameStats], groups: list[list[int]], plan: FramePlan, heap: _Heap,
                  bin_volume: np.ndarray) -> dict[str, np.ndarray]:
    """Per-bin values and errors, (A, M) arrays, keyed by the measured columns of the chute table
    (``n_blocks`` ... ``y_diffusion``) plus ``u`` (m/s)."""
    from granmix.measure.kinematics import combine_kinematics

    assert plan.k_along is not None and plan.k_normal is not None
    per = [combine_kinematics([k for i in g if (k := stats[i].kinematics) is not None], plan.k_along, plan.k_normal)
           for g in groups]
    c_b, g_b = np.stack([k.c_l for k in per]), np.stack([k.shear_rate for k in per])
    w_b, u_b = np.stack([k.w_l for k in per]), np.stack([k.u for k in per])
    c_m, c_se, _ = mean_se(c_b)
    g_m, g_se, _ = mean_se(g_b)
    w_m, w_se, nb = mean_se(w_b)
    u_m, _, _ = mean_se(u_b)
    y, y_se = _window_stats(w_b, g_b, heap.d_s)
    centres = 0.5 * (plan.k_normal[1:] + plan.k_normal[:-1])
    with np.errstate(invalid="ignore", divide="ignore"):
        dcdz = np.gradient(c_m, centres, axis=1)
        dbar = c_m * heap.scene.d_large + (1.0 - c_m) * heap.d_s
        y_diff = DIFFUSION_A * dbar**2 * dcdz / (c_m * heap.d_s)
    frames = [k for g in groups for i in g if (k := stats[i].kinematics) is not None]
    return {
        "n_blocks": nb, "n_large": np.sum([f.n_large for f in frames], axis=0),
        "n_small": np.sum([f.n_small for f in frames], axis=0),
        "solid_fraction": np.sum([f.v_all for f in frames], axis=0) / (len(frames) * bin_volume),
        "c_l": c_m, "c_l_se": c_se, "shear_rate": g_m, "shear_rate_se": g_se, "w_l": w_m, "w_l_se": w_se,
        "dcdz": dcdz, "y": y, "y_se": y_se, "y_diffusion": y_diff, "u": u_m,
    }


def _surface_angle(stats: list[FrameStats]) -> float:
    """Surface angle to the horizontal, rad, from the median fitted slope of the frames (NaN without one)."""
    slopes = np.array([s.slope for s in stats])
    slopes = slopes[np.isfinite(slopes)]
    return float(np.arctan(-np.median(slopes))) if slopes.size else math.nan


def _layer_depth(stats: list[FrameStats], plan: FramePlan, along_edges: np.ndarray, angle: float) -> np.ndarray:
    """Median flowing-layer depth normal to the surface per along bin, (A,) ndarray, m.

    As ``granmix analyse`` measures ``delta`` (the vertical distance from the free surface
    to the layer's bottom in the streamwise bins of the surface, at the first speed
    threshold, times the cosine of the surface angle), over the surface bins whose centres
    lie in the along bin (the nearest one when none does) and all the frames.
    """
    depth = np.stack([s.z_surface - s.z_bottom[0] for s in stats])
    centres = plan.centres
    out = np.full(along_edges.size - 1, math.nan)
    for a in range(out.size):
        lo, hi = along_edges[a], along_edges[a + 1]
        cols = (centres >= lo) & ((centres < hi) | (a == out.size - 1))
        if not cols.any():
            cols = np.arange(centres.size) == int(np.argmin(np.abs(centres - 0.5 * (lo + hi))))
        d = depth[:, cols]
        d = d[np.isfinite(d)]
        if d.size:
            out[a] = float(np.median(d)) * math.cos(angle)
    return out


def _inertial_number(shear_rate: np.ndarray | float, dbar: np.ndarray | float, rho_p: np.ndarray | float,
                     depth: np.ndarray | float, angle: float) -> np.ndarray:
    """``I = |gamma_dot| dbar / sqrt(P / rho_p)``, ``P = phi rho_p g cos(theta) depth`` the lithostatic
    pressure (Pa) with phi :data:`PRESSURE_SOLID_FRACTION`. Units: 1/s, m, kg/m^3, m, rad; I dimensionless."""
    with np.errstate(invalid="ignore", divide="ignore"):
        pressure = PRESSURE_SOLID_FRACTION * np.asarray(rho_p) * GRAVITY * math.cos(angle) * np.asarray(depth)
        return np.asarray(np.abs(shear_rate) * np.asarray(dbar) / np.sqrt(pressure / np.asarray(rho_p)))


def _table(heap: _Heap, v: dict[str, np.ndarray], plan: FramePlan, delta: np.ndarray, angle: float,
           t_lo: float, t_hi: float) -> "pd.DataFrame":
    """One row per bin that held particles, columns :data:`HEAP_TABLE_COLUMNS`."""
    import pandas as pd

    assert plan.k_along is not None and plan.k_normal is not None
    d_l, (rho_s, rho_l) = heap.scene.d_large, heap.rho
    centres = 0.5 * (plan.k_normal[1:] + plan.k_normal[:-1])
    rho_p = v["c_l"] * rho_l + (1.0 - v["c_l"]) * rho_s
    dbar = v["c_l"] * d_l + (1.0 - v["c_l"]) * heap.d_s
    inertial = _inertial_number(v["shear_rate"], dbar, rho_p, -centres[None, :], angle)
    measured = TABLE_COLUMNS[TABLE_COLUMNS.index("c_l"):]
    rows = []
    for a in range(plan.k_along.size - 1):
        for j in range(centres.size):
            if v["n_large"][a, j] + v["n_small"][a, j] == 0:
                continue
            rows.append({**heap.key, "t_lo": round(t_lo, 6), "t_hi": round(t_hi, 6),
                         "z_d_l": round(float(centres[j] / d_l), 9),
                         "n_blocks": int(v["n_blocks"][a, j]), "n_large": int(v["n_large"][a, j]),
                         "n_small": int(v["n_small"][a, j]), "solid_fraction": float(v["solid_fraction"][a, j]),
                         **{k: float(v[k][a, j]) for k in measured},
                         "x_lo_m": float(plan.k_along[a]), "x_hi_m": float(plan.k_along[a + 1]),
                         "inertial_number": float(inertial[a, j]), "u_m_s": float(v["u"][a, j]),
                         "delta_m": float(delta[a])})
    return pd.DataFrame(rows, columns=list(HEAP_TABLE_COLUMNS))


def measure_heap_run(
    rundir: str | Path,
    *,
    t_start: float | None = None,
    t_end: float | None = None,
    block: float | None = None,
    along_bins: int = 4,
    normal_bins: int = 10,
    threshold_factor: float = DEFAULT_THRESHOLD_FACTOR,
) -> "pd.DataFrame":
    """Per-bin ``c_l``, shear rate and ``w_l`` in the flowing layer of one heap run.

    Parameters
    ----------
    rundir : str or Path
        A finished heap run directory (scene.json, run.json, post/dump.*). Its
        ``case.json``, when present, names the case.
    t_start : float, optional
        Frames before this simulated time are left out, s. Default: the steady start the
        deposit analysis detects (metrics.json ``selection.t_start_s`` when the run has
        been analysed, else :func:`granmix.measure.deposit.analyse_run` with its defaults),
        and then, as there, the frames after it (the frame at it ends the transient).
    t_end : float, optional
        Frames after this simulated time are left out, s. Default: the last frame.
    block : float, optional
        Length of the time blocks, s, from ``t_start`` (the last block also takes the frames
        up to ``t_end``). Default: the frames of the range split into :data:`DEFAULT_BLOCKS`
        consecutive groups of (nearly) equal count, like the deposit analysis' blocks.
    along_bins : int
        Bins along the surface over the heap length ``[0, L]`` (by the streamwise position
        of a particle's foot on the fitted surface line), at least 1.
    normal_bins : int
        Bins normal to the surface, one large diameter each from the surface down, at least 2.
    threshold_factor : float
        ``f`` of the speed threshold ``v_th = f sqrt(g d_s)`` (m/s) that separates flowing
        from slow particles for ``delta_m``, > 0.

    Returns
    -------
    pandas.DataFrame
        One row per (along bin, normal bin) that held particles in the range, columns
        :data:`HEAP_TABLE_COLUMNS` (the module docstring says what each is and its unit).

    Raises
    ------
    AnalysisError
        When the directory is not a finished heap run, a parameter is out of range, or the
        time range holds fewer than :data:`MIN_BLOCKS` time blocks with frames; the message
        names the run, the field and the allowed range.

    Notes
    -----
    Frames whose free surface could not be fitted give no kinematics and are left out of
    the blocks; they still count for ``delta_m``, as in ``granmix analyse``.
    """
    run_dir = Path(rundir)
    _check_parameters(run_dir, t_start, t_end, block, along_bins, normal_bins, threshold_factor)
    heap = _load_heap(run_dir)
    plan, tracks = _frame_pass(run_dir, heap.scene, along_bins, normal_bins, threshold_factor)
    t_lo, t_hi, inside, groups, angle = _steady_range(run_dir, tracks, t_start, t_end, block)
    stats = tracks.stats
    in_range = [stats[i] for i in inside]
    assert plan.k_along is not None and plan.k_normal is not None
    bin_volume = (np.diff(plan.k_along)[:, None] / math.cos(angle) * np.diff(plan.k_normal)[None, :] * heap.gap)
    values = _block_values(stats, groups, plan, heap, bin_volume)
    delta = _layer_depth(in_range, plan, plan.k_along, angle)
    return _table(heap, values, plan, delta, angle, t_lo, t_hi)


def keep_previous_bins(table: "pd.DataFrame | None", path: str | Path) -> "pd.DataFrame":
    """``table`` with the bins of an earlier :func:`measure_heap_run` table it does not measure again.

    The heap calibration's runs take more than a session, and a session's run directories
    do not outlive it; the table of their bins does. An earlier table's rows are kept for
    every case ``table`` has no row of; a case measured again replaces them. The earlier
    rows come first, in their order. ``table`` may be ``None`` (nothing measured now).

    Raises
    ------
    ConfigError
        When the earlier table cannot be read, lacks a column of :data:`HEAP_TABLE_COLUMNS`,
        or holds a row whose ``role`` is not ``heap`` (a chute table).
    """
    from granmix.core.io import keep_previous_cases

    def heap_roles(old: "pd.DataFrame") -> None:
        roles = sorted(set(old["role"]) - {"heap"})
        if roles:
            raise ConfigError(f"{path}: role {roles[0]!r} in column role; allowed: 'heap' "
                              "(a chute table's bins do not join a heap calibration)")

    return keep_previous_cases(table, path, HEAP_TABLE_COLUMNS, what="earlier heap bins table",
                               writer="a table `granmix calibrate measure-heap` wrote", dtype={"role": str},
                               check=heap_roles)
