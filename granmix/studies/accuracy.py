"""Error against run time: what a DEM answer for ``xbar_l - 0.5`` costs and how far to trust it.

Physics brief §8. A study (``workflow/schemas/accuracy.schema.yaml``, described in
``docs/accuracy.md``) names a few representative points and three axes, each changing
one setting of a point's *reference run* (the study's overrides plus its first heap):

- **duration** -- the reference run measured with its dumps up to each end time, as if
  it had stopped there (:func:`measure_run`); the cost of the shortened run is the
  reference run's cost times the share of its particle-steps done by then
  (:func:`particle_steps`);
- **timestep** -- the point rerun at each ``N = t_c / dt``;
- **scale** -- the point rerun in each heap, smallest first.

Each row of the table (:func:`collect`) carries the offset, its uncertainty, the wall
time, the CPU time and the core count. On each axis the *reference row* is the most
expensive setting (longest duration, finest step, largest heap), and a setting
*resolves the band* when, for every point of the axis,

    |offset - reference offset| + sigmas * uncertainty <= band        (band = 0.015)

(:func:`resolves`): a true offset at the band's edge is then told from the band at
``sigmas`` standard errors. :func:`choose_defaults` picks the cheapest setting that does
on each axis, and :func:`scaling_bias` states how far the smallest heap's offset lies
from the largest heap's.

Time steps coarser than the scene validation limit
(:data:`granmix.scenes.layering.MIN_STEPS_PER_COLLISION`) are run here, and only here, through
:func:`resolve_scene` -- a **study-only path** that applies every scene check except
the step limit. It exists to measure what that limit costs in accuracy; ``granmix
render`` and the workflow's grids still refuse such scenes.
"""

from __future__ import annotations

import json
import math
import os
import resource
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from granmix.core.errors import AnalysisError, ConfigError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = [
    "AXES",
    "RunSpec",
    "Study",
    "load_study",
    "resolve_scene",
    "write_run_dir",
    "simulate",
    "particle_steps",
    "cost_share",
    "measure_run",
    "collect",
    "resolves",
    "axis_table",
    "choose_defaults",
    "scaling_bias",
    "duration_needed",
    "plot_axis",
    "report",
]

#: The study's axes, in table order.
AXES: tuple[str, ...] = ("duration", "timestep", "scale")
#: Record of one run's measurements, written into its run directory.
RECORD = "accuracy.json"
#: CPU and wall time of one run, written next to run.json.
COST = "cost.json"
#: CPU time of interrupted segments of a run, summed into cost.json when it finishes.
COST_SEGMENTS = "cost-segments.json"


# ----------------------------------------------------------------------------- the study


@dataclass(frozen=True)
class RunSpec:
    """One LIGGGHTS run of the study.

    Attributes
    ----------
    id : str
        Directory name, ``Rd<R_d>-Rrho<R_rho>-c<c_l>-N<N>-W<width>``.
    point : str
        Name of the representative point.
    heap : str
        Name of the heap (the ``scale`` axis' entry).
    steps_per_collision : int
        ``N = t_c / dt``.
    axes : tuple of str
        Axes this run is a row of (the reference run is on all of them).
    overrides : dict
        Nested scene fields applied on top of the study's scene.
    scene : dict
        The resolved scene.
    study_only : bool
        True when ``N`` is below the scene validation limit (see :func:`resolve_scene`).
    stop_time : float or None
        A time-step run compared at ``timestep.end_time`` is run only up to it (s); its
        scene, and so its box and feed, stay those of the full duration.
    ranks : int or None
        MPI ranks of this run when its heap sets them; None uses the study's.
    """

    id: str
    point: str
    heap: str
    steps_per_collision: int
    axes: tuple[str, ...]
    overrides: dict[str, Any]
    scene: dict[str, Any]
    study_only: bool
    stop_time: float | None = None
    ranks: int | None = None


@dataclass(frozen=True)
class Study:
    """A loaded study: its settings and every run, resolved."""

    name: str
    source: str
    scene: str
    ranks: int
    mpi: str
    band: float
    sigmas: float
    points: dict[str, dict[str, Any]]
    end_times: tuple[float, ...]
    duration_t_start: float | None
    duration_points: tuple[str, ...]
    timestep_points: tuple[str, ...]
    timestep_values: tuple[int, ...]
    timestep_end_time: float | None
    scale_points: tuple[str, ...]
    heaps: tuple[str, ...]
    runs: tuple[RunSpec, ...]

    def run(self, run_id: str) -> RunSpec:
        """The run with this id; ConfigError naming the known ones otherwise."""
        for r in self.runs:
            if r.id == run_id:
                return r
        raise ConfigError(f"{self.source}: study {self.name} has no run {run_id!r}; "
                          f"its runs are {', '.join(r.id for r in self.runs)}")

    def run_ranks(self, run_id: str) -> int:
        """MPI ranks of the run with this id (its heap's, else the study's)."""
        return self.run(run_id).ranks or self.ranks

    def reference_run(self, point: str) -> RunSpec:
        """The point's reference run (study overrides, first heap, reference N)."""
        for r in self.runs:
            if r.point == point and r.heap == self.heaps[0] and r.steps_per_collision == self.reference_steps:
                return r
        raise ConfigError(f"{self.source}: point {point!r} has no reference run")  # pragma: no cover

    @property
    def reference_steps(self) -> int:
        """N of the reference runs."""
        return int(self.runs[0].scene["run"]["steps_per_collision"]) if self.runs else 0

    def run_dir(self, run_id: str, root: str | Path = "results") -> Path:
        """``<root>/<study>/runs/<id>``."""
        return Path(root) / self.name / "runs" / run_id

    def run_files(self, name: str, root: str | Path = "results") -> list[str]:
        """``<root>/<study>/runs/<id>/<name>`` for every run."""
        return [str(self.run_dir(r.id, root) / name) for r in self.runs]


def run_id(scene: Mapping[str, Any]) -> str:
    """Readable id of a study run from its resolved scene.

    >>> from granmix.scenes.layering import load_scene
    >>> run_id(load_scene("demo", {"species": {"R_rho": 2}}))
    'Rd1.5-Rrho2-c0.1-N20-W0.1'
    """
    sp, feed, run, geo = scene["species"], scene["feed"], scene["run"], scene["geometry"]
    return (f"Rd{float(sp['R_d']):g}-Rrho{float(sp['R_rho']):g}-c{float(feed['c_l']):g}"
            f"-N{int(run['steps_per_collision'])}-W{float(geo['width']):g}")


def resolve_scene(source: str | Path | Mapping[str, Any], overrides: Mapping[str, Any], *,
                  label: str) -> tuple[dict[str, Any], bool]:
    """Resolve a study run's scene; return ``(scene, study_only)``.

    A scene whose ``run.steps_per_collision`` is at or above
    :data:`granmix.scenes.layering.MIN_STEPS_PER_COLLISION` goes through
    :func:`granmix.scenes.layering.load_scene` like any user scene.

    **Study-only path.** Below that limit the scene is layered from the same public
    pieces (:func:`~granmix.scenes.layering.schema_defaults`, the preset, the overrides, merged by
    :func:`~granmix.scenes.layering.deep_merge`, each layer and the result checked by
    :func:`~granmix.scenes.layering.validate`), and :func:`~granmix.scenes.layering.check_scene` is run on
    a copy whose step count is raised to the limit, so every other cross-field check
    still applies and only the step limit is skipped. ``study_only`` is then True.
    """
    from granmix.scenes.limits import MIN_STEPS_PER_COLLISION, check_scene
    from granmix.scenes.layering import PRESETS, load_scene
    from granmix.core.schema import deep_merge, load_schema, read_yaml, schema_defaults, validate

    validate(overrides, "scene", source=f"{label} (overrides)")
    n = overrides.get("run", {}).get("steps_per_collision")
    if n is None or n >= MIN_STEPS_PER_COLLISION:
        try:
            return load_scene(source, overrides), False
        except ConfigError as err:
            raise ConfigError(f"{label}: {err}") from err
    # --- study-only path: N below the validation limit --------------------------------
    if isinstance(source, Mapping):
        user = dict(source)
    elif isinstance(source, str) and source in PRESETS:
        user = {"preset": source}
    else:
        user = read_yaml(Path(source))
    validate(user, "scene", source=label)
    layers = [schema_defaults(load_schema("scene"))]
    if "preset" in user:
        preset = read_yaml(Path(__file__).resolve().parent.parent / "data" / "scenes" / f"{user['preset']}.yaml")
        validate(preset, "scene", source=f"preset {user['preset']}")
        layers.append(preset)
    layers += [user, dict(overrides)]
    scene: dict[str, Any] = {}
    for layer in layers:
        scene = deep_merge(scene, layer)
    scene.pop("preset", None)
    validate(scene, "scene", source=label)
    probe = deep_merge(scene, {"run": {"steps_per_collision": MIN_STEPS_PER_COLLISION}})
    check_scene(probe, source=label)
    return scene, True


def _names(values: Sequence[str], points: Mapping[str, Any], where: str) -> tuple[str, ...]:
    for name in values:
        if name not in points:
            raise ConfigError(f"{where}: point {name!r} is not one of the study's points ({', '.join(points)})")
    return tuple(values)


def load_study(source: str | Path | Mapping[str, Any], *, label: str | None = None) -> Study:
    """Read and check a study; resolve every run.

    Parameters
    ----------
    source : str, Path or mapping
        A study YAML file (``workflow/config/accuracy.yaml``) or its parsed content.
    label : str, optional
        Name of the file for messages when ``source`` is a mapping.

    Raises
    ------
    ConfigError
        Naming the file and the field: an unknown key, a value out of range, an unknown
        point name, an end time beyond the reference duration, two runs with one id, or
        a run whose scene is invalid.
    """
    from granmix.grids.cases import nest
    from granmix.core.schema import deep_merge, read_yaml, validate

    if isinstance(source, Mapping):
        data, where = dict(source), label or "<study>"
    else:
        data, where = read_yaml(Path(source)), label or str(source)
    validate(data, "accuracy", source=where)
    scene_src = data.get("scene", "demo")
    base = data.get("overrides") or {}
    points = {k: dict(v) for k, v in data["points"].items()}
    dur = data["duration"]
    ts = data["timestep"]
    sc = data["scale"]
    d_points = _names(dur["points"], points, f"{where}: duration.points")
    t_points = _names(ts["points"], points, f"{where}: timestep.points")
    s_points = _names(sc["points"], points, f"{where}: scale.points")
    heaps = [(h["name"], h.get("overrides") or {}) for h in sc["heaps"]]
    if len({h for h, _ in heaps}) != len(heaps):
        raise ConfigError(f"{where}: scale.heaps: heap names must differ")
    heap_points: dict[str, tuple[str, ...]] = {}
    heap_ranks: dict[str, int | None] = {}
    for i, h in enumerate(sc["heaps"]):
        at = f"{where}: scale.heaps[{i}] ({h['name']})"
        chosen = _names(h["points"], points, f"{at}.points") if "points" in h else s_points
        outside = [p for p in chosen if p not in s_points]
        if outside:
            raise ConfigError(f"{at}.points: {outside} are not in scale.points {list(s_points)}")
        if i == 0 and set(chosen) != set(s_points):
            raise ConfigError(f"{at}.points: the first heap is every point's reference and must run all of "
                              f"scale.points {list(s_points)}; got {list(chosen)}")
        heap_points[h["name"]] = chosen
        heap_ranks[h["name"]] = int(h["ranks"]) if "ranks" in h else None

    specs: dict[str, RunSpec] = {}
    wanted: dict[tuple[str, str, int | None], set[str]] = {}
    for p in points:
        member = {"duration": p in d_points, "timestep": p in t_points, "scale": p in s_points}
        wanted.setdefault((p, heaps[0][0], None), set()).update(a for a, m in member.items() if m)
    for p in t_points:
        for n in ts["steps_per_collision"]:
            wanted.setdefault((p, heaps[0][0], int(n)), set()).add("timestep")
    for p in s_points:
        for h, _ in heaps:
            if p in heap_points[h]:
                wanted.setdefault((p, h, None), set()).add("scale")
    heap_over = dict(heaps)
    for (p, h, n), axes in wanted.items():
        over = deep_merge(deep_merge(base, heap_over[h]), nest(points[p]))
        if n is not None:
            over = deep_merge(over, {"run": {"steps_per_collision": n}})
        at = f"{where}: point {p}, heap {h}" + (f", N = {n}" if n is not None else "")
        scene, study_only = resolve_scene(scene_src, over, label=at)
        rid = run_id(scene)
        if rid in specs:
            old = specs[rid]
            if old.scene != scene:
                raise ConfigError(f"{at}: run id {rid} is taken by point {old.point}, heap {old.heap} with a "
                                  f"different scene; give the heaps different widths")
            specs[rid] = RunSpec(rid, old.point, old.heap, old.steps_per_collision,
                                 tuple(a for a in AXES if a in set(old.axes) | axes), old.overrides, old.scene,
                                 old.study_only, ranks=old.ranks)
            continue
        specs[rid] = RunSpec(rid, p, h, int(scene["run"]["steps_per_collision"]),
                             tuple(a for a in AXES if a in axes), over, scene, study_only,
                             ranks=heap_ranks[h])
    stop = ts.get("end_time")
    ref_n = {r.steps_per_collision for r in specs.values() if "duration" in r.axes or "scale" in r.axes}
    if stop is not None:
        for rid, r in specs.items():
            if r.axes == ("timestep",) and r.steps_per_collision not in ref_n:
                if float(stop) > float(r.scene["run"]["duration"]) + 1e-9:
                    raise ConfigError(f"{where}: timestep.end_time = {stop:g} s exceeds the duration "
                                      f"{r.scene['run']['duration']:g} s of run {rid}")
                specs[rid] = RunSpec(**{**r.__dict__, "stop_time": float(stop)})
    runs = tuple(specs.values())
    study = Study(
        name=data["study"], source=where, scene=str(scene_src), ranks=int(data.get("ranks", 1)),
        mpi=str(data.get("mpi", "mpiexec")), band=float(data.get("band", 0.015)),
        sigmas=float(data.get("sigmas", 2)), points=points,
        end_times=tuple(sorted(float(t) for t in dur["end_times"])),
        duration_t_start=None if dur.get("t_start") is None else float(dur["t_start"]), duration_points=d_points,
        timestep_points=t_points, timestep_values=tuple(sorted(int(n) for n in ts["steps_per_collision"])),
        timestep_end_time=None if ts.get("end_time") is None else float(ts["end_time"]),
        scale_points=s_points, heaps=tuple(h for h, _ in heaps), runs=runs,
    )
    ref_steps = study.reference_steps
    for r in runs:
        if r.heap == heaps[0][0] and "timestep" not in r.axes and r.steps_per_collision != ref_steps:
            raise ConfigError(f"{where}: overrides and points must share one reference N")  # pragma: no cover
    for p in d_points:
        t_ref = float(study.reference_run(p).scene["run"]["duration"])
        late = [t for t in study.end_times if t > t_ref + 1e-9]
        if late:
            raise ConfigError(f"{where}: duration.end_times {late} exceed the reference duration "
                              f"{t_ref:g} s of point {p}")
    return study


# ----------------------------------------------------------------------------- running


def write_run_dir(spec: RunSpec, outdir: str | Path) -> Path:
    """Write a study run's directory (``docs/run-directory.md``).

    Validated scenes go through :func:`granmix.scenes.heap.render`. A study-only scene
    (``spec.study_only``) is written from the same pieces without re-validation, and
    its ``scene.json`` carries ``"study_only": true`` with the reason.
    """
    from granmix.runs.rundir import render

    out = Path(outdir)
    if not spec.study_only and spec.stop_time is None:
        return render(spec.scene, out)
    import yaml

    from granmix.scenes.geometry import write_bottom_stl
    from granmix.scenes.heap import heap_geometry_from

    scene_yaml = yaml.safe_dump(spec.scene, sort_keys=False)
    if (out / "scene.yaml").exists() and (out / "scene.yaml").read_text() != scene_yaml:
        raise ConfigError(f"{out}: the directory already holds a different scene (scene.yaml)")
    out.mkdir(parents=True, exist_ok=True)
    derived, doc = _study_doc(spec)
    write_bottom_stl(heap_geometry_from(derived), out / "meshes" / "bottom.stl")
    for sub in ("post", "restart"):
        (out / sub).mkdir(exist_ok=True)
    _write_inputs(out, spec, derived, doc)
    (out / "scene.yaml.in_progress").write_text(scene_yaml)
    os.replace(out / "scene.yaml.in_progress", out / "scene.yaml")
    return out


def _study_doc(spec: RunSpec) -> tuple[dict[str, Any], dict[str, Any]]:
    """``derived`` and the ``scene.json`` document of a study-only or stopped run."""
    from granmix.scenes.limits import MIN_STEPS_PER_COLLISION
    from granmix.scenes.heap import derive

    derived = derive(spec.scene)
    doc: dict[str, Any] = {"scene": spec.scene, "derived": derived}
    if spec.study_only:
        doc["study_only"] = True
        doc["study_only_reason"] = (f"run.steps_per_collision = {spec.steps_per_collision} is below the validation "
                                    f"limit {MIN_STEPS_PER_COLLISION}; built by granmix.studies.accuracy to measure its error")
    if spec.stop_time is not None:
        derived["steps_total"] = math.ceil(spec.stop_time / derived["dt"] - 1e-9)
        doc["stop_time_s"] = spec.stop_time
        doc["stop_reason"] = (f"a time-step run of the accuracy study, compared at {spec.stop_time:g} s: the scene "
                              f"(box, feed) of {spec.scene['run']['duration']:g} s, run up to {spec.stop_time:g} s")
    return derived, doc


def _write_inputs(out: Path, spec: RunSpec, derived: dict[str, Any], doc: dict[str, Any]) -> None:
    from granmix.scenes.engine import render_input

    for name, text in (("in.liggghts", render_input(spec.scene, derived)), ("scene.json", json.dumps(doc, indent=1))):
        tmp = out / f"{name}.in_progress"
        tmp.write_text(text)
        os.replace(tmp, out / name)


def apply_stop(spec: RunSpec, outdir: str | Path) -> bool:
    """Bring an unfinished run directory's step count in line with ``spec.stop_time``.

    A directory rendered for the full duration (same scene) is given the stopped run's
    ``steps_total``, so the next ``granmix run`` resumes from its newest restart file and
    ends at the stop time. Returns True when the directory was changed.
    """
    out = Path(outdir)
    if spec.stop_time is None or (out / "run.json").exists():
        return False
    current = json.loads((out / "scene.json").read_text())
    derived, doc = _study_doc(spec)
    if current.get("derived", {}).get("steps_total") == derived["steps_total"]:
        return False
    if current["scene"] != spec.scene:
        raise ConfigError(f"{out}: the directory holds a different scene; remove it to rerun")
    _write_inputs(out, spec, derived, doc)
    return True


def simulate(study: Study, run: str, *, root: str | Path = "results", ranks: int | None = None,
             mpi: str | None = None, progress: bool = False) -> dict[str, Any]:
    """Render (if needed) and run one study run; write ``cost.json`` beside ``run.json``.

    ``cost.json`` holds the run's wall time, ranks and the CPU time (user + system, s)
    of the engine processes, from the resource usage of the launcher's children; a run
    found finished is not timed again.
    """
    from granmix.runs.runner import run as run_engine

    spec = study.run(run)
    out = study.run_dir(run, root)
    if not (out / "scene.json").exists():
        write_run_dir(spec, out)
    apply_stop(spec, out)
    finished = (out / "run.json").exists()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)

    def used() -> float:
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)

    earlier_path = out / COST_SEGMENTS
    earlier = json.loads(earlier_path.read_text()) if earlier_path.exists() else []
    try:
        info = run_engine(out, ranks=ranks or study.run_ranks(run), mpi=mpi or study.mpi, progress=progress)
    except BaseException:
        # An interrupted segment's CPU time is kept for the run that resumes it.
        earlier.append({"cpu_s": used(), "source": "interrupted segment (launcher's children)"})
        earlier_path.write_text(json.dumps(earlier, indent=1) + "\n")
        raise
    if not finished or not (out / COST).exists():
        cpu = used() + sum(float(e["cpu_s"]) for e in earlier)
        cost = {"wall_s": info["wall_time_s"], "ranks": info["ranks"],
                "cpu_s": cpu if not finished and cpu > 0 else None,
                "cpu_rule": "user + system time of the launcher's child processes, over every segment",
                "segments_before": earlier}
        tmp = out / f"{COST}.in_progress"
        tmp.write_text(json.dumps(cost, indent=1) + "\n")
        os.replace(tmp, out / COST)
    return info


def particle_steps(run_dir: str | Path) -> tuple[Any, Any]:
    """Cumulative particle-steps of a run at each thermo line.

    Returns
    -------
    steps, work : (M,) ndarray
        Time step of each thermo line and the particle-steps done up to it (trapezoidal
        sum of the particle count over steps).
    """
    import numpy as np

    from granmix.runs.runner import LogMonitor, read_log_lines

    mon = LogMonitor(0)
    for line in read_log_lines(run_dir):
        mon.feed(line)
    if not mon.thermo:
        raise AnalysisError(f"{run_dir}: log.liggghts has no thermo lines")
    pairs = dict(mon.thermo)  # a resumed segment repeats steps; keep one count per step
    steps = np.array(sorted(pairs), dtype=float)
    atoms = np.array([pairs[s] for s in sorted(pairs)], dtype=float)
    steps = np.concatenate([[0.0], steps]) if steps[0] > 0 else steps
    atoms = np.concatenate([[0.0], atoms]) if atoms.size < steps.size else atoms
    work = np.concatenate([[0.0], np.cumsum(0.5 * (atoms[1:] + atoms[:-1]) * np.diff(steps))])
    return steps, work


def _atoms(run_dir: str | Path, steps: Any) -> Any:
    """Particle count at each of ``steps`` (from the log's thermo lines)."""
    import numpy as np

    from granmix.runs.runner import LogMonitor, read_log_lines

    mon = LogMonitor(0)
    for line in read_log_lines(run_dir):
        mon.feed(line)
    pairs = dict(mon.thermo)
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


def measure_run(study: Study, run: str, *, root: str | Path = "results", blocks: int = 8,
                allow_unfinished: bool = False) -> dict[str, Any]:
    """Measure one finished study run; write ``RUN_DIR/accuracy.json`` and ``metrics.json``.

    The whole run is analysed as ``granmix analyse`` would (start-up transient detected
    and excluded). A reference run is also analysed with its dumps up to each of the
    study's end times -- the deposit a run of that duration would have left -- measured
    the same way, or from the study's ``duration.t_start`` when it sets one (an end time
    not after it is measured the same way as without it), and each end time is costed at the reference run's wall and CPU time
    times its share of particle-steps (:func:`cost_share`).

    With ``allow_unfinished`` a run stopped before its end (no ``run.json``) is measured
    as far as its dumps go, its wall time taken from ``segments.json``; its record says
    ``"finished": false``.
    """
    from granmix.measure.deposit import analyse_run
    from granmix.measure.outputs import write_outputs
    from granmix.measure.dumps import dump_files

    import numpy as np

    spec = study.run(run)
    out = study.run_dir(run, root)
    derived = json.loads((out / "scene.json").read_text())["derived"]
    dt = float(derived["dt"])
    steps, work = particle_steps(out)
    # A stopped run (spec.stop_time) may have logged, dumped and spent time past its end
    # in the segment that was stopped; only what lies up to steps_total counts.
    last_step = int(derived["steps_total"])
    full_work = float(work[-1])
    keep = steps <= last_step
    steps, work = steps[keep], work[keep]
    over = full_work / float(work[-1]) if float(work[-1]) > 0 else 1.0
    finished = (out / "run.json").exists()
    if finished:
        info = json.loads((out / "run.json").read_text())
    elif allow_unfinished and (out / "segments.json").exists():
        segs = json.loads((out / "segments.json").read_text())
        last = [int(f.name.split(".")[1]) for f in dump_files(out)]
        info = {"wall_time_s": sum(float(g["wall_s"]) for g in segs), "ranks": segs[-1]["ranks"],
                "simulated_time_s": max(last) * dt if last else 0.0, "particles": int(np.interp(max(last), steps, _atoms(out, steps)))}
        # The cost of an unfinished run stops at its last dump.
        share = cost_share(steps, work, max(last))
        info["wall_time_s"] *= share if steps[-1] > 0 else 1.0
    else:
        raise AnalysisError(f"{out}: no run.json, so the run has not finished; measure it with allow_unfinished")
    cost = json.loads((out / COST).read_text()) if (out / COST).exists() else {}
    wall, cpu = float(info["wall_time_s"]) / over, cost.get("cpu_s")
    cpu = cpu / over if cpu is not None else None
    files_all = [f for f in dump_files(out) if int(f.name.split(".")[1]) <= last_step]
    full = analyse_run(out, blocks=blocks, require_finished=finished, dumps=files_all)
    assert full is not None
    write_outputs(out, full)
    base = {"run": spec.id, "point": spec.point, "heap": spec.heap, "N": spec.steps_per_collision,
            "study_only": spec.study_only, "R_d": spec.scene["species"]["R_d"],
            "R_rho": spec.scene["species"]["R_rho"], "c_l": spec.scene["feed"]["c_l"],
            "width_m": spec.scene["geometry"]["width"], "gap_m": spec.scene["geometry"]["gap"],
            "ranks": int(info["ranks"]), "finished": finished}
    whole = {**base, "duration_s": float(info["simulated_time_s"]), "wall_s": wall, "cpu_s": cpu,
             "particles": int(info["particles"]), "particle_steps": float(work[-1]),
             "bed_speed_m_s": bed_speed(files_all[-1]), **_row_from_metrics(full.metrics)}
    rows = []
    if "duration" in spec.axes and spec.point in study.duration_points:
        files = files_all
        fsteps = [int(f.name.split(".")[1]) for f in files]
        for t in study.end_times:
            use = [f for f, s in zip(files, fsteps) if s * dt <= t + 0.5 * dt]
            if len(use) < 2 or t > max(fsteps) * dt + 0.5 * dt:
                continue
            end_step = max(s for s in fsteps if s * dt <= t + 0.5 * dt)
            share = cost_share(steps, work, end_step)
            row = {**base, "duration_s": end_step * dt, "wall_s": wall * share,
                   "cpu_s": cpu * share if cpu is not None else None,
                   "particles": None, "particle_steps": float(work[-1]) * share}
            try:
                t0 = study.duration_t_start
                res = analyse_run(out, blocks=blocks, dumps=use, require_finished=finished,
                                  t_start=t0 if t0 is not None and t0 < end_step * dt else None)
                assert res is not None
                row.update(_row_from_metrics(res.metrics))
                row["particles"] = res.metrics["frames"]["particles_last"]
            except AnalysisError as err:
                row.update({"xbar_l": None, "offset": None, "uncertainty": None, "class": "undetermined",
                            "error": str(err)})
            rows.append(row)
    record: dict[str, Any] = {"run": whole, "duration": rows}
    t_cmp = study.timestep_end_time
    if t_cmp is not None and "timestep" in spec.axes and spec.point in study.timestep_points:
        use = [f for f in files_all if int(f.name.split(".")[1]) * dt <= t_cmp + 0.5 * dt]
        end_step = max(int(f.name.split(".")[1]) for f in use)
        share = cost_share(steps, work, end_step)
        res = analyse_run(out, blocks=blocks, dumps=use, require_finished=finished)
        assert res is not None
        record["timestep"] = {**base, "duration_s": end_step * dt, "wall_s": wall * share,
                              "cpu_s": cpu * share if cpu is not None else None,
                              "particles": res.metrics["frames"]["particles_last"],
                              "particle_steps": float(work[-1]) * share, **_row_from_metrics(res.metrics)}
    tmp = out / f"{RECORD}.in_progress"
    tmp.write_text(json.dumps(record, indent=1, default=_json_default) + "\n")
    os.replace(tmp, out / RECORD)
    return record


def _json_default(obj: Any) -> Any:
    if hasattr(obj, "item"):
        return obj.item()
    raise TypeError(f"not JSON-serialisable: {obj!r}")  # pragma: no cover


# ----------------------------------------------------------------------------- tables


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


def resolves(deviation: float, uncertainty: float, band: float = 0.015, sigmas: float = 2.0) -> bool:
    """Whether a setting tells the ±band class: ``|deviation| + sigmas * uncertainty <= band``.

    >>> resolves(0.004, 0.005), resolves(0.004, 0.006), resolves(-0.02, 0.0)
    (True, False, False)
    """
    if deviation is None or uncertainty is None:
        return False
    if not (math.isfinite(deviation) and math.isfinite(uncertainty)):
        return False
    return abs(deviation) + sigmas * uncertainty <= band + 1e-12


def axis_table(df: "pd.DataFrame", *, band: float = 0.015, sigmas: float = 2.0) -> "pd.DataFrame":
    """Add ``reference_offset``, ``deviation`` and ``resolves`` to one axis' rows.

    The reference of each point is its row with the largest ``rank`` (the most
    expensive setting: longest duration, finest step, largest heap). Rows are returned
    sorted by point and rank. ``deviation_se`` is the standard error of the deviation
    (the row's and the reference's uncertainties in quadrature) and ``consistent`` says
    the deviation lies within ``sigmas`` of it.
    """
    import numpy as np

    df = df.sort_values(["point", "rank"]).reset_index(drop=True).copy()
    ref = {}
    for point, g in df.groupby("point"):
        good = g[g["offset"].notna()]
        ref[point] = float(good.loc[good["rank"].idxmax(), "offset"]) if len(good) else float("nan")
    ref_se = {}
    for point, g in df.groupby("point"):
        good = g[g["offset"].notna()]
        ref_se[point] = float(good.loc[good["rank"].idxmax(), "uncertainty"]) if len(good) else float("nan")
    df["reference_offset"] = [ref[p] for p in df["point"]]
    df["deviation"] = df["offset"].astype(float) - df["reference_offset"]
    df["resolves"] = [resolves(d, u, band, sigmas) for d, u in zip(df["deviation"], df["uncertainty"].astype(float))]
    # The shift against the reference and its standard error (the two in quadrature,
    # none for the reference itself): "consistent" when the shift is within sigmas of it.
    is_ref = df["deviation"] == 0
    se = df["uncertainty"].astype(float)
    df["deviation_se"] = np.where(is_ref, 0.0, np.hypot(se, [ref_se[p] for p in df["point"]]))
    df["consistent"] = (df["deviation"].abs() <= sigmas * df["deviation_se"]) | is_ref
    return df


def choose_defaults(table: "pd.DataFrame", study: Study) -> dict[str, Any]:
    """Cheapest setting per axis that resolves the band for every point of the axis.

    Returns a mapping ``axis -> {"setting", "resolved", "wall_s", "cpu_s", "points",
    "reason"}``; ``setting`` is None when no setting measured resolves the band (the
    reason says which point failed by how much). For the time step the chosen value is
    also reported against the scene validation limit.
    """
    from granmix.scenes.limits import MIN_STEPS_PER_COLLISION

    out: dict[str, Any] = {}
    for axis in AXES:
        sub = table[table["axis"] == axis] if len(table) else table
        if sub.empty:
            out[axis] = {"setting": None, "resolved": False, "reason": "no rows measured"}
            continue
        settings = sorted(set(sub["setting"]), key=lambda s: _rank(axis, s, study))
        chosen = None
        worst: list[str] = []
        for s in settings:
            g = sub[sub["setting"] == s]
            pts = set(g["point"])
            if pts != set(sub["point"]):
                continue
            if bool(g["resolves"].all()):
                chosen = (s, g)
                break
            bad = g[~g["resolves"]]
            worst = [f"{r.point}: |dev| {abs(r.deviation) if r.deviation == r.deviation else float('nan'):.4f} "
                     f"+ {study.sigmas:g} x se {r.uncertainty if r.uncertainty == r.uncertainty else float('nan'):.4f}"
                     for r in bad.itertuples()]
        if chosen is None and axis != "duration":
            # Nothing resolves the band: the cheapest setting whose shift from the
            # reference is within the noise, with the bound on that shift.
            for s in settings:
                g = sub[sub["setting"] == s]
                if set(g["point"]) == set(sub["point"]) and bool(g["consistent"].all()) and g["offset"].notna().all():
                    bound = float((g["deviation"].abs() + study.sigmas * g["deviation_se"]).max())
                    entry = {"setting": _plain(s), "resolved": False, "provisional": True, "points": sorted(g["point"]),
                             "wall_s": float(g["wall_s"].max()), "cpu_s": _max_or_none(g["cpu_s"]),
                             "shift_bound": bound,
                             "reason": (f"no setting resolves ±{study.band:g}; the cheapest whose offset agrees with "
                                        f"the reference within {study.sigmas:g} standard errors of the difference "
                                        f"(shift bounded by {bound:.3f})")}
                    if axis == "timestep":
                        entry["validation_limit"] = MIN_STEPS_PER_COLLISION
                        entry["default"] = max(int(s), MIN_STEPS_PER_COLLISION)
                    out[axis] = entry
                    break
            if axis in out:
                continue
        if chosen is None:
            out[axis] = {"setting": None, "resolved": False,
                         "reason": f"no setting resolves ±{study.band:g} for every point; at the most expensive "
                                   f"one that failed: {'; '.join(worst)}"}
            continue
        s, g = chosen
        entry = {"setting": _plain(s), "resolved": True, "points": sorted(g["point"]),
                 "wall_s": float(g["wall_s"].max()), "cpu_s": _max_or_none(g["cpu_s"]),
                 "reason": (f"cheapest {axis} setting with |offset - reference| + {study.sigmas:g} se <= "
                            f"{study.band:g} at every point")}
        if axis == "timestep":
            entry["validation_limit"] = MIN_STEPS_PER_COLLISION
            entry["default"] = max(int(s), MIN_STEPS_PER_COLLISION)
        out[axis] = entry
    return out


def _rank(axis: str, setting: Any, study: Study) -> float:
    return float(study.heaps.index(setting)) if axis == "scale" else float(setting)


def _plain(value: Any) -> Any:
    return value.item() if hasattr(value, "item") else value


def _max_or_none(series: Any) -> float | None:
    vals = [float(v) for v in series if v is not None and v == v]
    return max(vals) if vals else None


def duration_needed(table: "pd.DataFrame", study: Study) -> list[dict[str, Any]]:
    """Extrapolated duration at which each duration point's uncertainty alone fits the band.

    The deposit after the start-up transient grows linearly in time, so its jackknife
    error falls as ``se = a / sqrt(T - t_s)`` with ``t_s`` the start of the measured
    deposit. ``a`` is the median of ``se * sqrt(T - t_s)`` over the point's rows in the
    later half of its end times that found a steady window; the duration needed is
    ``t_s + (sigmas * a / band)^2`` (``t_s`` of the longest row), and its CPU time the
    reference's times ``(T_needed / T_ref)^2`` (the heap fills linearly). Each entry
    also gives the measured ``a``.
    """
    import numpy as np

    sub = table[(table["axis"] == "duration") & table["uncertainty"].notna()] if len(table) else table
    out = []
    for point, g in sub.groupby("point"):
        g = g.assign(T=g["setting"].astype(float), ts=g["t_start_s"].astype(float),
                     se=g["uncertainty"].astype(float)).sort_values("T")
        late = g[(g["T"] >= g["T"].median()) & g["steady"].astype(bool) & (g["T"] > g["ts"])]
        if late.empty:
            continue
        a = float(np.median(late["se"].to_numpy() * np.sqrt((late["T"] - late["ts"]).to_numpy())))
        ref = g.iloc[-1]
        t_s = float(ref["ts"])
        need = t_s + (study.sigmas * a / study.band) ** 2
        cpu = ref["cpu_s"] if ref["cpu_s"] is not None and ref["cpu_s"] == ref["cpu_s"] else None
        scale = (need / float(ref["T"])) ** 2
        out.append({"point": point, "a": a, "t_start_s": t_s, "duration_needed_s": need,
                    "reference_duration_s": float(ref["T"]),
                    "cpu_needed_s": float(cpu) * scale if cpu is not None else None,
                    "wall_needed_s": float(ref["wall_s"]) * scale})
    return out


def scaling_bias(table: "pd.DataFrame", study: Study) -> list[dict[str, Any]]:
    """Offset of the smallest heap minus that of the largest heap run, per point.

    Each entry: point, heaps compared, the two offsets, the bias and its standard error
    (the two runs' uncertainties in quadrature), and whether the two classes agree.
    """
    sub = table[table["axis"] == "scale"] if len(table) else table
    out = []
    for point, g in sub.groupby("point"):
        g = g[g["offset"].notna()]
        if len(g) < 2:
            continue
        ranks = [study.heaps.index(h) for h in g["setting"]]
        small = g.iloc[int(min(range(len(ranks)), key=ranks.__getitem__))]
        large = g.iloc[int(max(range(len(ranks)), key=ranks.__getitem__))]
        se = math.hypot(float(small["uncertainty"]), float(large["uncertainty"]))
        out.append({"point": point, "small": small["setting"], "large": large["setting"],
                    "offset_small": float(small["offset"]), "offset_large": float(large["offset"]),
                    "bias": float(small["offset"]) - float(large["offset"]), "bias_se": se,
                    "classes": [small["class"], large["class"]],
                    "same_class": small["class"] == large["class"]})
    return out


# ----------------------------------------------------------------------------- figures


_TITLES = {"duration": "simulated duration (one run, analysed to each end time)",
           "timestep": "time step N = t_c / dt", "scale": "heap size"}


def plot_axis(table: "pd.DataFrame", axis: str, *, band: float = 0.015, sigmas: float = 2.0, ax: Any = None) -> Any:
    """Offset and error against run time for one axis; return the two Axes.

    Top: ``xbar_l - 0.5`` with ``sigmas``-standard-error bars, the ±band shaded, one
    line per point, each setting labelled. Bottom: the deviation from the point's
    reference setting and the uncertainty, on logarithmic axes, with the band. The
    time axis is the CPU time of the run when every row has one (on a shared machine
    it is what the run would take alone on its cores), else the wall time.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(2, 1, figsize=(6.4, 6.8), sharex=True)
    top, bottom = ax
    sub = table[(table["axis"] == axis) & table["offset"].notna()]
    use_cpu = len(sub) > 0 and bool(sub["cpu_s"].notna().all())
    time_col = "cpu_s" if use_cpu else "wall_s"
    for k, (point, g) in enumerate(sub.groupby("point")):
        colour = f"C{k}"
        w = g[time_col].astype(float)
        top.errorbar(w, g["offset"], yerr=sigmas * g["uncertainty"].astype(float), marker="o", color=colour,
                     capsize=3, label=point)
        se = g["uncertainty"].astype(float)
        for x, y, s, u in zip(w, g["offset"], g["setting"], se):
            text = f"{s:g}" if isinstance(s, (int, float)) else str(s)
            if not math.isfinite(u):  # e.g. a bed that never came to rest: no measurable deposit
                text += " (no uncertainty)"
                top.plot([x], [y], marker="x", ms=10, color="k", zorder=5)
            top.annotate(text, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7, color=colour)
        dev = g["deviation"].abs().astype(float).where(g["deviation"].abs() > 0)
        bottom.plot(w, dev, marker="o", color=colour, label=f"{point}: |offset - reference|")
        bottom.plot(w, g["uncertainty"].astype(float), marker="s", ls="--", color=colour, mfc="none",
                    label=f"{point}: uncertainty")
    top.axhspan(-band, band, color="0.85", zorder=0, label=f"mixed band ±{band:g}")
    top.axhline(0, color="0.5", lw=0.5)
    top.set_ylabel(f"xbar_l - 0.5 (bars: {sigmas:g} se)")
    top.set_title(_TITLES[axis], fontsize=9)
    top.legend(fontsize=7)
    bottom.axhline(band, color="k", lw=0.8, ls=":", label=f"band {band:g}")
    if sigmas > 0:
        bottom.axhline(band / sigmas, color="k", lw=0.8, ls="-.", label=f"largest uncertainty {band / sigmas:g}")
    bottom.set_xscale("log")
    bottom.set_yscale("log")
    ranks = sorted(set(int(r) for r in sub["ranks"])) if len(sub) else [1]
    what = "CPU time" if use_cpu else "wall time"
    bottom.set_xlabel(f"{what} of the run (s), {', '.join(map(str, ranks))} core(s) per run")
    bottom.set_ylabel("error measure")
    bottom.legend(fontsize=6, ncol=2)
    return top, bottom


# ----------------------------------------------------------------------------- report


def read_records(study: Study, root: str | Path = "results") -> dict[str, dict[str, Any]]:
    """Run id -> ``accuracy.json`` record, for the runs that have one."""
    out = {}
    for r in study.runs:
        path = study.run_dir(r.id, root) / RECORD
        if path.exists():
            out[r.id] = json.loads(path.read_text())
    return out


TABLE_COLUMNS = ("axis", "point", "setting", "R_d", "R_rho", "c_l", "N", "heap", "width_m", "duration_s",
                 "t_start_s", "steady", "xbar_l", "offset", "uncertainty", "class", "deviation", "deviation_se",
                 "resolves", "consistent", "wall_s", "cpu_s", "ranks", "particles", "deposited_particles", "bed_speed_m_s",
                 "particle_steps", "study_only", "run")


def markdown_table(table: "pd.DataFrame") -> str:
    """The cost-accuracy table as Markdown (the text the report prints)."""
    head = ("| axis | point | setting | deposit from | offset | uncertainty | deviation | resolves | wall s | CPU s |"
            " cores | particles | deposited |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in table.itertuples():
        def f(v: Any, fmt: str) -> str:
            return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)
        setting = f"{r.setting:g} s" if r.axis == "duration" else (f"N = {r.setting}" if r.axis == "timestep"
                                                                  else str(r.setting))
        if r.axis == "timestep" and bool(r.study_only):
            setting += " (study only)"
        start = f(getattr(r, "t_start_s", None), "g")
        start = f"{start} s" + ("" if bool(getattr(r, "steady", True)) else " (no steady window)")
        lines.append(f"| {r.axis} | {r.point} | {setting} | {start} | {f(r.offset, '+.4f')} | {f(r.uncertainty, '.4f')} | "
                     f"{f(r.deviation, '+.4f')} | {'yes' if r.resolves else 'no'} | {f(r.wall_s, '.0f')} | "
                     f"{f(r.cpu_s, '.0f')} | {r.ranks} | {f(r.particles, '.0f')} | "
                     f"{f(getattr(r, 'deposited_particles', None), '.0f')} |")
    return "\n".join(lines)


def report(study: Study, *, root: str | Path = "results", outdir: str | Path | None = None) -> dict[str, Any]:
    """Write the study's table, figures and chosen defaults; return the summary.

    Files in ``outdir`` (default ``<root>/<study>/``): ``accuracy.csv`` (every row),
    ``accuracy-<axis>.png`` and ``.pdf`` (one figure per axis with rows),
    ``accuracy.md`` (the printed table) and ``defaults.json`` (chosen settings and the
    scaling bias).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(outdir) if outdir is not None else Path(root) / study.name
    out.mkdir(parents=True, exist_ok=True)
    records = read_records(study, root)
    table = collect(study, records)
    if table.empty:
        raise AnalysisError(f"{study.source}: no run of study {study.name} has been measured yet "
                            f"(no {RECORD} under {Path(root) / study.name / 'runs'})")
    cols = [c for c in TABLE_COLUMNS if c in table.columns]
    table[cols].to_csv(out / "accuracy.csv", index=False, float_format="%.6g")
    figures = []
    for axis in AXES:
        if not ((table["axis"] == axis) & table["offset"].notna()).any():
            continue
        top, bottom = plot_axis(table, axis, band=study.band, sigmas=study.sigmas)
        fig = top.figure
        fig.tight_layout()
        for ext in ("png", "pdf"):
            path = out / f"accuracy-{axis}.{ext}"
            fig.savefig(path, dpi=150)
            figures.append(str(path))
        plt.close(fig)
    defaults = choose_defaults(table, study)
    bias = scaling_bias(table, study)
    needed = duration_needed(table, study)
    moving = []
    for r in study.runs:
        whole = records.get(r.id, {}).get("run", {})
        speed = whole.get("bed_speed_m_s")
        limit = 0.1 * math.sqrt(9.81 * float(r.scene["species"]["d_s"]))
        if speed is not None and speed == speed and speed > limit:
            moving.append({"run": r.id, "bed_speed_m_s": speed, "threshold_m_s": limit,
                           "deposited_particles": whole.get("deposited_particles"),
                           "particles": whole.get("particles")})
    missing = [r.id for r in study.runs if r.id not in records]
    summary = {"study": study.name, "band": study.band, "sigmas": study.sigmas, "defaults": defaults,
               "scaling_bias": bias, "duration_needed": needed, "beds_not_at_rest": moving, "runs_measured": sorted(records), "runs_missing": missing,
               "figures": figures}
    (out / "defaults.json").write_text(json.dumps(summary, indent=1, default=_json_default) + "\n")
    text = markdown_table(table)
    (out / "accuracy.md").write_text(text + "\n")
    return {"table": table, "markdown": text, **summary}
