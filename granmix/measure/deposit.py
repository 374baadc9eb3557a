"""Deposit analysis of a bounded-heap run: profile, centroid offset and its uncertainty.

Physics brief §5.  :func:`analyse_run` runs the steps, each in its module:

1. **Flowing layer** (:mod:`granmix.measure.surface`: ``free_surface``,
   ``flowing_layer_bottom``).  A particle is *flowing* when its in-plane speed
   ``sqrt(vx^2 + vz^2)`` is at least ``v_th = f * sqrt(g d_s)`` (default ``f = 0.1``;
   ``d_s`` the small diameter), else *slow*.  In each streamwise bin, the free surface
   is the top of the dense column (the equivalent solid height where the volume per
   slice falls below half its bulk value) and the bottom of the flowing layer the 5th
   percentile of the heights of the flowing particles below the surface (at least
   three needed).  ``delta`` is their difference, converted to a depth normal to the
   surface with the fitted surface angle.  The frames are read once, shared among MPI
   ranks (:mod:`granmix.measure.heap_input`).
2. **Deposition time** (:func:`granmix.measure.centroid.deposition_steps`).  Particles
   are followed by id across frames; a particle's deposition step is the first dump
   from which it is slow in every later dump.
3. **Deposit** (:func:`granmix.measure.centroid.deposit_profile`).  Deposited particles
   are those slow since their deposition step and below the flowing layer in the last
   frame.  ``P`` streamwise bins over ``[0, L]``; in each, the depth-averaged *volume*
   concentration of large particles ``c_l,p = V_l,p / V_p``.
4. **Centroid** (:func:`granmix.measure.centroid.centroid_offset`):
   ``xbar_l = sum_p(x_p c_l,p) / (L sum_p c_l,p)`` and the offset ``xbar_l - 0.5``.
5. **Time windows and uncertainty** (:mod:`granmix.measure.heap_metrics`).  The frames
   are split into windows of deposition time; a window is *steady* when the centroid
   of all the volume it deposited lies within ``STEADY_TOL`` of ``L/2`` (a rising heap
   deposits evenly along its length; the start-up transient builds from the end wall).
   The deposit from the first window after which every window is steady onward is
   used, unless the caller fixes the time range.  The uncertainty of ``xbar_l`` is the
   jackknife over blocks of deposit laid down in successive time windows
   (see docs/analysis.md).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from granmix.core.constants import GRAVITY
from granmix.core.errors import AnalysisError
from granmix.measure.centroid import Profile
from granmix.measure.dumps import DumpSequence, check_dump_sequence, dump_files
from granmix.measure.retired import read_retired
from granmix.measure.heap_input import FramePlan, load_scene, track_frames
from granmix.measure.heap_metrics import STEADY_TOL, Request, finish
from granmix.measure.kinematics import Kinematics
from granmix.measure.parallel import Communicator
from granmix.measure.surface import bin_edges

__all__ = ["THRESHOLD_FACTOR", "analyse_run", "analyse_variants", "RunAnalysis"]

#: Default threshold factor f in v_th = f * sqrt(g d_s).
THRESHOLD_FACTOR: float = 0.1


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
    kinematics: Kinematics | None = None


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
    comm: Communicator | None = None,
    allow_missing_frames: bool = False,
    steady_tol: float = STEADY_TOL,
    x_start: float = 0.0,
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
    allow_missing_frames : bool
        Measure a dump sequence with missing or empty frames
        (:func:`granmix.measure.dumps.check_dump_sequence`) instead of refusing it; the
        metrics then list them under ``frames.missing``.
    steady_tol : float
        A time window is steady when its deposit centroid lies within this of the middle
        of the measured length (fraction of it; default :data:`STEADY_TOL`).
    x_start : float
        Measure the deposit from the first bin edge at or past this streamwise position
        (m), e.g. past the feed zone; ``xbar_l`` is then normalised on the rest of the
        heap. Default 0: the whole heap.

    Returns
    -------
    RunAnalysis on rank 0, None on the other ranks.

    Raises
    ------
    DumpSequenceError
        When a frame the run must have dumped is missing or empty, or frames are out of
        order (naming the files), unless ``allow_missing_frames`` accepts the first two.
    """
    out = analyse_variants(
        run_dir, [{"t_start": t_start, "t_end": t_end, "steady_tol": steady_tol, "x_start": x_start}],
        bins=bins, threshold=threshold, threshold_factor=threshold_factor, blocks=blocks, kinematics=kinematics,
        kinematics_along_bins=kinematics_along_bins, kinematics_normal_bins=kinematics_normal_bins,
        require_finished=require_finished, dumps=dumps, comm=comm, allow_missing_frames=allow_missing_frames)
    return None if out is None else out[0]


def analyse_variants(
    run_dir: str | os.PathLike[str],
    variants: Sequence[dict[str, Any]],
    bins: int = 20,
    threshold: float | None = None,
    threshold_factor: float = THRESHOLD_FACTOR,
    blocks: int = 8,
    kinematics: bool = False,
    kinematics_along_bins: int = 4,
    kinematics_normal_bins: int = 10,
    require_finished: bool = True,
    dumps: Sequence[str | os.PathLike[str]] | None = None,
    comm: Communicator | None = None,
    allow_missing_frames: bool = False,
) -> list[RunAnalysis] | None:
    """Measure one run's deposit under several analysis conventions, reading its frames once.

    Parameters
    ----------
    run_dir : path
        The run directory.
    variants : sequence of dict
        Each the conventions of one measurement, any of ``t_start``, ``t_end`` (s),
        ``steady_tol`` and ``x_start`` (m), as in :func:`analyse_run` (absent: its default),
        ``t_delay`` (s): start that much after the detected steady start, and
        ``t_delay_fraction``: likewise, a fraction of the steady span.
    bins, threshold, threshold_factor, blocks, kinematics, kinematics_along_bins, \
kinematics_normal_bins, require_finished, dumps, comm, allow_missing_frames
        As in :func:`analyse_run`, shared by all variants.

    Returns
    -------
    list of RunAnalysis (one per variant, in order) on rank 0, None on the other ranks.
    """
    wall0 = time.perf_counter()
    comm = comm or Communicator(None)
    run_dir = Path(run_dir)
    scene = load_scene(run_dir)
    if bins < 2:
        raise AnalysisError(f"bins must be >= 2, got {bins}")
    for v in variants:
        _check_variant(v, scene.heap_length, bins)
    run_info = _run_record(run_dir, require_finished)
    given = [Path(p) for p in dumps] if dumps is not None else dump_files(run_dir)
    if not given:
        raise AnalysisError(f"{run_dir}: no dump files post/dump.<step>.liggghts[.gz]")
    expect = _expected_frames(run_dir, run_info, explicit=dumps is not None)
    files = _readable(run_dir, given, expect)
    if blocks < 1:
        raise AnalysisError(f"blocks must be >= 1, got {blocks}")
    v_th = threshold if threshold is not None else threshold_factor * math.sqrt(GRAVITY * scene.d_small)
    if not v_th > 0:
        raise AnalysisError(f"the speed threshold must be > 0 m/s, got {v_th}")
    # A run that retired its buried deposit: the retired particles go back into the frames.
    plan = FramePlan.build(scene, bin_edges(scene.heap_length, bins), v_th,
                           (kinematics_along_bins, kinematics_normal_bins) if kinematics else None,
                           retired=read_retired(run_dir))
    tracks = track_frames(run_dir, files, plan, scene.dt, comm)
    if tracks is None:
        return None
    rule = f"{threshold_factor} * sqrt(g d_s)" if threshold is None else "given"
    sequence = _accepted(run_dir, check_dump_sequence(given, frame_steps=tracks.steps.tolist(), **expect),
                         allow_missing_frames)
    results = []
    for v in variants:
        request = Request(blocks=blocks, t_start=v.get("t_start"), t_end=v.get("t_end"), threshold_rule=rule,
                          started=wall0, steady_tol=v.get("steady_tol", STEADY_TOL), x_start=v.get("x_start", 0.0),
                          t_delay=v.get("t_delay", 0.0), t_delay_fraction=v.get("t_delay_fraction", 0.0))
        metrics, profile, kin = finish(run_dir, scene, plan, tracks, request, run_info)
        metrics["frames"]["missing"] = _missing_entries(sequence, run_dir)
        results.append(RunAnalysis(metrics=metrics, profile=profile, kinematics=kin))
    return results


def _check_variant(v: dict[str, Any], length: float, bins: int) -> None:
    """Refuse an analysis convention that cannot be measured, before any frame is read."""
    allowed = {"t_start", "t_end", "steady_tol", "x_start", "t_delay", "t_delay_fraction"}
    unknown = sorted(set(v) - allowed)
    if unknown:
        raise AnalysisError(f"unknown analysis convention(s) {unknown}; allowed: {sorted(allowed)}")
    t0, t1 = v.get("t_start"), v.get("t_end")
    if t0 is not None and t1 is not None and not t1 > t0:
        raise AnalysisError(f"t_end ({t1} s) must be after t_start ({t0} s)")
    delay, frac = v.get("t_delay", 0.0), v.get("t_delay_fraction", 0.0)
    if not 0.0 <= frac < 1.0:
        raise AnalysisError(f"t_delay_fraction = {frac}: allowed 0 <= t_delay_fraction < 1")
    if delay < 0.0 or ((delay > 0.0 or frac > 0.0) and (t0 is not None or t1 is not None)):
        raise AnalysisError(f"t_delay = {delay} s: allowed >= 0 s, and a delay only with the transient detected "
                            f"(no t_start or t_end)")
    tol = v.get("steady_tol", STEADY_TOL)
    if not 0.0 < tol <= 0.5:
        raise AnalysisError(f"steady_tol = {tol}: allowed 0 < steady_tol <= 0.5 (a fraction of the heap length)")
    x0 = v.get("x_start", 0.0)
    last = length * (bins - 2) / bins
    if not 0.0 <= x0 <= last * (1 + 1e-9):
        raise AnalysisError(f"x_start = {x0} m: allowed 0 <= x_start <= {last:.6g} m (at least 2 of the "
                            f"{bins} streamwise bins of the {length:.6g} m heap must remain)")


#: Problems of a dump sequence that ``allow_missing_frames`` accepts.
_ACCEPTABLE = frozenset({"missing", "empty"})


def _expected_frames(run_dir: Path, run_info: dict[str, Any], explicit: bool) -> dict[str, Any]:
    """The keywords of :func:`check_dump_sequence` for this run: interval, last step, whether it is unfinished."""
    from granmix.runs.rundir import dump_schedule

    every, total = dump_schedule(run_dir)
    last = None
    if run_info and not explicit:
        steps = run_info.get("steps")
        last = int(steps) if isinstance(steps, (int, float)) and steps > 0 else (total or None)
    if every <= 0:
        basis = "no dump interval in scene.json, so no frame can be missed"
    else:
        since = "from the first frame given" if explicit else "from step 0"
        until = (f"up to step {last} (run.json)" if last is not None
                 else "up to the last frame given" if explicit else "up to the last frame (the run is unfinished)")
        basis = f"a frame every {every} steps (scene.json derived.dump_every) {since} {until}"
    return {"dump_every": every, "last_step": last, "first_step": None if explicit else 0,
            "unfinished": not run_info, "basis": basis}


def _readable(run_dir: Path, given: list[Path], expect: dict[str, Any]) -> list[Path]:
    """The dump files to read: those that exist and are not empty.

    The others are reported with the gaps, once the frames' steps are known (a file may
    hold several frames); refused here only when no file is left to read.
    """
    files = list(check_dump_sequence(given, **{**expect, "dump_every": 0}).files)
    if not files:
        _accepted(run_dir, check_dump_sequence(given, **expect), allow_missing_frames=False)
    return files


def _accepted(run_dir: Path, sequence: DumpSequence, allow_missing_frames: bool) -> DumpSequence:
    """``sequence`` if it is whole, or its only problems are missing/empty frames and those are allowed."""
    kinds = {p["problem"] for p in sequence.problems}
    if sequence.ok or (allow_missing_frames and kinds <= _ACCEPTABLE):
        return sequence
    if kinds <= _ACCEPTABLE:
        hint = ("; pass --allow-missing-frames (allow_missing_frames=True) to measure the frames present anyway, "
                "metrics.json then lists the others under frames.missing")
    else:
        hint = "; frames out of order and dump files that do not exist are refused whatever the options"
    raise sequence.error(str(run_dir), hint)


def _missing_entries(sequence: DumpSequence, run_dir: Path) -> list[dict[str, Any]]:
    """``frames.missing`` of metrics.json: step, file (relative to the run directory when inside it), problem."""
    out = []
    for p in sequence.problems:
        try:
            name = str(Path(p["file"]).relative_to(run_dir))
        except ValueError:
            name = p["file"]
        out.append({"step": p["step"], "file": name, "problem": p["problem"]})
    return out


def _run_record(run_dir: Path, require_finished: bool) -> dict[str, Any]:
    """``run.json`` of a finished run; ``{}`` for an unfinished one, if allowed."""
    from granmix.runs.rundir import is_finished, read_run_record

    run_info: dict[str, Any] = read_run_record(run_dir) if is_finished(run_dir) else {}
    if not run_info and require_finished:
        raise AnalysisError(f"{run_dir}: no run.json, so the run has not finished "
                            f"(docs/run-directory.md); pass --allow-unfinished to analyse it anyway")
    return run_info
