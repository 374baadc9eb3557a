"""The cost-accuracy study and its runs: what to run, resolved before anything runs.

Physics brief §8. A study (``workflow/schemas/accuracy.schema.yaml``, described in
``docs/accuracy.md``) names a few representative points and three axes, each changing
one setting of a point's *reference run* (the study's overrides plus its first heap):

- **duration** -- the reference run measured with its dumps up to each end time, as if
  it had stopped there (:func:`granmix.studies.accuracy.measure.measure_run`);
- **timestep** -- the point rerun at each ``N = t_c / dt``;
- **scale** -- the point rerun in each heap, smallest first.

:func:`load_study` reads and checks a study and resolves every run into a
:class:`RunSpec`. Time steps coarser than the scene validation limit
(:data:`granmix.scenes.limits.MIN_STEPS_PER_COLLISION`) are run here, and only here,
through :func:`resolve_scene` -- a **study-only path** that applies every scene check
except the step limit. It exists to measure what that limit costs in accuracy;
``granmix render`` and the workflow's grids still refuse such scenes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from granmix.core.constants import CLASS_Z, MIXED_BAND
from granmix.core.errors import ConfigError

__all__ = ["AXES", "RECORD", "COST", "COST_SEGMENTS", "RunSpec", "Study", "run_id", "resolve_scene", "load_study"]

#: The study's axes, in table order.
AXES: tuple[str, ...] = ("duration", "timestep", "scale")
#: Record of one run's measurements, written into its run directory.
RECORD = "accuracy.json"
#: CPU and wall time of one run, written next to the run record.
COST = "cost.json"
#: CPU time of interrupted segments of a run, summed into cost.json when it finishes.
COST_SEGMENTS = "cost-segments.json"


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
    """A loaded study: its settings and every run, resolved.

    ``band`` is the half-width of the mixed band (dimensionless), ``sigmas`` the number
    of standard errors the resolve rule asks for, ``end_times``, ``duration_t_start`` and
    ``timestep_end_time`` are in s.
    """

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
    :data:`granmix.scenes.limits.MIN_STEPS_PER_COLLISION` is layered and checked by
    :func:`granmix.scenes.layering.resolve` like any user heap scene.

    **Study-only path.** Below that limit the scene is layered the same way without the
    cross-field checks (``check=None``), and :func:`~granmix.scenes.limits.check_scene`
    is run on a copy whose step count is raised to the limit, so every other
    cross-field check still applies and only the step limit is skipped. ``study_only``
    is then True.

    Examples
    --------
    >>> scene, only = resolve_scene("tiny", {"run": {"steps_per_collision": 10}}, label="t")
    >>> scene["run"]["steps_per_collision"], only
    (10, True)
    """
    from granmix.core.schema import deep_merge
    from granmix.scenes.layering import PRESETS, resolve
    from granmix.scenes.limits import MIN_STEPS_PER_COLLISION, check_scene

    n = (overrides.get("run") or {}).get("steps_per_collision")
    if n is None or n >= MIN_STEPS_PER_COLLISION:
        scene = resolve("scene", source, overrides, presets=PRESETS, label=label,
                        check=lambda s, where: check_scene(s, source=where))
        return scene, False
    scene = resolve("scene", source, overrides, presets=PRESETS, label=label, check=None)
    probe = deep_merge(scene, {"run": {"steps_per_collision": MIN_STEPS_PER_COLLISION}})
    check_scene(probe, source=label)
    return scene, True


# ----------------------------------------------------------------------------- loading


def _names(values: Sequence[str], points: Mapping[str, Any], where: str) -> tuple[str, ...]:
    for name in values:
        if name not in points:
            raise ConfigError(f"{where}: point {name!r} is not one of the study's points ({', '.join(points)})")
    return tuple(values)


def _read(source: str | Path | Mapping[str, Any], label: str | None) -> tuple[dict[str, Any], str]:
    """The study's content, checked against its schema, and its name for messages."""
    from granmix.core.schema import read_yaml, validate

    if isinstance(source, Mapping):
        data, where = dict(source), label or "<study>"
    else:
        data, where = read_yaml(Path(source)), label or str(source)
    return validate(data, "accuracy", source=where), where


@dataclass(frozen=True)
class _Heaps:
    """The scale axis' heaps: names in order, overrides, the points and ranks of each."""

    names: tuple[str, ...]
    overrides: dict[str, dict[str, Any]]
    points: dict[str, tuple[str, ...]]
    ranks: dict[str, int | None]


def _heaps(sc: Mapping[str, Any], points: Mapping[str, Any], s_points: tuple[str, ...], where: str) -> _Heaps:
    """Check the heaps of ``scale``: distinct names, points within ``scale.points``, the first all of them."""
    names = tuple(h["name"] for h in sc["heaps"])
    if len(set(names)) != len(names):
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
    overrides = {h["name"]: h.get("overrides") or {} for h in sc["heaps"]}
    return _Heaps(names, overrides, heap_points, heap_ranks)


def _wanted(points: Mapping[str, Any], axis_points: Mapping[str, tuple[str, ...]], steps: Sequence[int],
            heaps: _Heaps) -> dict[tuple[str, str, int | None], set[str]]:
    """``(point, heap, N or None) -> axes``: every run the study needs, before resolving."""
    wanted: dict[tuple[str, str, int | None], set[str]] = {}
    first = heaps.names[0]
    for p in points:
        member = {a: p in axis_points[a] for a in AXES}
        wanted.setdefault((p, first, None), set()).update(a for a, m in member.items() if m)
    for p in axis_points["timestep"]:
        for n in steps:
            wanted.setdefault((p, first, int(n)), set()).add("timestep")
    for p in axis_points["scale"]:
        for h in heaps.names:
            if p in heaps.points[h]:
                wanted.setdefault((p, h, None), set()).add("scale")
    return wanted


def _specs(data: Mapping[str, Any], points: Mapping[str, dict[str, Any]], heaps: _Heaps,
           wanted: Mapping[tuple[str, str, int | None], set[str]], where: str) -> dict[str, RunSpec]:
    """Resolve every wanted run; runs with one scene are merged into one spec on all their axes."""
    from granmix.core.schema import deep_merge
    from granmix.grids.cases import nest

    scene_src = data.get("scene", "demo")
    base = data.get("overrides") or {}
    specs: dict[str, RunSpec] = {}
    for (p, h, n), axes in wanted.items():
        over = deep_merge(deep_merge(base, heaps.overrides[h]), nest(points[p]))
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
            specs[rid] = dataclasses.replace(old, axes=tuple(a for a in AXES if a in set(old.axes) | axes))
            continue
        specs[rid] = RunSpec(rid, p, h, int(scene["run"]["steps_per_collision"]),
                             tuple(a for a in AXES if a in axes), over, scene, study_only,
                             ranks=heaps.ranks[h])
    return specs


def _stop_times(specs: dict[str, RunSpec], stop: float | None, where: str) -> None:
    """Give the time-step-only runs whose N no reference uses the stop time ``timestep.end_time`` (s)."""
    if stop is None:
        return
    ref_n = {r.steps_per_collision for r in specs.values() if "duration" in r.axes or "scale" in r.axes}
    for rid, r in specs.items():
        if r.axes == ("timestep",) and r.steps_per_collision not in ref_n:
            if float(stop) > float(r.scene["run"]["duration"]) + 1e-9:
                raise ConfigError(f"{where}: timestep.end_time = {stop:g} s exceeds the duration "
                                  f"{r.scene['run']['duration']:g} s of run {rid}")
            specs[rid] = dataclasses.replace(r, stop_time=float(stop))


def _check_references(study: Study, where: str) -> None:
    """One reference N; no duration end time beyond a reference run's duration."""
    ref_steps = study.reference_steps
    for r in study.runs:
        if r.heap == study.heaps[0] and "timestep" not in r.axes and r.steps_per_collision != ref_steps:
            raise ConfigError(f"{where}: overrides and points must share one reference N")  # pragma: no cover
    for p in study.duration_points:
        t_ref = float(study.reference_run(p).scene["run"]["duration"])
        late = [t for t in study.end_times if t > t_ref + 1e-9]
        if late:
            raise ConfigError(f"{where}: duration.end_times {late} exceed the reference duration "
                              f"{t_ref:g} s of point {p}")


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
    data, where = _read(source, label)
    points = {k: dict(v) for k, v in data["points"].items()}
    dur, ts, sc = data["duration"], data["timestep"], data["scale"]
    axis_points = {a: _names(data[a]["points"], points, f"{where}: {a}.points") for a in AXES}
    heaps = _heaps(sc, points, axis_points["scale"], where)
    specs = _specs(data, points, heaps, _wanted(points, axis_points, ts["steps_per_collision"], heaps), where)
    _stop_times(specs, ts.get("end_time"), where)
    study = Study(
        name=data["study"], source=where, scene=str(data.get("scene", "demo")), ranks=int(data.get("ranks", 1)),
        mpi=str(data.get("mpi", "mpiexec")), band=float(data.get("band", MIXED_BAND)),
        sigmas=float(data.get("sigmas", CLASS_Z)), points=points,
        end_times=tuple(sorted(float(t) for t in dur["end_times"])),
        duration_t_start=None if dur.get("t_start") is None else float(dur["t_start"]),
        duration_points=axis_points["duration"],
        timestep_points=axis_points["timestep"], timestep_values=tuple(sorted(int(n) for n in ts["steps_per_collision"])),
        timestep_end_time=None if ts.get("end_time") is None else float(ts["end_time"]),
        scale_points=axis_points["scale"], heaps=heaps.names, runs=tuple(specs.values()),
    )
    _check_references(study, where)
    return study
