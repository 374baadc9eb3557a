"""The engine block every scene type shares: species and their masses, contact tables,
time step and output intervals, the random seeds LIGGGHTS wants, and the Jinja2
environment that turns a scene's numbers into a LIGGGHTS input.

Templates only place numbers; every one is computed here or in the scene type's own
module. The environment uses ``StrictUndefined`` so a missing value fails loudly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from granmix.core.constants import GRAVITY
from granmix.core.schema import PACKAGE_DIR
from granmix.scenes.contacts import type_matrix

#: Dump columns the analysis reads (see docs/run-directory.md).
DUMP_COLUMNS: tuple[str, ...] = ("id", "type", "x", "y", "z", "vx", "vz")
#: Relative size offsets of the discrete sizes that stand for a spread species.
SPREAD_OFFSETS: tuple[float, ...] = (-1.0, -0.5, 0.0, 0.5, 1.0)


def template_dir() -> Path:
    """Directory holding the Jinja2 templates (``templates/`` in a checkout)."""
    bundled = PACKAGE_DIR / "_templates"
    if bundled.is_dir():
        return bundled
    return PACKAGE_DIR.parent / "templates"


def _is_prime(n: int) -> bool:
    if n < 2:
        return False
    return all(n % k for k in range(2, int(math.isqrt(n)) + 1))


def liggghts_primes(seed: int, count: int) -> list[int]:
    """Distinct primes above 10000 derived from a user seed, as LIGGGHTS requires.

    >>> liggghts_primes(1, 3)
    [11003, 11113, 11213]
    """
    primes = []
    for k in range(count):
        n = 10000 + 1000 * seed + 100 * k + 1
        while not _is_prime(n):
            n += 1
        primes.append(n)
    return primes


def sphere_mass(diameter: float, density: float) -> float:
    """Mass of a sphere, kg, from its diameter (m) and density (kg/m^3)."""
    return density * math.pi / 6.0 * diameter**3


def mass_fraction_large(c_l: float, rho_l: float, rho_s: float) -> float:
    """Mass fraction of the large species in a feed of large-particle volume fraction ``c_l``.

    ``fix particledistribution/discrete`` takes mass fractions (physics brief section 4).

    Parameters
    ----------
    c_l : float
        Volume fraction of large particles among the solids.
    rho_l, rho_s : float
        Material densities, kg/m^3.

    >>> round(mass_fraction_large(0.1, 3000.0, 1000.0), 6)
    0.25
    """
    return c_l * rho_l / (c_l * rho_l + (1.0 - c_l) * rho_s)


def feed_species(scene: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The species present in the feed, each with its LIGGGHTS type and templates."""
    sp, c_l = scene["species"], scene["feed"]["c_l"]
    rho_l = sp["R_rho"] * sp["rho_s"]
    w_l = mass_fraction_large(c_l, rho_l, sp["rho_s"])
    candidates = [
        {"species": "small", "diameter": sp["d_s"], "density": sp["rho_s"], "volume_fraction": 1.0 - c_l, "mass_fraction": 1.0 - w_l},
        {"species": "large", "diameter": sp["R_d"] * sp["d_s"], "density": rho_l, "volume_fraction": c_l, "mass_fraction": w_l},
    ]
    present = [s for s in candidates if s["volume_fraction"] > 0.0]
    spread = sp["size_spread"]
    offsets = SPREAD_OFFSETS if spread > 0 else (0.0,)
    for atom_type, s in enumerate(present, start=1):
        s["type"] = atom_type
        s["templates"] = [
            {"radius": 0.5 * s["diameter"] * (1.0 + 0.5 * spread * k), "mass_fraction": s["mass_fraction"] / len(offsets)}
            for k in offsets
        ]
    return present


def engine_block(scene: Mapping[str, Any], species: list[dict[str, Any]]) -> dict[str, Any]:
    """Time stepping, output intervals and contact tables, the same for every scene kind.

    Parameters
    ----------
    scene : mapping
        A resolved scene with ``contacts`` and ``run`` blocks.
    species : list of dict
        The particle types present, in LIGGGHTS type order, each with ``diameter`` (m)
        and ``density`` (kg/m^3); the walls get the next type.

    Returns
    -------
    dict
        ``gravity`` (m/s^2), ``dt`` (s), ``steps_total``, the dump, restart and thermo intervals in steps,
        ``dump_interval`` (s), ``n_types``, ``wall_type``, ``masses`` (kg), the contact
        matrix and the friction matrix.
    """
    con, run = scene["contacts"], scene["run"]
    dt = con["t_c"] / run["steps_per_collision"]

    def every(interval: float) -> int:
        return max(1, round(interval / dt))

    masses = [sphere_mass(s["diameter"], s["density"]) for s in species]
    matrix = type_matrix(masses, t_c=con["t_c"], restitution=con["restitution"], kt_over_kn=con["kt_over_kn"])
    n_types = len(species) + 1
    wall_type = n_types
    friction = [
        [con["friction_wall"] if (i == wall_type - 1 or j == wall_type - 1) else con["friction"] for j in range(n_types)]
        for i in range(n_types)
    ]
    return {
        "gravity": GRAVITY,
        "wall_type": wall_type,
        "n_types": n_types,
        "masses": masses,
        "contacts": [[vars(c) for c in row] for row in matrix],
        "friction": friction,
        "dt": dt,
        "steps_total": math.ceil(run["duration"] / dt - 1e-9),
        "dump_every": every(run["dump_interval"]),
        "dump_interval": every(run["dump_interval"]) * dt,
        "restart_every": every(run["restart_interval"]),
        "thermo_every": every(run["thermo_interval"]),
    }


def environment() -> Any:
    """The Jinja2 environment for LIGGGHTS templates (StrictUndefined, no autoescape)."""
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(template_dir())),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
    )
    env.filters["num"] = _num
    return env


def _num(value: float) -> str:
    """Format a number for LIGGGHTS: exact enough, never locale-dependent."""
    if isinstance(value, bool):
        raise TypeError("a boolean is not a LIGGGHTS number")
    if isinstance(value, int):
        return str(value)
    if not math.isfinite(value):
        raise ValueError(f"non-finite number {value!r} in a LIGGGHTS input")
    return f"{value:.10g}"


def render_input(
    scene: Mapping[str, Any],
    derived: Mapping[str, Any],
    *,
    resume_from: str | None = None,
    segment: Mapping[str, Any] | None = None,
) -> str:
    """Text of the LIGGGHTS input for a scene.

    Parameters
    ----------
    scene, derived : mapping
        The resolved scene and its :func:`derive` output.
    resume_from : str, optional
        Restart file (relative to the run directory) to continue from instead of a
        fresh start.
    segment : mapping, optional
        A run in segments (:mod:`granmix.runs.segments`): ``end_step``, the step this
        segment runs to, where it writes ``restart/segment.<end_step>.bin`` and prints
        ``granmix segment end <end_step>``; ``include``, a commands file (relative to the
        run directory) applied after a zero-step setup run, or None.

    The template is ``derived["template"]``, so other scene kinds that extend
    ``base.liggghts.j2`` reuse the runner and its resume logic unchanged.
    """
    template = environment().get_template(derived["template"])
    # run directories rendered before the derived block carried gravity had 9.81 written in
    derived = {"gravity": GRAVITY, **derived}
    return template.render(scene=scene, d=derived, resume_from=resume_from, segment=segment)
