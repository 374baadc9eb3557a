"""Parameter grids: from a grid YAML file to cases with stable ids.

A grid (``workflow/schemas/grid.schema.yaml``, described in ``docs/workflow.md``) names
one scene and series of cases that each change some of its fields. Every case is
resolved through :func:`granmix.config.load_scene`, so a case with an unknown field or
a value out of range fails here, naming the grid file and the field, before any job
starts. The Snakefile and the ``granmix cases`` command both load grids with
:func:`load_grid`.

A case's id is a short hash of its resolved scene (:func:`case_id`): the same physical
case has the same id whichever series or grid file lists it and however its values
are written (``2`` or ``2.0``), and adding cases to a grid leaves the ids, and so the
directories ``results/<grid>/cases/<id>/``, of the old ones unchanged.

Examples
--------
>>> grid = load_grid({"grid": "g", "scene": "tiny",
...                   "series": [{"name": "s", "product": {"species.R_rho": [1, 2]}}]})
>>> [c.get("species.R_rho") for c in grid.series[0].cases]
[1, 2]
>>> case_id(load_scene_for_doc(2)) == case_id(load_scene_for_doc(2.0))
True
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import os
import shlex
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from granmix.config import load_scene, read_yaml, validate
from granmix.errors import ConfigError

#: Hex digits of the case id (40 bits: a clash needs about a million cases).
ID_LENGTH = 10
#: Scene fields left out of the id: labels that no computation reads.
ID_EXCLUDED = ("name",)
#: The parameters every summary and figure label shows, as dotted scene fields.
KEY_FIELDS = ("species.R_d", "species.R_rho", "feed.c_l")


@dataclass(frozen=True)
class Case:
    """One grid point.

    Attributes
    ----------
    id : str
        Short hash of the resolved scene (:func:`case_id`).
    scene : dict
        The resolved scene (every field present, SI units).
    params : dict
        The dotted fields the grid set for this case (``{"species.R_d": 1.5, ...}``),
        grid and series overrides included.
    """

    id: str
    scene: dict[str, Any]
    params: dict[str, Any]

    def get(self, dotted: str) -> Any:
        """Value of a dotted scene field, e.g. ``case.get("species.R_d")``."""
        return get_field(self.scene, dotted)

    def label(self) -> str:
        """Short text naming the case by its key parameters."""
        return f"R_d={self.get('species.R_d'):g}, R_rho={self.get('species.R_rho'):g}, c_l={self.get('feed.c_l'):g}"

    def scene_json(self) -> str:
        """The resolved scene as canonical JSON (what ``granmix case`` takes)."""
        return json.dumps(self.scene, sort_keys=True, separators=(",", ":"))


@dataclass(frozen=True)
class Series:
    """The cases of one series and the ones to render as snapshots."""

    name: str
    cases: tuple[Case, ...]
    snapshots: tuple[str, ...] = ()

    @property
    def ids(self) -> list[str]:
        """Case ids in grid order."""
        return [c.id for c in self.cases]

    def feed(self) -> float | None:
        """The feed ``c_l`` shared by every case, or None when the cases differ."""
        values = {float(c.get("feed.c_l")) for c in self.cases}
        return values.pop() if len(values) == 1 else None


@dataclass(frozen=True)
class Grid:
    """A loaded grid: its settings and cases."""

    name: str
    source: str
    scene: str
    ranks: int
    mpi: str
    coefficients: str | None
    series: tuple[Series, ...]
    equilibrium_map: dict[str, Any] = field(default_factory=dict)

    @property
    def cases(self) -> dict[str, Case]:
        """Every case by id (a case in several series appears once)."""
        out: dict[str, Case] = {}
        for s in self.series:
            for c in s.cases:
                out.setdefault(c.id, c)
        return out

    def series_named(self, name: str) -> Series:
        """The series called ``name``; ConfigError naming the known ones otherwise."""
        for s in self.series:
            if s.name == name:
                return s
        raise ConfigError(f"{self.source}: no series {name!r}; the grid has {', '.join(s.name for s in self.series)}")

    def case(self, case_id: str) -> Case:
        """The case with this id; ConfigError when the grid has none."""
        try:
            return self.cases[case_id]
        except KeyError:
            raise ConfigError(
                f"{self.source}: grid {self.name} has no case with id {case_id}; `granmix cases GRID.yaml` lists them"
            ) from None

    def case_dir(self, case_id: str, root: str | Path = "results") -> Path:
        """``<root>/<grid>/cases/<id>``."""
        return Path(root) / self.name / "cases" / case_id

    # The workflow's file names (workflow/rules/*.smk), kept here so they are tested.

    def case_files(self, ids: Sequence[str], name: str) -> list[str]:
        """``results/<grid>/cases/<id>/<name>`` for every id."""
        return [f"results/{self.name}/cases/{i}/{name}" for i in ids]

    def case_dirs(self, ids: Sequence[str]) -> list[str]:
        """``results/<grid>/cases/<id>`` for every id."""
        return [f"results/{self.name}/cases/{i}" for i in ids]

    def figure_files(self) -> list[str]:
        """Every figure of the grid, PNG and PDF: equilibrium map, per series the offset
        map and the profiles, and the snapshots."""
        stems = ["equilibrium-map"]
        for s in self.series:
            stems += [f"offset-map-{s.name}", f"profiles-{s.name}"]
            stems += [f"snapshot-{i}" for i in s.snapshots if f"snapshot-{i}" not in stems]
        return [f"results/{self.name}/figures/{stem}.{ext}" for stem in stems for ext in ("png", "pdf")]

    def coefficient_files(self) -> list[str]:
        """The coefficient file as a list (empty without one), for rule inputs."""
        return [self.coefficients] if self.coefficients else []

    def coefficient_option(self) -> str:
        """``--coefficients FILE`` or nothing, for the figure commands."""
        return f"--coefficients {shlex.quote(self.coefficients)}" if self.coefficients else ""

    def equilibrium_map_options(self) -> str:
        """``--R-rho-range MIN MAX --R-d-range MIN MAX`` as the grid sets them."""
        out = []
        for key, flag in (("R_rho_range", "--R-rho-range"), ("R_d_range", "--R-d-range")):
            if key in self.equilibrium_map:
                out.append(flag + " " + " ".join(f"{float(v):g}" for v in self.equilibrium_map[key]))
        return " ".join(out)


# ----------------------------------------------------------------------------- helpers


def get_field(scene: Mapping[str, Any], dotted: str) -> Any:
    """Value of ``section.field`` in a nested scene."""
    node: Any = scene
    for part in dotted.split("."):
        node = node[part]
    return node


def nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    """``{"species.R_d": 2}`` -> ``{"species": {"R_d": 2}}``.

    >>> nest({"species.R_d": 2, "feed.c_l": 0.1})
    {'species': {'R_d': 2}, 'feed': {'c_l': 0.1}}
    """
    out: dict[str, Any] = {}
    for key, value in flat.items():
        node = out
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out


def flatten(nested: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Inverse of :func:`nest` (``{"species": {"R_d": 2}}`` -> ``{"species.R_d": 2}``)."""
    out: dict[str, Any] = {}
    for key, value in nested.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, prefix=f"{name}."))
        else:
            out[name] = value
    return out


def _canonical(value: Any) -> Any:
    """Ints become floats so that ``2`` and ``2.0`` hash alike; booleans stay."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return float(value)
    if isinstance(value, Mapping):
        return {k: _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    return value


def case_id(scene: Mapping[str, Any]) -> str:
    """Stable id of a resolved scene: the first hex digits of a SHA-256 of its canonical JSON.

    Fields in :data:`ID_EXCLUDED` are left out; numbers are compared as floats.
    """
    data = {k: v for k, v in scene.items() if k not in ID_EXCLUDED}
    text = json.dumps(_canonical(data), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:ID_LENGTH]


def load_scene_for_doc(R_rho: float) -> dict[str, Any]:
    """A ``tiny`` scene with the given density ratio (used by the module's examples)."""
    return load_scene("tiny", {"species": {"R_rho": R_rho}})


# ----------------------------------------------------------------------------- loading


def _resolve(scene: str, overrides: Mapping[str, Any], where: str) -> dict[str, Any]:
    validate(overrides, "scene", source=where)
    try:
        return load_scene(scene, overrides)
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from err


def _series_points(entry: Mapping[str, Any]) -> list[dict[str, Any]]:
    points = [dict(p) for p in entry.get("points", [])]
    product = entry.get("product") or {}
    if product:
        keys = list(product)
        for combo in itertools.product(*(product[k] for k in keys)):
            points.append(dict(zip(keys, combo)))
    return points


#: Directory of the coefficient sets that ship with granmix.
SHIPPED_COEFFICIENTS = Path(__file__).resolve().parent / "data" / "coefficients"


def resolve_coefficients(value: str, source: str) -> str:
    """The coefficient file a grid names: a shipped set by name, or a path; checked.

    A value without a directory or suffix that names a file
    ``granmix/data/coefficients/<value>.yaml`` is that shipped set (so a grid works from
    any working directory); anything else is a path, relative to the working directory.
    Returns the path; ConfigError when the file is missing or not a valid set.
    """
    from granmix.coefficients import load_coefficients, shipped_or_path

    if shipped_or_path(value) != Path(value):
        path = str(shipped_or_path(value))
    else:
        path = value
        if not Path(path).is_file():
            names = sorted(p.stem for p in SHIPPED_COEFFICIENTS.glob("*.yaml")) if SHIPPED_COEFFICIENTS.is_dir() else []
            raise ConfigError(
                f"{source}: coefficients = {value!r}: no such file (relative paths start from {os.getcwd()}; "
                f"shipped sets: {', '.join(names) or 'none'})"
            )
    try:
        load_coefficients(path)
    except ConfigError as err:
        raise ConfigError(f"{source}: coefficients = {value!r}: {err}") from err
    return path


def load_grid(source: str | Path | Mapping[str, Any], *, label: str | None = None) -> Grid:
    """Read and check a grid; resolve every case.

    Parameters
    ----------
    source : str, Path or mapping
        A grid YAML file, or its parsed content.
    label : str, optional
        Name of the file for messages when ``source`` is a mapping (the Snakefile passes
        the config file it read).

    Returns
    -------
    Grid

    Raises
    ------
    ConfigError
        On the first problem, naming the file, the field and what is allowed: an
        unknown key, a value out of range (for the grid or for any case's scene), a
        missing or invalid coefficient file, a snapshot matching no case, two series
        with one name.
    """
    if isinstance(source, Mapping):
        data, where = copy.deepcopy(dict(source)), label or "<grid>"
    else:
        data, where = read_yaml(Path(source)), label or str(source)
    validate(data, "grid", source=where)
    scene = data.get("scene", "demo")
    base = data.get("overrides") or {}
    validate(base, "scene", source=f"{where}: overrides")
    coefficients = data.get("coefficients")
    if coefficients is not None:
        coefficients = resolve_coefficients(coefficients, where)
    names: set[str] = set()
    series = []
    for i, entry in enumerate(data["series"]):
        name = entry["name"]
        at = f"{where}: series[{i}] ({name})"
        if name in names:
            raise ConfigError(f"{at}: name {name!r} is used by an earlier series; series names must differ")
        names.add(name)
        s_over = entry.get("overrides") or {}
        validate(s_over, "scene", source=f"{at}.overrides")
        cases: list[Case] = []
        seen: set[str] = set()
        for k, point in enumerate(_series_points(entry)):
            from granmix.config import deep_merge

            overrides = deep_merge(deep_merge(base, s_over), nest(point))
            text = ", ".join(f"{key} = {value!r}" for key, value in point.items())
            resolved = _resolve(scene, overrides, f"{at} case {k} ({text})")
            cid = case_id(resolved)
            if cid in seen:
                continue
            seen.add(cid)
            cases.append(Case(id=cid, scene=resolved, params=flatten(overrides)))
        snapshots = []
        for k, want in enumerate(entry.get("snapshots") or []):
            match = [c for c in cases if all(_same(c.get(key) if _has(c.scene, key) else None, v) for key, v in want.items())]
            if len(match) != 1:
                text = ", ".join(f"{key} = {value!r}" for key, value in want.items())
                raise ConfigError(
                    f"{at}: snapshots[{k}] ({text}) matches {len(match)} cases of the series; it must match exactly one"
                )
            snapshots.append(match[0].id)
        series.append(Series(name=name, cases=tuple(cases), snapshots=tuple(snapshots)))
    return Grid(
        name=data["grid"],
        source=where,
        scene=scene,
        ranks=int(data.get("ranks", 1)),
        mpi=str(data.get("mpi", "mpiexec")),
        coefficients=coefficients,
        series=tuple(series),
        equilibrium_map=dict(data.get("equilibrium_map") or {}),
    )


def _has(scene: Mapping[str, Any], dotted: str) -> bool:
    try:
        get_field(scene, dotted)
    except (KeyError, TypeError):
        return False
    return True


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return abs(float(a) - float(b)) <= 1e-12 * max(1.0, abs(float(b)))
    return bool(a == b)


# ----------------------------------------------------------------------------- case directory


def write_case(scene: str | Path | Mapping[str, Any], outdir: str | Path, *,
               overrides: Mapping[str, Any] | None = None, expect_id: str | None = None) -> Path:
    """Resolve a scene, write ``case.json`` and render the run directory into ``outdir``.

    Parameters
    ----------
    scene : str, Path or mapping
        Preset name, scene YAML file or mapping (a resolved scene from a grid, say).
    outdir : str or Path
        The case directory (``results/<grid>/cases/<id>``); it is also the LIGGGHTS run
        directory (``docs/run-directory.md``).
    overrides : mapping, optional
        Nested scene fields applied on top.
    expect_id : str, optional
        Refuse to write when the resolved scene's id differs (the directory name of a
        case must be its id).

    Returns
    -------
    Path
        ``outdir``.
    """
    from granmix.scenes import render

    resolved = load_scene(scene, overrides)
    cid = case_id(resolved)
    if expect_id is not None and cid != expect_id:
        raise ConfigError(
            f"{outdir}: the scene given resolves to case id {cid}, not {expect_id}; "
            "the id is a hash of the resolved scene, so the scene or granmix's scene defaults have changed"
        )
    out = Path(outdir)
    render(resolved, out)
    record = {"id": cid, "params": {k: get_field(resolved, k) for k in KEY_FIELDS}, "scene": resolved}
    tmp = out / "case.json.in_progress"
    tmp.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, out / "case.json")
    return out


def read_case(case_dir: str | Path) -> dict[str, Any]:
    """Content of ``<case_dir>/case.json``."""
    path = Path(case_dir) / "case.json"
    try:
        return dict(json.loads(path.read_text()))
    except FileNotFoundError as err:
        raise ConfigError(f"{path}: no such file; is {case_dir} a case directory written by `granmix case`?") from err
    except json.JSONDecodeError as err:
        raise ConfigError(f"{path}: not valid JSON ({err})") from err


def varied_fields(scenes: Sequence[Mapping[str, Any]]) -> list[str]:
    """Dotted fields whose values differ among ``scenes`` (key fields first, then sorted)."""
    flat = [flatten({k: v for k, v in s.items() if k not in ID_EXCLUDED}) for s in scenes]
    keys = sorted(set().union(*flat)) if flat else []
    varied = [k for k in keys if len({json.dumps(_canonical(f.get(k))) for f in flat}) > 1]
    return [k for k in KEY_FIELDS] + [k for k in varied if k not in KEY_FIELDS]


# ----------------------------------------------------------------------------- cost


#: Particle-steps per second on one core (physics brief §4: a 2,300-particle heap filled
#: for 1 s at t_c/20 took 8.4 s on one rank).
PARTICLE_STEPS_PER_CORE_S = 5.0e6
#: Parallel efficiency assumed per rank beyond the first (measured 0.86 on two ranks).
PARALLEL_EFFICIENCY = 0.8
#: Margin on the estimated run time before a scheduler kills the job.
RUNTIME_SAFETY = 2.0
#: Minutes added for start-up, MPI launch and file output.
RUNTIME_OVERHEAD_MIN = 5.0
#: Memory of one LIGGGHTS rank without particles (MB), and per particle (MB; atoms,
#: neighbour lists, ghosts and the contact history together stay below 2 kB).
MEM_BASE_MB_PER_RANK = 300.0
MEM_MB_PER_PARTICLE = 2.0e-3


@dataclass(frozen=True)
class Cost:
    """Size of a case and the resources its simulation asks for.

    Attributes
    ----------
    particles : int
        Particles at the end of the run: fed solid volume over mean particle volume.
    steps : int
        Time steps, duration / dt.
    particle_steps : float
        Work of the run: the heap fills linearly, so on average it holds half its final
        particles: particles * steps / 2.
    core_seconds : float
        particle_steps / PARTICLE_STEPS_PER_CORE_S.
    runtime_min : int
        Wall-time limit for ``ranks`` ranks, minutes (see :func:`estimate_cost`).
    mem_mb : int
        Memory request, MB.
    """

    particles: int
    steps: int
    particle_steps: float
    core_seconds: float
    runtime_min: int
    mem_mb: int


def estimate_cost(scene: Mapping[str, Any], ranks: int = 1, attempt: int = 1) -> Cost:
    """Estimate a heap case's particle count, work, run time and memory.

    particles = phi q T duration * (c_l / v_l + (1 - c_l) / v_s), the fed solid volume
    (packing fraction times the 2D feed rate times the gap times the duration) divided
    among particle volumes ``v = pi d^3 / 6`` in the feed's volume shares; steps =
    duration / dt with dt = t_c / N. The work is ``particles * steps / 2`` particle-steps
    (the heap fills linearly) at 5e6 particle-steps per second per core;

        runtime_min = attempt * (RUNTIME_SAFETY * work / (5e6 * (1 + 0.8 (ranks - 1))) / 60 + 5)
        mem_mb      = 300 * ranks + 2e-3 * particles

    A job resubmitted after hitting its limit (``attempt`` 2, 3, ...) asks for
    proportionally more time and resumes from its newest restart file.

    >>> c = estimate_cost(load_scene("demo"))
    >>> 5000 < c.particles < 12000, c.steps, c.runtime_min
    (True, 100000, 8)
    """
    import math

    sp, geo, feed, con, run = (scene[k] for k in ("species", "geometry", "feed", "contacts", "run"))
    d_s = float(sp["d_s"])
    d_l = float(sp["R_d"]) * d_s
    c_l = float(feed["c_l"])
    v_s, v_l = math.pi / 6.0 * d_s**3, math.pi / 6.0 * d_l**3
    solid = float(feed["packing_fraction"]) * float(feed["q"]) * float(geo["gap"]) * float(run["duration"])
    particles = int(round(solid * (c_l / v_l + (1.0 - c_l) / v_s)))
    dt = float(con["t_c"]) / int(run["steps_per_collision"])
    steps = int(math.ceil(float(run["duration"]) / dt - 1e-9))
    work = 0.5 * particles * steps
    core_s = work / PARTICLE_STEPS_PER_CORE_S
    speedup = 1.0 + PARALLEL_EFFICIENCY * (max(1, ranks) - 1)
    runtime = max(1, attempt) * (RUNTIME_SAFETY * core_s / speedup / 60.0 + RUNTIME_OVERHEAD_MIN)
    mem = MEM_BASE_MB_PER_RANK * max(1, ranks) + MEM_MB_PER_PARTICLE * particles
    return Cost(particles=particles, steps=steps, particle_steps=work, core_seconds=core_s,
                runtime_min=int(math.ceil(runtime)), mem_mb=int(math.ceil(mem)))
