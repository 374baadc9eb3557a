"""Measuring the study's runs and tabulating their records.

:func:`measure_run` analyses a finished run with the deposit analysis
(:func:`granmix.measure.deposit.analyse_run`) -- the whole run, and for a reference
run its dumps up to each end time of the duration axis -- and writes the run's
``accuracy.json`` record. :func:`collect` turns the records into the study's table,
one row per (axis, point, setting), with the deviation from each axis' reference
(:func:`granmix.studies.accuracy.choose.axis_table`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from granmix.core.errors import AnalysisError
from granmix.studies.accuracy.choose import axis_table
from granmix.studies.accuracy.runs import atoms_at, cost_share, particle_steps
from granmix.studies.accuracy.study import AXES, COST, RECORD, RunSpec, Study

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["bed_speed", "measure_run", "collect", "read_records"]


def bed_speed(dump: str | Path) -> float:
    """Median in-plane speed (m/s) of the lower half of the particles in one dump frame.

    A deposited bed is at rest (well below the analysis' flowing threshold
    ``0.1 sqrt(g d_s)``); a bed that keeps moving has no deposit to measure.
    """
    import numpy as np

    from granmix.measure.dumps import read_frames

    for frame in read_frames([dump]):
        z = frame["z"]
        if z.size == 0:
            return float("nan")
        low = z <= np.median(z)
        return float(np.median(np.hypot(frame["vx"], frame["vz"])[low]))
    return float("nan")  # pragma: no cover - read_frames yields at least one frame or raises


def _row_from_metrics(m: Mapping[str, Any]) -> dict[str, Any]:
    sel = m.get("selection", {})
    return {"xbar_l": m["xbar_l"], "offset": m["offset"], "uncertainty": m["xbar_l_se"],
            "class": m["class"], "t_start_s": sel.get("t_start_s"), "steady": sel.get("steady", True),
            "deposited_particles": m["deposit"]["n_particles"],
            "xbar_l_whole_deposit": m.get("xbar_l_whole_deposit")}


def _step(dump: Path) -> int:
    """The step of a dump file ``dump.<step>.liggghts[.gz]``."""
    return int(dump.name.split(".")[1])


@dataclass(frozen=True)
class _Run:
    """What every row of one run is measured from.

    ``steps``/``work`` are the run's particle-steps up to its ``steps_total``
    (:func:`~granmix.studies.accuracy.runs.particle_steps`), ``wall`` and ``cpu`` its
    times over that range (s), ``files`` its dumps up to ``steps_total``, ``base`` the
    fields every row of the run carries.
    """

    out: Path
    dt: float
    steps: Any
    work: Any
    wall: float
    cpu: float | None
    finished: bool
    files: list[Path]
    blocks: int
    base: dict[str, Any]

    def costed(self, end_step: int) -> dict[str, Any]:
        """The base fields and the cost of the run up to ``end_step``."""
        share = cost_share(self.steps, self.work, end_step)
        return {**self.base, "duration_s": end_step * self.dt, "wall_s": self.wall * share,
                "cpu_s": self.cpu * share if self.cpu is not None else None,
                "particle_steps": float(self.work[-1]) * share}

    def analyse(self, dumps: Sequence[Path], t_start: float | None = None) -> Any:
        """The deposit analysis of these dumps."""
        from granmix.measure.deposit import analyse_run

        res = analyse_run(self.out, blocks=self.blocks, dumps=dumps, require_finished=self.finished,
                          t_start=t_start)
        assert res is not None
        return res


def _run_info(out: Path, dt: float, steps: Any, work: Any, allow_unfinished: bool) -> dict[str, Any]:
    """The run record of a finished run; for an unfinished one (``allow_unfinished``) the
    same fields from its segments, its wall time cut at its last dump."""
    import numpy as np

    from granmix.measure.dumps import dump_files
    from granmix.runs.rundir import is_finished, read_run_record, read_segments

    if is_finished(out):
        return read_run_record(out)
    segs = read_segments(out) if allow_unfinished else []
    if not segs:
        raise AnalysisError(f"{out}: no run.json, so the run has not finished; measure it with allow_unfinished")
    last = [_step(f) for f in dump_files(out)]
    info = {"wall_time_s": sum(float(g["wall_s"]) for g in segs), "ranks": segs[-1]["ranks"],
            "simulated_time_s": max(last) * dt if last else 0.0,
            "particles": int(np.interp(max(last), steps, atoms_at(out, steps)))}
    # The cost of an unfinished run stops at its last dump.
    info["wall_time_s"] *= cost_share(steps, work, max(last)) if steps[-1] > 0 else 1.0
    return info


def _prepare(spec: RunSpec, out: Path, blocks: int, allow_unfinished: bool) -> tuple[_Run, dict[str, Any]]:
    """The run's measured cost and dumps up to its ``steps_total``, and its record."""
    from granmix.core.io import read_json
    from granmix.measure.dumps import dump_files
    from granmix.runs.rundir import is_finished, read_scene_doc

    derived = read_scene_doc(out)["derived"]
    dt = float(derived["dt"])
    steps, work = particle_steps(out)
    # A stopped run (spec.stop_time) may have logged, dumped and spent time past its end
    # in the segment that was stopped; only what lies up to steps_total counts.
    last_step = int(derived["steps_total"])
    full_work = float(work[-1])
    keep = steps <= last_step
    steps, work = steps[keep], work[keep]
    over = full_work / float(work[-1]) if float(work[-1]) > 0 else 1.0
    info = _run_info(out, dt, steps, work, allow_unfinished)
    cost = read_json(out / COST) if (out / COST).exists() else {}
    cpu = cost.get("cpu_s")
    finished = is_finished(out)
    sc = spec.scene
    base = {"run": spec.id, "point": spec.point, "heap": spec.heap, "N": spec.steps_per_collision,
            "study_only": spec.study_only, "R_d": sc["species"]["R_d"], "R_rho": sc["species"]["R_rho"],
            "c_l": sc["feed"]["c_l"], "width_m": sc["geometry"]["width"], "gap_m": sc["geometry"]["gap"],
            "ranks": int(info["ranks"]), "finished": finished}
    run = _Run(out=out, dt=dt, steps=steps, work=work, wall=float(info["wall_time_s"]) / over,
               cpu=cpu / over if cpu is not None else None, finished=finished,
               files=[f for f in dump_files(out) if _step(f) <= last_step], blocks=blocks, base=base)
    return run, info


def _duration_rows(study: Study, run: _Run) -> list[dict[str, Any]]:
    """The reference run measured with its dumps up to each end time, costed by its share of the work."""
    dt, fsteps = run.dt, [_step(f) for f in run.files]
    rows = []
    for t in study.end_times:
        use = [f for f, s in zip(run.files, fsteps) if s * dt <= t + 0.5 * dt]
        if len(use) < 2 or t > max(fsteps) * dt + 0.5 * dt:
            continue
        end_step = max(s for s in fsteps if s * dt <= t + 0.5 * dt)
        row = {**run.costed(end_step), "particles": None}
        try:
            t0 = study.duration_t_start
            res = run.analyse(use, t_start=t0 if t0 is not None and t0 < end_step * dt else None)
            row.update(_row_from_metrics(res.metrics))
            row["particles"] = res.metrics["frames"]["particles_last"]
        except AnalysisError as err:
            row.update({"xbar_l": None, "offset": None, "uncertainty": None, "class": "undetermined",
                        "error": str(err)})
        rows.append(row)
    return rows


def _timestep_row(t_cmp: float, run: _Run) -> dict[str, Any]:
    """A time-step run measured with its dumps up to the comparison time ``t_cmp`` (s)."""
    use = [f for f in run.files if _step(f) * run.dt <= t_cmp + 0.5 * run.dt]
    end_step = max(_step(f) for f in use)
    res = run.analyse(use)
    return {**run.costed(end_step), "particles": res.metrics["frames"]["particles_last"],
            **_row_from_metrics(res.metrics)}


def measure_run(study: Study, run: str, *, root: str | Path = "results", blocks: int = 8,
                allow_unfinished: bool = False) -> dict[str, Any]:
    """Measure one finished study run; write ``RUN_DIR/accuracy.json`` and the run's measurement.

    The whole run is analysed as ``granmix analyse`` would (start-up transient detected
    and excluded) and its profile, kinematics and metrics written
    (:func:`granmix.measure.outputs.write_outputs`). A reference run is also analysed
    with its dumps up to each of the study's end times -- the deposit a run of that
    duration would have left -- measured the same way, or from the study's
    ``duration.t_start`` when it sets one (an end time not after it is measured the
    same way as without it), and each end time is costed at the reference run's wall
    and CPU time times its share of particle-steps
    (:func:`~granmix.studies.accuracy.runs.cost_share`).

    With ``allow_unfinished`` a run stopped before its end (no run record) is measured
    as far as its dumps go, its wall time taken from its segments; its record says
    ``"finished": false``.
    """
    from granmix.core.io import write_json_atomic
    from granmix.measure.outputs import write_outputs

    spec = study.run(run)
    measured, info = _prepare(spec, study.run_dir(run, root), blocks, allow_unfinished)
    full = measured.analyse(measured.files)
    write_outputs(measured.out, full)
    whole = {**measured.base, "duration_s": float(info["simulated_time_s"]), "wall_s": measured.wall,
             "cpu_s": measured.cpu, "particles": int(info["particles"]), "particle_steps": float(measured.work[-1]),
             "bed_speed_m_s": bed_speed(measured.files[-1]), **_row_from_metrics(full.metrics)}
    rows = _duration_rows(study, measured) if "duration" in spec.axes and spec.point in study.duration_points else []
    record: dict[str, Any] = {"run": whole, "duration": rows}
    t_cmp = study.timestep_end_time
    if t_cmp is not None and "timestep" in spec.axes and spec.point in study.timestep_points:
        record["timestep"] = _timestep_row(t_cmp, measured)
    write_json_atomic(measured.out / RECORD, record, clean=True)
    return record


# ----------------------------------------------------------------------------- the table


def read_records(study: Study, root: str | Path = "results") -> dict[str, dict[str, Any]]:
    """Run id -> ``accuracy.json`` record, for the runs that have one."""
    from granmix.core.io import read_json

    out = {}
    for r in study.runs:
        path = study.run_dir(r.id, root) / RECORD
        if path.exists():
            out[r.id] = read_json(path)
    return out


def collect(study: Study, records: Mapping[str, Mapping[str, Any]]) -> "pd.DataFrame":
    """One row per (axis, point, setting) from the runs' ``accuracy.json`` records.

    Parameters
    ----------
    records : mapping
        Run id -> the record :func:`measure_run` wrote. Runs without a record are left
        out of the table (and so out of the defaults).

    Returns
    -------
    DataFrame
        Columns ``axis, point, setting`` (the axis' value: duration s, N or heap name),
        ``run, heap, N, R_d, R_rho, c_l, width_m, duration_s, xbar_l, offset,
        uncertainty, class, wall_s, cpu_s, ranks, particles, particle_steps``, and per
        axis ``reference_offset, deviation, resolves``.
    """
    import pandas as pd

    rows: list[dict[str, Any]] = []
    for spec in study.runs:
        rec = records.get(spec.id)
        if rec is None:
            continue
        whole = dict(rec["run"])
        if spec.point in study.duration_points and "duration" in spec.axes:
            for r in rec.get("duration", []):
                rows.append({"axis": "duration", "setting": r["duration_s"], **r})
        if spec.point in study.timestep_points and "timestep" in spec.axes:
            rows.append({"axis": "timestep", "setting": spec.steps_per_collision, **rec.get("timestep", whole)})
        if spec.point in study.scale_points and "scale" in spec.axes:
            rows.append({"axis": "scale", "setting": spec.heap, **whole})
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    order = {h: i for i, h in enumerate(study.heaps)}
    df["rank"] = [order[s] if a == "scale" else float(s) for a, s in zip(df["axis"], df["setting"])]
    frames = [axis_table(df[df["axis"] == a], band=study.band, sigmas=study.sigmas) for a in AXES
              if (df["axis"] == a).any()]
    out = pd.concat(frames, ignore_index=True)
    return out.drop(columns=["rank"])
