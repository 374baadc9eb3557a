"""The stability battery: short LIGGGHTS heaps of stiff and extreme scenes, measured.

Each :class:`Case` is a tiny-scale heap (the ``tiny`` preset, a fraction of a second
of filling, one rank) with one thing pushed to or past its limit: the time step
``N = t_c / dt``, a ten times shorter collision time, the size and density ratios,
feeds at and near ``c_l = 0`` and ``1``, and gaps at and below the narrowest that
validation allows. Every run is measured by the engine itself
(``templates/heap_stability.liggghts.j2`` samples the indicators every few steps) and
by its log and last dump:

- the largest particle-particle and particle-wall overlap, over the smallest diameter
  present in the scene;
- the kinetic energy (translation and rotation) over the most that gravity and the
  inlet speed can have supplied to the particles present (energy conservation makes
  this ratio at most 1 in any correct run; numerical heating pushes it above);
- the largest particle speed over the free-fall speed from the top of the feed region;
- particles lost by LIGGGHTS or found outside the walls in the last dump;
- neighbour-list dangerous builds;
- the insertion shortfall against the requested feed.

A row passes when every indicator is within :data:`THRESHOLDS`; a run that fails
outright (:class:`granmix.core.errors.SimulationError`) is a failing row carrying the
message, never a crash of the battery.

Scenes below the validation limits must run here, since finding those limits is the
battery's purpose. :func:`resolve_battery_scene` therefore resolves a scene with the
schema checks of :mod:`granmix.scenes.layering` but without its cross-field safety checks
(:func:`granmix.scenes.layering.check_scene`). It is used only for the fixed list of cases of
:func:`battery`; no user-facing command accepts a scene through it.
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.core.errors import ConfigError, SimulationError
from granmix.scenes.geometry import GRAVITY

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = [
    "Case",
    "Indicators",
    "Thresholds",
    "THRESHOLDS",
    "battery",
    "resolve_battery_scene",
    "render_case",
    "read_samples",
    "frame_overlaps",
    "requested_particles",
    "measure_run",
    "judge",
    "run_case",
    "run_battery",
    "mass_ratio",
    "overlap_scale",
    "collision_sweep",
    "propose_limits",
    "limits_text",
    "markdown_table",
    "collision_markdown",
    "thresholds_text",
    "write_tables",
    "read_table",
    "scene_spec",
]

#: File (relative to the run directory) the battery template samples its indicators into.
SAMPLES_FILE = "post/stability.txt"
#: Samples of the indicators per binary collision time (at least one per step).
SAMPLES_PER_COLLISION = 4
#: Preset every battery scene starts from.
BASE_PRESET = "tiny"
#: Run settings shared by every battery scene: 0.4 s of filling, dumps and thermo often
#: enough to see the heap form, one restart file at the end.
BASE_RUN: dict[str, Any] = {"duration": 0.4, "dump_interval": 0.1, "restart_interval": 0.4, "thermo_interval": 0.01}
#: The ``--quick`` subset runs this long instead, s.
QUICK_DURATION = 0.25


@dataclass(frozen=True)
class Thresholds:
    """Pass/fail limits of the battery's indicators.

    Attributes
    ----------
    pair_overlap : float
        Largest particle-particle overlap, as a fraction of the smallest diameter.
    wall_overlap : float
        Largest particle-wall overlap, as a fraction of the smallest diameter.
    energy_ratio : float
        Kinetic energy over its gravity-and-inlet supply; above 1 energy was created.
    speed_ratio : float
        Largest speed over the free-fall speed from the top of the feed region.
    dangerous_builds : int
        Neighbour-list builds in which a particle may have moved past its skin.
    lost : int
        Particles lost by the engine or found outside the walls.
    shortfall : float
        Fraction of the requested feed mass that was not inserted.
    """

    pair_overlap: float = 0.10
    wall_overlap: float = 0.10
    energy_ratio: float = 1.0
    speed_ratio: float = 2.0
    dangerous_builds: int = 0
    lost: int = 0
    shortfall: float = 0.02


#: The limits the battery applies (see docs/stability.md for why these values).
THRESHOLDS = Thresholds()


@dataclass(frozen=True)
class Case:
    """One battery scene.

    Attributes
    ----------
    name : str
        Short stable label, e.g. ``"N8"``.
    group : str
        What the case pushes: ``time step``, ``stiff contacts``, ``ratios``, ``feed``, ``gap``.
    what : str
        One line saying what differs from the base scene.
    spec : dict
        The scene as a user would write it (``{"preset": "tiny", ...}``); the refusal
        test feeds exactly this to :func:`granmix.scenes.layering.load_scene`.
    quick : bool
        Part of the ``--quick`` subset.
    """

    name: str
    group: str
    what: str
    spec: dict[str, Any] = field(default_factory=dict)
    quick: bool = False


def _spec(*, run: Mapping[str, Any] | None = None, **sections: Mapping[str, Any]) -> dict[str, Any]:
    spec: dict[str, Any] = {"preset": BASE_PRESET, "run": {**BASE_RUN, **(run or {})}}
    for key, value in sections.items():
        spec[key] = dict(value)
    return spec


def battery(*, quick: bool = False) -> list[Case]:
    """The battery's cases, in table order.

    Parameters
    ----------
    quick : bool
        Return only the ``--quick`` subset (one safe and one unsafe time step and the
        pure feed), each shortened to :data:`QUICK_DURATION`.

    >>> [c.name for c in battery(quick=True)]
    ['N20', 'N4', 'c_l=1']
    """
    d_s, r_d = 0.002, 1.5
    d_l = r_d * d_s
    cases: list[Case] = []
    for n in (40, 20, 15, 12, 10, 8, 6, 5, 4):
        cases.append(Case(f"N{n}", "time step", f"dt = t_c/{n}", _spec(run={"steps_per_collision": n}), quick=n in (20, 4)))
    for n in (20, 15, 12, 10, 8):
        cases.append(Case(
            f"t_c/10 N{n}", "stiff contacts", f"t_c = 5e-5 s (10x shorter), dt = t_c/{n}, 0.3 s",
            _spec(contacts={"t_c": 5e-5}, run={"steps_per_collision": n, "duration": 0.3, "restart_interval": 0.3}),
        ))
    big = {"gap": 0.013, "feed_length": 0.02}
    ratios: list[tuple[str, str, dict[str, Any], dict[str, Any]]] = [
        ("R_rho=0.1", "R_rho = 0.1 (light large particles)", {"R_rho": 0.1}, {}),
        ("R_rho=10", "R_rho = 10 (heavy large particles)", {"R_rho": 10.0}, {}),
        ("R_d=3", "R_d = 3 (d_l = 6 mm), gap 13 mm", {"R_d": 3.0}, big),
        ("R_d=3 R_rho=0.1", "R_d = 3 and R_rho = 0.1, gap 13 mm", {"R_d": 3.0, "R_rho": 0.1}, big),
        ("R_d=3 R_rho=10", "R_d = 3 and R_rho = 10 (mass ratio 270), gap 13 mm", {"R_d": 3.0, "R_rho": 10.0}, big),
    ]
    for name, what, species, geometry in ratios:
        cases.append(Case(name, "ratios", what, _spec(species=species, geometry=geometry)))
    # The heavy-on-light contacts of the extreme ratios, stiffened by a shorter t_c (same N).
    for name, what, species, geometry, t_c in (
        ("R_rho=10 t_c/2", "R_rho = 10, t_c = 2.5e-4 s", {"R_rho": 10.0}, {}, 2.5e-4),
        ("R_d=3 t_c/2", "R_d = 3, t_c = 2.5e-4 s, gap 13 mm", {"R_d": 3.0}, big, 2.5e-4),
        ("R_d=3 t_c/5", "R_d = 3, t_c = 1e-4 s, gap 13 mm", {"R_d": 3.0}, big, 1e-4),
        ("R_d=3 R_rho=10 t_c/5", "R_d = 3, R_rho = 10, t_c = 1e-4 s, gap 13 mm", {"R_d": 3.0, "R_rho": 10.0}, big, 1e-4),
        ("R_d=3 R_rho=10 t_c/10", "R_d = 3, R_rho = 10, t_c = 5e-5 s, gap 13 mm, 0.3 s", {"R_d": 3.0, "R_rho": 10.0}, big, 5e-5),
    ):
        run = {"duration": 0.3, "restart_interval": 0.3} if t_c < 1e-4 else {}
        cases.append(Case(name, "ratios", what, _spec(species=species, geometry=geometry, contacts={"t_c": t_c}, run=run)))
    # Design points of the workflow's grids: the demo's sinking anchor and heaviest corner,
    # and the paper grid's heaviest corner at the t_c its overlap needs.
    mid = {"gap": 0.009, "feed_length": 0.02}
    for name, what, species, geometry, t_c in (
        ("R_rho=2", "R_rho = 2 (the demo's near-mixed anchor)", {"R_rho": 2.0}, {}, 5e-4),
        ("R_rho=3", "R_rho = 3 (the demo's sinking anchor)", {"R_rho": 3.0}, {}, 5e-4),
        ("R_rho=4", "R_rho = 4 (a demo point)", {"R_rho": 4.0}, {}, 5e-4),
        ("R_d=2", "R_d = 2 (a demo point), gap 9 mm", {"R_d": 2.0}, mid, 5e-4),
        ("R_d=2 R_rho=2", "R_d = 2, R_rho = 2 (a demo point), gap 9 mm", {"R_d": 2.0, "R_rho": 2.0}, mid, 5e-4),
        ("R_d=2 R_rho=3", "R_d = 2, R_rho = 3 (a demo point), gap 9 mm", {"R_d": 2.0, "R_rho": 3.0}, mid, 5e-4),
        ("R_d=2 R_rho=4", "R_d = 2, R_rho = 4 (the demo's heaviest point), gap 9 mm", {"R_d": 2.0, "R_rho": 4.0}, mid, 5e-4),
        ("R_d=2 R_rho=4 t_c/2", "R_d = 2, R_rho = 4, t_c = 2.5e-4 s, gap 9 mm", {"R_d": 2.0, "R_rho": 4.0}, mid, 2.5e-4),
        ("R_d=3 R_rho=5 t_c/5", "R_d = 3, R_rho = 5 (the paper grid's heaviest point), t_c = 1e-4 s, gap 13 mm",
         {"R_d": 3.0, "R_rho": 5.0}, big, 1e-4),
    ):
        cases.append(Case(name, "ratios", what, _spec(species=species, geometry=geometry, contacts={"t_c": t_c})))
    # The largest mass ratio again, with twice as many steps per collision.
    for name, what, t_c, run in (
        ("R_d=3 R_rho=10 t_c/5 N40", "R_d = 3, R_rho = 10, t_c = 1e-4 s, dt = t_c/40, gap 13 mm", 1e-4, {}),
        ("R_d=3 R_rho=10 t_c/10 N40", "R_d = 3, R_rho = 10, t_c = 5e-5 s, dt = t_c/40, gap 13 mm, 0.3 s", 5e-5,
         {"duration": 0.3, "restart_interval": 0.3}),
    ):
        cases.append(Case(name, "ratios", what, _spec(species={"R_d": 3.0, "R_rho": 10.0}, geometry=big, contacts={"t_c": t_c},
                                                          run={"steps_per_collision": 40, **run})))
    for c_l in (0.0, 0.02, 0.98, 1.0):
        cases.append(Case(f"c_l={c_l:g}", "feed", f"feed c_l = {c_l:g}", _spec(feed={"c_l": c_l}), quick=c_l == 1.0))
    for ratio in (2.0, 1.5, 1.2, 1.05):
        gap = round(ratio * d_l, 6)
        cases.append(Case(
            f"gap={ratio:g}d_l", "gap", f"gap = {gap * 1e3:g} mm = {ratio:g} d_l",
            _spec(geometry={"gap": gap}),
        ))
    if quick:
        cases = [
            Case(c.name, c.group, c.what, _spec(**{k: v for k, v in c.spec.items() if k not in ("preset", "run")},
                                                  run={**c.spec["run"], "duration": QUICK_DURATION, "restart_interval": QUICK_DURATION}), True)
            for c in cases if c.quick
        ]
    return cases


def resolve_battery_scene(spec: Mapping[str, Any]) -> dict[str, Any]:
    """Resolve a battery scene: schema defaults, preset, fields, schema checks only.

    Unlike :func:`granmix.scenes.layering.load_scene` this skips the cross-field safety checks
    (:func:`granmix.scenes.layering.check_scene`), so that scenes beyond the validation limits
    can be measured. Only the battery's own cases come through here.

    Parameters
    ----------
    spec : mapping
        A scene as a user would write it, optionally naming a ``preset``.
    """
    from granmix.scenes.layering import PRESET_DIR, PRESETS
    from granmix.core.schema import deep_merge, load_schema, read_yaml, schema_defaults, validate

    label = "stability battery scene"
    validate(spec, "scene", source=label)
    scene = schema_defaults(load_schema("scene"))
    if "preset" in spec:
        if spec["preset"] not in PRESETS:  # pragma: no cover - the schema's enum refuses it first
            raise ConfigError(f"{label}: preset = {spec['preset']!r}: must be one of {', '.join(PRESETS)}")
        path = PRESET_DIR / f"{spec['preset']}.yaml"
        preset = read_yaml(path)
        validate(preset, "scene", source=str(path))
        scene = deep_merge(scene, preset)
    scene = deep_merge(scene, spec)
    scene.pop("preset", None)
    validate(scene, "scene", source=label)
    return scene


def _stability_context(scene: Mapping[str, Any], derived: Mapping[str, Any]) -> dict[str, Any]:
    """Constants the battery template needs, computed here (templates do no arithmetic)."""
    angle = math.radians(scene["geometry"]["bottom_angle"])
    every = max(1, scene["run"]["steps_per_collision"] // SAMPLES_PER_COLLISION)
    return {
        "every": every,
        "file": SAMPLES_FILE,
        "width": scene["geometry"]["width"],
        "gap": scene["geometry"]["gap"],
        "cos_angle": math.cos(angle),
        "sin_angle": math.sin(angle),
        "inlet_speed_sq": scene["feed"]["inlet_speed"] ** 2,
        "two_g": 2.0 * GRAVITY,
        "z_top": derived["geometry"]["feed_hi"][2],
    }


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".in_progress")
    tmp.write_text(text)
    os.replace(tmp, path)


def render_case(case: Case, outdir: str | Path) -> Path:
    """Write the run directory of a battery case (``docs/run-directory.md`` layout).

    The input is ``templates/heap_stability.liggghts.j2``: the heap plus the battery's
    samplers. The dump interval is rounded to a multiple of the sampling interval so
    that the last dump and the last sample fall on the same step.
    """
    import yaml

    from granmix.scenes.geometry import write_bottom_stl
    from granmix.scenes.heap import derive, heap_geometry_from
    from granmix.scenes.engine import render_input

    scene = resolve_battery_scene(case.spec)
    derived = derive(scene)
    derived["template"] = "heap_stability.liggghts.j2"
    derived["stability"] = _stability_context(scene, derived)
    every = derived["stability"]["every"]
    derived["dump_every"] = max(every, round(derived["dump_every"] / every) * every)
    derived["dump_interval"] = derived["dump_every"] * derived["dt"]
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    write_bottom_stl(heap_geometry_from(derived), out / "meshes" / "bottom.stl")
    for sub in ("post", "restart"):
        (out / sub).mkdir(exist_ok=True)
    _write_atomic(out / "in.liggghts", render_input(scene, derived))
    _write_atomic(out / "scene.json", json.dumps({"scene": scene, "derived": derived, "battery_case": asdict(case)}, indent=1))
    _write_atomic(out / "scene.yaml", yaml.safe_dump(scene, sort_keys=False))
    return out


# ----------------------------------------------------------------------------- measuring

_TOTAL = re.compile(r"a total of (\d+) particle templates \(mass (\S+)\) inserted so far")
_INSERTED = re.compile(r"inserted (\d+) particle templates \(mass (\S+)\) at step (\d+)")
_DANGEROUS = re.compile(r"^Dangerous builds = (\d+)", re.M)
_LOST = re.compile(r"Lost atoms: original (\d+) current (\d+)")
_THERMO = re.compile(r"^\s*(\d+)\s+(\d+)\s+(\S+)\s+(\S+)\s*$")
#: Columns of the samples file, in the order of the template's ``fix ave/time``.
SAMPLE_COLUMNS: tuple[str, ...] = (
    "step", "pair", "wall_x0", "wall_x1", "wall_y0", "wall_y1", "wall_bottom", "speed_ratio", "ke", "mass", "mass_z",
)
WALLS: tuple[str, ...] = ("wall_x0", "wall_x1", "wall_y0", "wall_y1", "wall_bottom")


def read_samples(path: str | Path) -> np.ndarray:
    """The battery template's samples as an (M, 11) array in :data:`SAMPLE_COLUMNS` order.

    Reductions over no particles (before the first insertion) come out of LIGGGHTS as
    -1e20; they are returned as NaN. Lines that are not complete rows (a run killed
    while writing) are skipped.
    """
    rows = []
    p = Path(path)
    if not p.exists():
        return np.empty((0, len(SAMPLE_COLUMNS)))
    with p.open(errors="replace") as fh:
        for line in fh:
            if line.startswith("#"):
                continue
            parts = line.split()
            if len(parts) != len(SAMPLE_COLUMNS):
                continue
            try:
                rows.append([float(v) for v in parts])
            except ValueError:
                continue
    data = np.array(rows, dtype=float).reshape(-1, len(SAMPLE_COLUMNS))
    data[data < -1e19] = np.nan
    return data


def frame_overlaps(
    positions: np.ndarray, radii: np.ndarray, *, width: float, gap: float, angle_deg: float,
) -> tuple[float, float]:
    """Largest pair and wall overlap of one frame, from positions alone, m.

    An independent check of the engine's samplers: nearest pairs from a k-d tree,
    walls from the heap geometry (x = 0, x = W, y = 0, y = T, bottom
    ``z = (W - x) tan(theta)``).

    Parameters
    ----------
    positions : (N, 3) ndarray
        Particle centres, m.
    radii : (N,) ndarray
        Particle radii, m.
    width, gap : float
        Heap width and gap, m.
    angle_deg : float
        Bottom angle, degrees.

    Returns
    -------
    (float, float)
        Largest pair overlap and largest wall overlap, m (0 when nothing touches).

    >>> pos = np.array([[0.01, 0.002, 0.05], [0.01195, 0.002, 0.05]])
    >>> pair, wall = frame_overlaps(pos, np.array([0.001, 0.001]), width=0.06, gap=0.007, angle_deg=0)
    >>> round(pair * 1e6, 3), round(wall * 1e6, 3)
    (50.0, 0.0)
    """
    from scipy.spatial import cKDTree

    pos = np.asarray(positions, dtype=float)
    rad = np.asarray(radii, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3 or rad.shape != (pos.shape[0],):
        raise ValueError(f"positions must be (N, 3) and radii (N,); got {pos.shape} and {rad.shape}")
    pair = 0.0
    if len(pos) > 1:
        pairs = cKDTree(pos).query_pairs(r=2.0 * float(rad.max()), output_type="ndarray")
        if len(pairs):
            dist = np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)
            pair = max(0.0, float(np.max(rad[pairs[:, 0]] + rad[pairs[:, 1]] - dist)))
    wall = 0.0
    if len(pos):
        theta = math.radians(angle_deg)
        x, y, z = pos.T
        dist_bottom = z * math.cos(theta) - (width - x) * math.sin(theta)
        walls = np.stack([x, width - x, y, gap - y, dist_bottom])
        wall = max(0.0, float(np.max(rad - walls)))
    return pair, wall


@dataclass
class Indicators:
    """What one battery run measured (NaN where the run produced no data)."""

    steps_done: int = 0
    particles: int = 0
    inserted: int = 0
    pair_overlap: float = math.nan
    wall_overlap: float = math.nan
    worst_wall: str = ""
    energy_ratio: float = math.nan
    speed_ratio: float = math.nan
    dangerous_builds: int = 0
    lost: int = 0
    outside: int = 0
    shortfall: float = math.nan
    mass_shortfall: float = math.nan
    last_dump_pair_overlap: float = math.nan
    last_dump_wall_overlap: float = math.nan


def requested_particles(derived: Mapping[str, Any], last_insert_step: int) -> float:
    """Number of particles the feed asked for up to ``last_insert_step``.

    ``fix insert/rate/region`` turns the mass rate into a number of particles per event
    with the distribution's expected particle mass, ``1 / sum(w_i / m_i)`` over the
    templates' mass fractions ``w_i`` and masses ``m_i``, and then draws each particle's
    template at random. The number is therefore what the engine controls; the inserted
    mass also carries the random draw of the composition (large when a few heavy
    particles make much of the mass), so the battery's shortfall is counted in particles.
    """
    from granmix.scenes.engine import sphere_mass

    if last_insert_step < 0:
        return 0.0
    inverse = sum(t["mass_fraction"] / sphere_mass(2.0 * t["radius"], s["density"]) for s in derived["species"] for t in s["templates"])
    k = derived["insert_every"]
    events = (last_insert_step - 1) // k + 1
    return float(derived["feed_mass_rate"] * k * derived["dt"] * inverse * events)


def measure_run(rundir: str | Path) -> Indicators:
    """Read a battery run's samples, log and last dump into :class:`Indicators`.

    Works on finished and on failed runs (with whatever they wrote). Overlaps are
    fractions of the smallest diameter in the scene; the energy ratio is
    ``KE / (M (v0^2/2 + g z_top) - g sum(m z))`` at each sample, maximised over time.
    """
    from granmix.measure.dumps import dump_files, read_frames
    from granmix.runs.runner import expected_inserted_mass
    from granmix.runs.rundir import load_run

    out = Path(rundir)
    scene, derived = load_run(out)
    ind = Indicators()
    d_min = derived["d_min"]
    samples = read_samples(out / SAMPLES_FILE)
    if len(samples):
        col = {name: samples[:, k] for k, name in enumerate(SAMPLE_COLUMNS)}
        ind.steps_done = int(col["step"][-1])
        if np.isfinite(col["pair"]).any():
            ind.pair_overlap = max(0.0, float(np.nanmax(col["pair"]))) / d_min
        walls = np.stack([col[w] for w in WALLS])
        if np.isfinite(walls).any():
            worst = np.nanmax(walls, axis=1)
            ind.wall_overlap = max(0.0, float(np.nanmax(worst))) / d_min
            ind.worst_wall = WALLS[int(np.nanargmax(worst))].removeprefix("wall_")
        if np.isfinite(col["speed_ratio"]).any():
            ind.speed_ratio = float(np.nanmax(col["speed_ratio"]))
        s = derived["stability"]
        supply = col["mass"] * (0.5 * s["inlet_speed_sq"] + GRAVITY * s["z_top"]) - GRAVITY * col["mass_z"]
        ok = (col["mass"] > 0) & (supply > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(ok, col["ke"] / np.where(ok, supply, 1.0), np.nan)
        if (~np.isfinite(col["ke"]) & (col["mass"] > 0)).any():
            ind.energy_ratio = math.inf
        elif np.isfinite(ratio).any():
            ind.energy_ratio = float(np.nanmax(ratio))
    log = (out / "log.liggghts").read_text(errors="replace") if (out / "log.liggghts").exists() else ""
    totals = _TOTAL.findall(log)
    inserted_mass = 0.0
    if totals:
        ind.inserted, inserted_mass = int(totals[-1][0]), float(totals[-1][1])
    events = _INSERTED.findall(log)
    last_insert = int(events[-1][2]) if events else -1
    expected = expected_inserted_mass(derived, last_insert)
    ind.mass_shortfall = max(0.0, 1.0 - inserted_mass / expected) if expected > 0 else math.nan
    requested = requested_particles(derived, last_insert)
    ind.shortfall = max(0.0, 1.0 - ind.inserted / requested) if requested > 0 else math.nan
    ind.dangerous_builds = sum(int(v) for v in _DANGEROUS.findall(log))
    lost = _LOST.findall(log)
    if lost:
        ind.lost = int(lost[-1][0]) - int(lost[-1][1])
    thermo = [m for m in (_THERMO.match(line) for line in log.splitlines()) if m]
    if thermo:
        ind.particles = int(thermo[-1].group(2))
        ind.steps_done = max(ind.steps_done, int(thermo[-1].group(1)))
    dumps = dump_files(out)
    if dumps:
        frame = None
        for frame in read_frames(dumps[-1]):
            pass
        if frame is not None and len(frame):
            types = frame["type"].astype(int)
            if "radius" in frame:
                radii = frame["radius"]
            else:
                diameter = {int(t): v["diameter"] for t, v in derived["types"].items()}
                radii = np.array([0.5 * diameter[t] for t in types])
            pos = np.column_stack([frame["x"], frame["y"], frame["z"]])
            geo = scene["geometry"]
            pair, wall = frame_overlaps(pos, radii, width=geo["width"], gap=geo["gap"], angle_deg=geo["bottom_angle"])
            ind.last_dump_pair_overlap, ind.last_dump_wall_overlap = pair / d_min, wall / d_min
            theta = math.radians(geo["bottom_angle"])
            x, y, z = pos.T
            beyond = (x < 0) | (x > geo["width"]) | (y < 0) | (y > geo["gap"]) | (z * math.cos(theta) - (geo["width"] - x) * math.sin(theta) < 0)
            ind.outside = int(beyond.sum())
    return ind


def judge(ind: Indicators, error: str | None = None, thresholds: Thresholds = THRESHOLDS) -> list[str]:
    """Reasons a row fails (empty when it passes).

    Parameters
    ----------
    ind : Indicators
        The measurements.
    error : str, optional
        The first line of a :class:`~granmix.core.errors.SimulationError`, if the run failed.
    thresholds : Thresholds
        The limits.
    """
    t = thresholds
    reasons = []
    if error:
        reasons.append("run failed")

    def over(value: float, limit: float) -> bool:
        return not math.isnan(value) and value > limit

    if over(ind.pair_overlap, t.pair_overlap):
        reasons.append(f"pair overlap {ind.pair_overlap:.1%} > {t.pair_overlap:.0%}")
    if over(ind.wall_overlap, t.wall_overlap):
        reasons.append(f"wall overlap {ind.wall_overlap:.1%} > {t.wall_overlap:.0%}")
    if over(ind.energy_ratio, t.energy_ratio):
        reasons.append(f"energy ratio {ind.energy_ratio:.3g} > {t.energy_ratio:g}")
    if over(ind.speed_ratio, t.speed_ratio):
        reasons.append(f"speed ratio {ind.speed_ratio:.3g} > {t.speed_ratio:g}")
    if ind.dangerous_builds > t.dangerous_builds:
        reasons.append(f"{ind.dangerous_builds} dangerous builds")
    if ind.lost + ind.outside > t.lost:
        reasons.append(f"{ind.lost} lost, {ind.outside} outside the walls")
    if over(ind.shortfall, t.shortfall):
        reasons.append(f"feed {ind.shortfall:.1%} short")
    return reasons


def verdict_of(reasons: list[str]) -> str:
    """``pass`` without reasons; ``warn`` when every reason is an overlap; else ``fail``.

    Deep overlaps alone come from soft contacts between particles of very different
    mass: the run stays stable and a shorter ``t_c`` cures them, so validation warns
    (:class:`~granmix.core.errors.SoftContactWarning`). Everything else (a failed run,
    created energy, thrown particles, dangerous builds, lost particles, a short feed) is
    unsafe and validation refuses it.
    """
    if not reasons:
        return "pass"
    return "warn" if all("overlap" in r for r in reasons) else "fail"


def _first_line(err: BaseException) -> str:
    text = str(err).split("\n--- last lines", 1)[0].strip()
    return " ".join(text.split())


def run_case(case: Case, workdir: str | Path, *, liggghts: str = "liggghts", thresholds: Thresholds = THRESHOLDS) -> dict[str, Any]:
    """Render, run and measure one case; return its table row.

    A :class:`~granmix.core.errors.SimulationError` becomes a failing row with its message.
    """
    from granmix.runs.runner import run
    from granmix.runs.rundir import load_run

    out = render_case(case, Path(workdir) / _slug(case.name))
    scene, derived = load_run(out)
    error = None
    t0 = time.monotonic()
    try:
        run(out, liggghts=liggghts, progress=False)
    except SimulationError as err:
        message = _first_line(err)
        error = message.replace(str(out) + ": ", "")
    wall = time.monotonic() - t0
    ind = measure_run(out)
    # The runner's check of the inserted *mass* also sees the random composition of the
    # feed; when the run itself finished, the battery judges the feed by particle count.
    mass_check_only = error is not None and error.startswith("the feed fell short") and ind.steps_done >= derived["steps_total"]
    reasons = judge(ind, None if mass_check_only else error, thresholds)
    sp = scene["species"]
    d_max = derived["d_max"]
    return {
        "case": case.name,
        "group": case.group,
        "what": case.what,
        "N": scene["run"]["steps_per_collision"],
        "t_c_s": scene["contacts"]["t_c"],
        "dt_s": derived["dt"],
        "R_d": sp["R_d"],
        "R_rho": sp["R_rho"],
        "c_l": scene["feed"]["c_l"],
        "gap_over_d_max": scene["geometry"]["gap"] / d_max,
        "mass_ratio": mass_ratio(scene),
        "overlap_scale": overlap_scale(scene),
        "duration_s": scene["run"]["duration"],
        "steps": derived["steps_total"],
        "steps_done": ind.steps_done,
        "particles": ind.particles,
        "inserted": ind.inserted,
        "pair_overlap": ind.pair_overlap,
        "wall_overlap": ind.wall_overlap,
        "worst_wall": ind.worst_wall,
        "last_dump_pair_overlap": ind.last_dump_pair_overlap,
        "last_dump_wall_overlap": ind.last_dump_wall_overlap,
        "energy_ratio": ind.energy_ratio,
        "speed_ratio": ind.speed_ratio,
        "dangerous_builds": ind.dangerous_builds,
        "lost": ind.lost,
        "outside": ind.outside,
        "shortfall": ind.shortfall,
        "mass_shortfall": ind.mass_shortfall,
        "wall_time_s": wall,
        "verdict": verdict_of(reasons),
        "reasons": "; ".join(reasons),
        "error": error or "",
        "scene": json.dumps(case.spec, sort_keys=True),
    }


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def run_battery(
    cases: Sequence[Case],
    workdir: str | Path,
    *,
    liggghts: str = "liggghts",
    thresholds: Thresholds = THRESHOLDS,
    progress: Any = None,
) -> "pd.DataFrame":
    """Run every case in turn (one rank each) and return the table.

    Parameters
    ----------
    cases : sequence of Case
        Usually :func:`battery`.
    workdir : str or Path
        Directory for the run directories (one per case).
    liggghts : str
        LIGGGHTS executable.
    thresholds : Thresholds
        Pass/fail limits.
    progress : callable, optional
        Called with each finished row (e.g. to print it).
    """
    import pandas as pd

    rows = []
    for case in cases:
        row = run_case(case, workdir, liggghts=liggghts, thresholds=thresholds)
        rows.append(row)
        if progress is not None:
            progress(row)
    return pd.DataFrame(rows)


# ----------------------------------------------------------------------------- binary collisions

#: Time steps and contact phases of :func:`collision_sweep`.
COLLISION_STEPS: tuple[int, ...] = (8, 10, 12, 15, 20, 40)
COLLISION_PHASES = 8
COLLISION_PAIRS: tuple[tuple[str, str], ...] = (("small", "small"), ("small", "wall"))


def collision_sweep(
    *, steps: Sequence[int] = COLLISION_STEPS, phases: int = COLLISION_PHASES, liggghts: str = "liggghts",
) -> "pd.DataFrame":
    """Worst contact-duration and restitution error of binary collisions in LIGGGHTS against ``N``.

    For each ``N = t_c / dt`` and type pair of the ``tiny`` scene, ``phases`` head-on
    collisions are run (:func:`granmix.scenes.collision.measure_collision`) whose first contact
    falls at evenly spaced fractions of a time step (the approach speed, about
    0.1 m/s, is tuned for that); the largest relative errors are kept.

    Returns
    -------
    pandas.DataFrame
        One row per ``(N, pair)``: ``t_c_error`` and ``restitution_error`` (signed,
        the largest in magnitude over the phases).
    """
    import pandas as pd

    from granmix.scenes.layering import load_scene
    from granmix.scenes.collision import measure_collision

    scene = load_scene(BASE_PRESET)
    diameter = {"small": scene["species"]["d_s"], "large": scene["species"]["d_s"] * scene["species"]["R_d"]}
    rows = []
    for n in steps:
        dt = scene["contacts"]["t_c"] / n
        for pair in COLLISION_PAIRS:
            gap0 = 0.2 * 0.5 * diameter[pair[0]]  # measure_collision's initial gap
            base = round(gap0 / (0.1 * dt))
            worst_t, worst_e = 0.0, 0.0
            for k in range(phases):
                speed = gap0 / ((base + k / phases) * dt)
                r = measure_collision(scene, pair, steps_per_collision=n, speed=speed, liggghts=liggghts)
                worst_t = max(worst_t, r.t_c_error, key=abs)
                worst_e = max(worst_e, r.restitution_error, key=abs)
            rows.append({"N": n, "pair": "-".join(pair), "phases": phases, "t_c_error": worst_t, "restitution_error": worst_e})
    return pd.DataFrame(rows)


def collision_markdown(table: "pd.DataFrame") -> str:
    """The collision sweep as a Markdown table (errors in %)."""
    lines = ["| N | pair | phases | worst t_c error % | worst restitution error % |", "| --- | --- | --- | --- | --- |"]
    for r in table.to_dict("records"):
        lines.append(f"| {r['N']} | {r['pair']} | {r['phases']} | {100 * r['t_c_error']:+.2f} | {100 * r['restitution_error']:+.2f} |")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- limits

def propose_limits(table: "pd.DataFrame") -> dict[str, Any]:
    """Validation limits that refuse every failing row, read off the battery table.

    Taken in turn, each limit explains the failures the previous ones leave:

    - ``min_steps``: the smallest ``N`` such that every time-step and stiff-contact row
      with at least that ``N`` passed; ``first_unsafe_steps`` is the largest ``N`` that
      failed (``first_unsafe_case`` and its reasons are cited).
    - ``max_mass_ratio``: among the rows with ``N >= min_steps`` (gap rows aside), the
      largest :func:`mass_ratio` that passed below the smallest one that failed for a
      reason other than overlap (overlaps a shorter ``t_c`` cures).
    - ``max_overlap_scale``: among the rows left (mass ratio within its limit), the
      largest :func:`overlap_scale` that passed below the smallest one that failed.
    - ``narrowest_safe_gap`` and ``widest_unsafe_gap``: ``gap / d_max`` of the gap rows.

    Returns
    -------
    dict
        Plain data; an entry is None where the table gives no value.
    """
    rows = table.to_dict("records")
    out: dict[str, Any] = {key: None for key in (
        "min_steps", "first_unsafe_steps", "first_unsafe_case", "first_unsafe_reasons",
        "max_overlap_scale", "max_overlap_scale_case", "min_unsafe_overlap_scale", "min_unsafe_overlap_scale_case",
        "min_unsafe_overlap_scale_reasons", "max_mass_ratio", "max_mass_ratio_case", "min_unsafe_mass_ratio",
        "min_unsafe_mass_ratio_case", "min_unsafe_mass_ratio_reasons", "narrowest_safe_gap", "widest_unsafe_gap",
        "widest_unsafe_gap_reasons")}
    stepped = [r for r in rows if r["group"] in ("time step", "stiff contacts")]
    candidates = sorted({int(r["N"]) for r in stepped}, reverse=True)
    for n in candidates:
        if all(r["verdict"] == "pass" for r in stepped if int(r["N"]) >= n):
            out["min_steps"] = n
    if out["min_steps"] is None:
        return out
    unsafe = [r for r in stepped if int(r["N"]) < out["min_steps"] and r["verdict"] != "pass"]
    if unsafe:
        worst = max(unsafe, key=lambda r: (int(r["N"]), float(r["t_c_s"])))
        out.update(first_unsafe_steps=int(worst["N"]), first_unsafe_case=worst["case"], first_unsafe_reasons=worst["reasons"])
    resolved = [r for r in rows if int(r["N"]) >= out["min_steps"] and r["group"] != "gap"]

    def bracket(rows_in: list[dict[str, Any]], key: str, fails: list[dict[str, Any]]) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
        bad = min(fails, key=lambda r: float(r[key])) if fails else None
        ok = [r for r in rows_in if r["verdict"] == "pass" and (bad is None or float(r[key]) < float(bad[key]))]
        return (max(ok, key=lambda r: float(r[key])) if ok else None), bad

    # Mass ratio first, from the failures that are not overlaps (a shorter t_c cures those).
    good, bad = bracket(resolved, "mass_ratio", [r for r in resolved if r["verdict"] != "pass" and "overlap" not in r["reasons"]])
    if good is not None:
        out.update(max_mass_ratio=float(good["mass_ratio"]), max_mass_ratio_case=good["case"])
    if bad is not None:
        out.update(min_unsafe_mass_ratio=float(bad["mass_ratio"]), min_unsafe_mass_ratio_case=bad["case"],
                   min_unsafe_mass_ratio_reasons=bad["reasons"])
    limit = out["max_mass_ratio"]
    left = [r for r in resolved if limit is None or float(r["mass_ratio"]) <= limit]
    good, bad = bracket(left, "overlap_scale", [r for r in left if r["verdict"] != "pass"])
    if good is not None:
        out.update(max_overlap_scale=float(good["overlap_scale"]), max_overlap_scale_case=good["case"])
    if bad is not None:
        out.update(min_unsafe_overlap_scale=float(bad["overlap_scale"]), min_unsafe_overlap_scale_case=bad["case"],
                   min_unsafe_overlap_scale_reasons=bad["reasons"])
    gaps = [r for r in rows if r["group"] == "gap"]
    safe = [float(r["gap_over_d_max"]) for r in gaps if r["verdict"] == "pass"]
    failing = [r for r in gaps if r["verdict"] != "pass"]
    out["narrowest_safe_gap"] = min(safe) if safe else None
    if failing:
        widest = max(failing, key=lambda r: float(r["gap_over_d_max"]))
        out.update(widest_unsafe_gap=float(widest["gap_over_d_max"]), widest_unsafe_gap_reasons=widest["reasons"])
    return out


def limits_text(limits: Mapping[str, Any]) -> str:
    """The proposed limits as Markdown bullet points."""
    lines = []
    if limits["min_steps"] is not None:
        text = f"- time step: N = t_c/dt >= {limits['min_steps']}"
        if limits["first_unsafe_steps"] is not None:
            text += f" (N = {limits['first_unsafe_steps']} failed in {limits['first_unsafe_case']}: {limits['first_unsafe_reasons']})"
        lines.append(text)
    if limits["max_mass_ratio"] is not None:
        text = f"- mass ratio heaviest/lightest <= {limits['max_mass_ratio']:.4g} (largest that passed: {limits['max_mass_ratio_case']})"
        if limits["min_unsafe_mass_ratio"] is not None:
            text += (f"; the smallest that failed was {limits['min_unsafe_mass_ratio']:.4g} "
                     f"({limits['min_unsafe_mass_ratio_case']}: {limits['min_unsafe_mass_ratio_reasons']})")
        lines.append(text)
    if limits["max_overlap_scale"] is not None:
        text = f"- overlap scale <= {limits['max_overlap_scale']:.3g} (largest that passed: {limits['max_overlap_scale_case']})"
        if limits["min_unsafe_overlap_scale"] is not None:
            text += (f"; the smallest that failed was {limits['min_unsafe_overlap_scale']:.3g} "
                     f"({limits['min_unsafe_overlap_scale_case']}: {limits['min_unsafe_overlap_scale_reasons']})")
        lines.append(text)
    if limits["narrowest_safe_gap"] is not None:
        text = f"- gap: no instability down to {limits['narrowest_safe_gap']:.3g} largest diameters"
        if limits["widest_unsafe_gap"] is not None:
            text += f"; {limits['widest_unsafe_gap']:.3g} failed: {limits['widest_unsafe_gap_reasons']}"
        lines.append(text)
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- tables

def _pct(value: float) -> str:
    return "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{100 * value:.2f}"


def _num(value: float, fmt: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return format(value, fmt)


def markdown_table(table: "pd.DataFrame") -> str:
    """The battery table in Markdown, as docs/stability.md shows it.

    Overlaps are in % of the smallest diameter; ``E ratio`` is the kinetic energy over
    its supply, ``v ratio`` the speed over the free-fall speed; ``lost`` counts lost and
    outside particles; ``short`` the feed shortfall in %.
    """
    head = ("case", "what", "N", "particles", "pair ovl %", "wall ovl %", "E ratio", "v ratio",
            "dang.", "lost", "short %", "wall s", "verdict")
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(" --- " for _ in head) + "|"]
    for r in table.to_dict("records"):
        verdict = r["verdict"] if not r["reasons"] else f"{r['verdict']}: {r['reasons']}"
        if r["error"]:
            verdict += f" ({'runner: ' if r['verdict'] == 'pass' else ''}{r['error']})"
        cells = [
            r["case"], r["what"], str(r["N"]), str(r["particles"]),
            _pct(r["pair_overlap"]), _pct(r["wall_overlap"]) + (f" ({r['worst_wall']})" if r["worst_wall"] else ""),
            _num(r["energy_ratio"], ".3f"), _num(r["speed_ratio"], ".2f"),
            str(r["dangerous_builds"]), str(int(r["lost"]) + int(r["outside"])), _pct(r["shortfall"]),
            f"{r['wall_time_s']:.1f}", verdict.replace("|", "/"),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def thresholds_text(thresholds: Thresholds = THRESHOLDS) -> str:
    """One line per threshold, for the markdown output."""
    t = thresholds
    return "\n".join([
        f"- largest pair overlap <= {t.pair_overlap:.0%} of the smallest diameter",
        f"- largest wall overlap <= {t.wall_overlap:.0%} of the smallest diameter",
        f"- kinetic energy <= {t.energy_ratio:g} x what gravity and the inlet can have supplied",
        f"- largest speed <= {t.speed_ratio:g} x the free-fall speed from the top of the feed region",
        f"- dangerous neighbour-list builds <= {t.dangerous_builds}",
        f"- particles lost or outside the walls <= {t.lost}",
        f"- feed shortfall (particles placed against requested) <= {t.shortfall:.0%}",
        "- the run finishes without a LIGGGHTS error",
    ]) + "\n"


def write_tables(
    table: "pd.DataFrame",
    outdir: str | Path,
    *,
    command: str,
    collisions: "pd.DataFrame | None" = None,
    thresholds: Thresholds = THRESHOLDS,
) -> list[Path]:
    """Write ``battery.csv``, ``collisions.csv`` (if given) and ``battery.md``; return the paths.

    Files are written atomically. The Markdown is made from the CSV files as written,
    so both show the same rounded figures.
    """
    import pandas as pd

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out / "battery.csv", out / "battery.md"
    _write_atomic(csv_path, table.to_csv(index=False, float_format="%.6g"))
    table = read_table(csv_path)
    paths = [csv_path]
    text = (
        "# Stability battery\n\n"
        f"Produced by `{command}`.\n\n"
        "Thresholds:\n\n" + thresholds_text(thresholds) + "\n" + markdown_table(table)
        + "\nProposed validation limits:\n\n" + limits_text(propose_limits(table))
    )
    if collisions is not None:
        col_path = out / "collisions.csv"
        _write_atomic(col_path, collisions.to_csv(index=False, float_format="%.6g"))
        paths.append(col_path)
        text += ("\nBinary collisions in LIGGGHTS, worst error over contact phases:\n\n"
                 + collision_markdown(pd.read_csv(col_path)))
    _write_atomic(md_path, text)
    return [*paths, md_path]


def read_table(path: str | Path) -> "pd.DataFrame":
    """Read a ``battery.csv`` written by :func:`write_tables` (text columns stay text)."""
    import pandas as pd

    table = pd.read_csv(path, keep_default_na=False, na_values={c: ["", "nan", "NaN"] for c in (
        "pair_overlap", "wall_overlap", "last_dump_pair_overlap", "last_dump_wall_overlap", "energy_ratio", "speed_ratio", "shortfall", "mass_shortfall")})
    return table


def scene_spec(row: Mapping[str, Any]) -> dict[str, Any]:
    """The user-level scene of a table row (as :func:`granmix.scenes.layering.load_scene` takes it)."""
    return copy.deepcopy(json.loads(row["scene"]))
