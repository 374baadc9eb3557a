"""Rendering, running and costing the study's runs.

:func:`write_run_dir` writes a run directory through the run-directory layer
(:func:`granmix.runs.rundir.write_run_directory`); a study-only or stopped run carries
its reason in the scene record's notes. :func:`simulate` runs it and records its wall
and CPU time in ``cost.json``. The cost of a part of a run is measured from its log:
:func:`particle_steps` sums the particle count over steps, and :func:`cost_share` is
the share of that work done by a given step (the duration axis costs each end time at
the reference run's time times that share).
"""

from __future__ import annotations

import math
import resource
from pathlib import Path
from typing import Any

from granmix.core.errors import AnalysisError, ConfigError
from granmix.studies.accuracy.study import COST, COST_SEGMENTS, RunSpec, Study

__all__ = ["write_run_dir", "apply_stop", "simulate", "particle_steps", "atoms_at", "cost_share"]


def _derived_and_notes(spec: RunSpec) -> tuple[dict[str, Any], dict[str, Any]]:
    """``derived`` of a run and the notes of its scene record (study-only, stop time)."""
    from granmix.scenes.heap import derive
    from granmix.scenes.limits import MIN_STEPS_PER_COLLISION

    derived = derive(spec.scene)
    notes: dict[str, Any] = {}
    if spec.study_only:
        notes["study_only"] = True
        notes["study_only_reason"] = (f"run.steps_per_collision = {spec.steps_per_collision} is below the validation "
                                      f"limit {MIN_STEPS_PER_COLLISION}; built by granmix.studies.accuracy to "
                                      f"measure its error")
    if spec.stop_time is not None:
        derived["steps_total"] = math.ceil(spec.stop_time / derived["dt"] - 1e-9)
        notes["stop_time_s"] = spec.stop_time
        notes["stop_reason"] = (f"a time-step run of the accuracy study, compared at {spec.stop_time:g} s: the scene "
                                f"(box, feed) of {spec.scene['run']['duration']:g} s, run up to {spec.stop_time:g} s")
    return derived, notes


def _write(spec: RunSpec, out: Path, derived: dict[str, Any], notes: dict[str, Any]) -> Path:
    from granmix.runs.rundir import write_run_directory
    from granmix.scenes import heap

    return write_run_directory(out, spec.scene, derived, scene_type="heap", files=heap.files(spec.scene, derived),
                               notes=notes)


def write_run_dir(spec: RunSpec, outdir: str | Path) -> Path:
    """Write a study run's directory (``docs/run-directory.md``); return it.

    The scene is written as resolved by :func:`~granmix.studies.accuracy.study.resolve_scene`,
    without re-validation: a study-only scene's record says ``"study_only": true`` with
    the reason, a stopped run's (``spec.stop_time``) its stop time and a ``steps_total``
    that ends there. A directory holding a different scene is refused; the same scene is
    rewritten in place.
    """
    derived, notes = _derived_and_notes(spec)
    return _write(spec, Path(outdir), derived, notes)


def apply_stop(spec: RunSpec, outdir: str | Path) -> bool:
    """Bring an unfinished run directory's step count in line with ``spec.stop_time``.

    A directory rendered for the full duration (same scene) is given the stopped run's
    ``steps_total``, so the next ``granmix run`` resumes from its newest restart file and
    ends at the stop time. A finished run is never changed. Returns True when the
    directory was changed.
    """
    from granmix.runs.rundir import is_finished, read_scene_doc

    out = Path(outdir)
    if spec.stop_time is None or is_finished(out):
        return False
    current = read_scene_doc(out)
    derived, notes = _derived_and_notes(spec)
    if current.get("derived", {}).get("steps_total") == derived["steps_total"]:
        return False
    if current["scene"] != spec.scene:
        raise ConfigError(f"{out}: the directory holds a different scene; remove it to rerun")
    _write(spec, out, derived, notes)
    return True


def simulate(study: Study, run: str, *, root: str | Path = "results", ranks: int | None = None,
             mpi: str | None = None, liggghts: str = "liggghts", progress: bool = False) -> dict[str, Any]:
    """Render (if needed) and run one study run; write ``cost.json`` beside the run record.

    ``liggghts`` is the engine executable (:func:`granmix.runs.runner.run`).

    ``cost.json`` holds the run's wall time (s), ranks and the CPU time (user + system,
    s) of the engine processes, from the resource usage of the launcher's children; a
    run found finished is not timed again. An interrupted segment's CPU time is kept in
    ``cost-segments.json`` and added when the run finishes.
    """
    from granmix.core.io import read_json, write_json_atomic
    from granmix.runs.rundir import has_scene_doc, is_finished
    from granmix.runs.runner import run as run_engine

    spec = study.run(run)
    out = study.run_dir(run, root)
    if not has_scene_doc(out):
        write_run_dir(spec, out)
    apply_stop(spec, out)
    finished = is_finished(out)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)

    def used() -> float:
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)

    earlier_path = out / COST_SEGMENTS
    earlier = read_json(earlier_path) if earlier_path.exists() else []
    try:
        info = run_engine(out, ranks=ranks or study.run_ranks(run), mpi=mpi or study.mpi, liggghts=liggghts,
                          progress=progress)
    except BaseException:
        # An interrupted segment's CPU time is kept for the run that resumes it.
        earlier.append({"cpu_s": used(), "source": "interrupted segment (launcher's children)"})
        write_json_atomic(earlier_path, earlier)
        raise
    if not finished or not (out / COST).exists():
        cpu = used() + sum(float(e["cpu_s"]) for e in earlier)
        cost = {"wall_s": info["wall_time_s"], "ranks": info["ranks"],
                "cpu_s": cpu if not finished and cpu > 0 else None,
                "cpu_rule": "user + system time of the launcher's child processes, over every segment",
                "segments_before": earlier}
        write_json_atomic(out / COST, cost)
    return info


# ----------------------------------------------------------------------------- cost from the log


def _thermo(run_dir: str | Path) -> dict[int, int]:
    """Step -> particle count of the log's thermo lines (a resumed segment's repeats kept once)."""
    from granmix.runs.runner import LogMonitor, read_log_lines

    mon = LogMonitor(0)
    for line in read_log_lines(run_dir):
        mon.feed(line)
    return dict(mon.thermo)


def particle_steps(run_dir: str | Path) -> tuple[Any, Any]:
    """Cumulative particle-steps of a run at each thermo line.

    Returns
    -------
    steps, work : (M,) ndarray
        Time step of each thermo line and the particle-steps done up to it (trapezoidal
        sum of the particle count over steps).
    """
    import numpy as np

    pairs = _thermo(run_dir)
    if not pairs:
        raise AnalysisError(f"{run_dir}: log.liggghts has no thermo lines")
    steps = np.array(sorted(pairs), dtype=float)
    atoms = np.array([pairs[s] for s in sorted(pairs)], dtype=float)
    steps = np.concatenate([[0.0], steps]) if steps[0] > 0 else steps
    atoms = np.concatenate([[0.0], atoms]) if atoms.size < steps.size else atoms
    work = np.concatenate([[0.0], np.cumsum(0.5 * (atoms[1:] + atoms[:-1]) * np.diff(steps))])
    return steps, work


def atoms_at(run_dir: str | Path, steps: Any) -> Any:
    """Particle count at each of ``steps`` (interpolated between the log's thermo lines)."""
    import numpy as np

    pairs = _thermo(run_dir)
    known = np.array(sorted(pairs), dtype=float)
    return np.interp(steps, known, [pairs[int(k)] for k in known])


def cost_share(steps: Any, work: Any, step: float) -> float:
    """Share of a run's particle-steps done by ``step`` (0 to 1).

    >>> import numpy as np
    >>> round(cost_share(np.array([0., 10., 20.]), np.array([0., 10., 40.]), 10), 3)
    0.25
    """
    import numpy as np

    total = float(work[-1])
    return float(np.interp(step, steps, work) / total) if total > 0 else float("nan")
