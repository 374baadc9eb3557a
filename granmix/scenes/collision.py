"""Check in LIGGGHTS itself that the contact constants do what they promise.

:func:`measure_collision` renders ``templates/collision.liggghts.j2`` for one type
pair of a scene, with the scene's own contact matrix, runs a head-on collision with
a fine time step and reads the contact duration (s) and restitution back from the
engine's per-step output. Its steps are separate: :func:`plan_collision` places the
partners, :func:`read_collision` reads the engine's output.
"""

from __future__ import annotations

import math
import subprocess
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from granmix.core.errors import ConfigError, SimulationError
from granmix.core.io import make_dirs, write_text_atomic


@dataclass(frozen=True)
class CollisionResult:
    """What one measured binary collision gave.

    Attributes
    ----------
    pair : tuple of str
        The species of the two partners (``"wall"`` for a wall).
    t_c : float
        Measured contact duration, s.
    restitution : float
        Measured normal restitution coefficient.
    t_c_requested, restitution_requested : float
        The scene's values, s and dimensionless.
    dt : float
        Time step of the measurement, s.
    """

    pair: tuple[str, str]
    t_c: float
    restitution: float
    t_c_requested: float
    restitution_requested: float
    dt: float

    @property
    def t_c_error(self) -> float:
        """Relative error of the contact duration."""
        return self.t_c / self.t_c_requested - 1.0

    @property
    def restitution_error(self) -> float:
        """Relative error of the restitution coefficient."""
        return self.restitution / self.restitution_requested - 1.0


#: Initial gap between the partners of :func:`measure_collision`, as a fraction of the
#: first partner's radius.
INITIAL_GAP = 0.2


@dataclass(frozen=True)
class CollisionSetup:
    """A planned head-on collision (:func:`plan_collision`).

    Attributes
    ----------
    pair : tuple of str
        The partners' species, a wall always second.
    dt : float
        Time step, s.
    particles : list of dict
        The colliding particles (``type``, ``x`` in m, ``diameter`` in m, ``density``
        in kg/m^3, ``vx`` in m/s), one against a wall or two.
    spectator : list of dict
        A resting particle of type 1 far from the collision, when no partner has type 1
        (LIGGGHTS wants atom type 1 present); empty otherwise.
    wall : str
        ``"primitive"``, ``"mesh"`` or ``"none"`` (a particle pair).
    plate_half : float
        Half the side of the mesh plate, m.
    context : dict
        The template's ``c``: box corners (m), wall, particles and number of steps.
    """

    pair: tuple[str, str]
    dt: float
    particles: list[dict[str, Any]]
    spectator: list[dict[str, Any]]
    wall: str
    plate_half: float
    context: dict[str, Any]


def plan_collision(
    scene: Mapping[str, Any],
    derived: Mapping[str, Any],
    pair: tuple[str, str],
    *,
    steps_per_collision: int = 1000,
    speed: float = 0.1,
    wall: str = "primitive",
) -> CollisionSetup:
    """Place the partners of a head-on collision and choose its time step and length.

    The partners start :data:`INITIAL_GAP` first-partner radii apart on the x axis and
    approach at ``speed`` (a particle pair each at half of it); the run lasts the
    approach plus 2.5 contact durations.

    Parameters
    ----------
    scene, derived : mapping
        A resolved scene and its :func:`granmix.scenes.heap.derive` block.
    pair, steps_per_collision, speed, wall
        As for :func:`measure_collision`.

    Raises
    ------
    ConfigError
        For a species not in the scene, two walls, or an unknown wall kind.

    >>> from granmix.scenes.heap import derive
    >>> from granmix.scenes.layering import load_scene
    >>> scene = load_scene("tiny", {"feed": {"c_l": 0.5}})
    >>> setup = plan_collision(scene, derive(scene), ("wall", "large"), steps_per_collision=100)
    >>> setup.pair, setup.wall, len(setup.particles), len(setup.spectator)
    (('large', 'wall'), 'primitive', 1, 1)
    """
    # with a size spread a species has several types: its nominal size stands for it
    by_species = {s["species"]: s for s in derived["species"] if s.get("size_offset", 0.0) == 0.0}
    for name in pair:
        if name != "wall" and name not in by_species:
            raise ConfigError(f"pair {pair}: species {name!r} is not in this scene (present: {', '.join(by_species)})")
    if pair[0] == "wall":
        pair = (pair[1], pair[0])
    if pair[0] == "wall":
        raise ConfigError("pair ('wall', 'wall'): a wall cannot collide with a wall")
    if wall not in ("primitive", "mesh"):
        raise ConfigError(f"wall = {wall!r}: must be 'primitive' or 'mesh'")
    t_c = scene["contacts"]["t_c"]
    dt = t_c / steps_per_collision
    a = by_species[pair[0]]
    r_a = 0.5 * a["diameter"]
    gap0 = INITIAL_GAP * r_a
    if pair[1] == "wall":
        particles = [{"type": a["type"], "x": r_a + gap0, "diameter": a["diameter"], "density": a["density"], "vx": -speed}]
        lo, hi = (-4 * r_a, -4 * r_a, -4 * r_a), (6 * r_a, 4 * r_a, 4 * r_a)
        use_wall = wall
    else:
        b = by_species[pair[1]]
        r_b = 0.5 * b["diameter"]
        particles = [
            {"type": a["type"], "x": -(r_a + 0.5 * gap0), "diameter": a["diameter"], "density": a["density"], "vx": 0.5 * speed},
            {"type": b["type"], "x": r_b + 0.5 * gap0, "diameter": b["diameter"], "density": b["density"], "vx": -0.5 * speed},
        ]
        size = 6 * max(r_a, r_b)
        lo, hi = (-size, -size, -size), (size, size, size)
        use_wall = "none"
    spectator = []
    if min(p["type"] for p in particles) > 1:
        first = next(s for s in derived["species"] if s["type"] == 1)
        spectator = [{"type": 1, "x": 0.8 * hi[0], "diameter": first["diameter"], "density": first["density"], "vx": 0.0}]
    steps = int(math.ceil((gap0 / speed + 2.5 * t_c) / dt))
    context = {"box_lo": lo, "box_hi": hi, "wall": use_wall, "particles": particles + spectator, "steps": steps}
    return CollisionSetup(pair=(pair[0], pair[1]), dt=dt, particles=particles, spectator=spectator, wall=use_wall,
                          plate_half=3 * r_a, context=context)


def plate_stl_text(half: float) -> str:
    """A square plate in the plane x = 0, normal +x, side ``2 * half`` (m), as ASCII STL."""
    v = [(0.0, -half, -half), (0.0, half, -half), (0.0, half, half), (0.0, -half, half)]
    lines = ["solid plate"]
    for tri in ((0, 1, 2), (0, 2, 3)):
        lines += ["  facet normal 1 0 0", "    outer loop"]
        lines += [f"      vertex {v[k][0]:.9e} {v[k][1]:.9e} {v[k][2]:.9e}" for k in tri]
        lines += ["    endloop", "  endfacet"]
    lines.append("endsolid plate")
    return "\n".join(lines) + "\n"


def _run_engine(text: str, setup: CollisionSetup, liggghts: str, workdir: str | Path | None) -> str:
    """Run the collision input in ``workdir`` (a temporary directory by default); return the engine's output."""
    with tempfile.TemporaryDirectory(prefix="granmix-collision-") as tmp:
        where = make_dirs(Path(workdir) if workdir is not None else Path(tmp))
        write_text_atomic(where / "in.collision", text)
        if setup.wall == "mesh":
            write_text_atomic(where / "plate.stl", plate_stl_text(setup.plate_half))
        proc = subprocess.run(
            [liggghts, "-in", "in.collision", "-log", "none", "-echo", "none"],
            cwd=where, capture_output=True, text=True, check=False,
        )
        output = proc.stdout + proc.stderr
    if proc.returncode != 0 or "ERROR" in output:
        raise SimulationError(f"collision run for pair {setup.pair} failed (exit {proc.returncode})", "\n".join(output.splitlines()[-30:]))
    return output


def read_collision(output: str, setup: CollisionSetup) -> tuple[float, float]:
    """Contact duration (s) and restitution of a collision from the engine's per-step thermo output.

    The contact starts and ends where the overlap crosses zero, interpolated between
    steps; the restitution is the ratio of the last to the first relative speed.

    Raises
    ------
    SimulationError
        When the partners never touched or the run did not cover the whole contact.
    """
    rows = _thermo_rows(output, 1 + 2 * len(setup.context["particles"]))
    radii = [0.5 * p["diameter"] for p in setup.particles]
    series = []
    for row in rows:
        if len(setup.particles) == 2:
            overlap = (radii[0] + radii[1]) - (row[3] - row[1])
            rel_v = row[4] - row[2]
        else:
            overlap = radii[0] - row[1]
            rel_v = -row[2]
        series.append((row[0] * setup.dt, overlap, rel_v))
    touching = [k for k, (_, overlap, _) in enumerate(series) if overlap > 0.0]
    if not touching:
        raise SimulationError(f"collision run for pair {setup.pair}: the particles never touched", "\n".join(output.splitlines()[-30:]))
    first, last = touching[0], touching[-1]
    if first == 0 or last == len(series) - 1:
        raise SimulationError(f"collision run for pair {setup.pair}: the run did not cover the whole contact")
    duration = _crossing(series[last], series[last + 1]) - _crossing(series[first - 1], series[first])
    return duration, abs(series[-1][2] / series[0][2])


def measure_collision(
    scene: Mapping[str, Any],
    pair: tuple[str, str],
    *,
    steps_per_collision: int = 1000,
    speed: float = 0.1,
    wall: str = "primitive",
    liggghts: str = "liggghts",
    workdir: str | Path | None = None,
) -> CollisionResult:
    """Run one head-on collision in LIGGGHTS and measure its duration and restitution.

    Parameters
    ----------
    scene : mapping
        A resolved scene (:func:`granmix.scenes.layering.load_scene`); its contact matrix is used.
    pair : tuple of str
        ``("small", "large")``, ``("large", "large")``, ``("small", "wall")``, ...
    steps_per_collision : int
        ``t_c / dt`` of the measurement; fine by default so the step does not limit it.
    speed : float
        Approach speed, m/s.
    wall : str
        ``"primitive"`` (a LIGGGHTS plane) or ``"mesh"`` (an STL plate), for wall pairs.
    liggghts : str
        LIGGGHTS executable.
    workdir : str or Path, optional
        Directory to run in (a temporary one by default).
    """
    from granmix.scenes.engine import environment
    from granmix.scenes.heap import derive

    derived = derive(scene)
    setup = plan_collision(scene, derived, pair, steps_per_collision=steps_per_collision, speed=speed, wall=wall)
    text = environment().get_template("collision.liggghts.j2").render(
        scene=scene, d=dict(derived, dt=setup.dt), c=setup.context, resume_from=None)
    duration, restitution = read_collision(_run_engine(text, setup, liggghts, workdir), setup)
    return CollisionResult(
        pair=setup.pair, t_c=duration, restitution=restitution,
        t_c_requested=scene["contacts"]["t_c"], restitution_requested=scene["contacts"]["restitution"], dt=setup.dt,
    )


def _crossing(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    """Time (s) at which the overlap passes zero between samples a and b (linear)."""
    (t0, d0, _), (t1, d1, _) = a, b
    return t0 + (t1 - t0) * d0 / (d0 - d1)


def _thermo_rows(output: str, ncols: int) -> list[list[float]]:
    rows = []
    for line in output.splitlines():
        parts = line.split()
        if len(parts) != ncols:
            continue
        try:
            values = [float(p) for p in parts]
        except ValueError:
            continue
        rows.append(values)
    return rows
