"""The periodic inclined chute that calibrates ``C_1`` and ``C_2``: scene, derived numbers, run directory.

A chute scene (``workflow/schemas/chute.schema.yaml``) is a bed of a uniform
bidisperse mixture, at a chosen large-particle volume fraction ``c_l``, on a rough base
of frozen particles, between two side plates, periodic along the flow and driven by
gravity tilted by the chute angle (physics brief section 7). It needs no feed, no end
walls and no inclined mesh, and its flow is a fully developed shear flow within a
fraction of a second, so each run measures ``w_l`` near a prescribed ``c_l``.

Choices, and why:

- **Tilted gravity, flat frame.** ``x`` runs down the slope and ``z`` is normal to the
  base, so the surface normal of the analysis is ``z`` and the box is a plain block
  (periodic in ``x``).
- **Base of frozen particles.** A flat frictional wall lets a bed slide as a plug and
  layers the particles next to it; a monolayer of spheres of diameter ``d_s`` (at most)
  on a square lattice, held by ``fix freeze`` (which the granular pair style treats as
  infinitely massive), is rough at the scale of both species and lets no particle
  through. The base particles carry the wall type, so their contact constants are the
  wall row of the contact matrix (effective mass = the moving particle's).
- **Loose random start.** ``fix insert/pack`` fills a region with the mixture at a low
  solid fraction with an overlap check; the bed settles onto the base within a few
  tenths of a second and shears from the start.

:func:`derive` and :func:`render` follow :mod:`granmix.scenes.heap`; a chute run directory
is run by :func:`granmix.runs.runner.run` unchanged (its template is named in the derived
block), including its failure checks and restart/resume.

Examples
--------
>>> scene = load_chute({"species": {"R_d": 2.0, "R_rho": 3.0}, "mixture": {"c_l": 0.25}})
>>> d = derive(scene)
>>> d["template"], d["n_types"], d["geometry"]["gap"]
('chute.liggghts.j2', 3, 0.016)
>>> round(d["mass_fraction_large"], 4)
0.5
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from granmix.core.constants import GRAVITY
from granmix.core.errors import ConfigError
from granmix.scenes.contacts import type_matrix
from granmix.scenes.engine import engine_block, liggghts_primes, mass_fraction_large, sphere_mass
from granmix.scenes.layering import resolve
from granmix.scenes.limits import MAX_MASS_RATIO, check_run, impact_overlap
from granmix.scenes.protocol import SceneType, Work, no_files

#: Dump columns the calibration reads: positions and the two velocity components of
#: the flow plane (x down the slope, z normal to the base).
DUMP_COLUMNS: tuple[str, ...] = ("id", "type", "x", "y", "z", "vx", "vz")
#: Fewest base particles along the flow: below this the periodic image of a particle
#: sees its own wake.
MIN_BASE_PARTICLES_ALONG = 8
#: Largest settling-impact overlap scale (:func:`settling_impact_scale`) of a chute that
#: ran without losing a particle. In the calibration of 2026-12-13 (the default chute,
#: docs/calibration.md) every run up to R_d = 2.75, R_rho = 3.5 (scale 0.705) ran; at
#: R_d = 3, R_rho = 3 (scale 0.776) a small particle was squeezed out of the box while
#: the loose start settled ("Lost atoms" at t = 0.29 s, particles still landing at up to
#: 1.3 m/s, small particles pressed 0.19 mm into a side plate).
MAX_SETTLING_IMPACT_SCALE = 0.74


def settling_impact_scale(scene: Mapping[str, Any]) -> float:
    """Overlap scale of the heaviest particle landing on the lightest as the start settles.

    The loose start (solid fraction ``packing.insert_fraction``) fills a region
    ``packing_fraction / insert_fraction`` times as tall as the settled bed, so its top
    layer falls about ``(packing_fraction / insert_fraction - 1) * depth`` along the base
    normal and lands at ``U = sqrt(2 g cos(theta) h)``. A heavy particle stopped by a light
    one backed by a plate meets the light pair's spring with its own mass; the peak of that
    undamped overlap is, in smallest diameters (as
    :func:`granmix.scenes.limits.overlap_scale`, with this impact speed)::

        U t_c sqrt(m_max / m_min) / (sqrt(pi^2 + ln(e)^2) d_min)

    Lengths of the chute are in large diameters, so the drop, and with it the impact,
    grows with ``R_d``.

    >>> round(settling_impact_scale(load_chute({"species": {"R_d": 1.5, "R_rho": 2}})), 3)
    0.158
    """
    sp, geo, pk, con = (scene[k] for k in ("species", "geometry", "packing", "contacts"))
    d_l = sp["R_d"] * sp["d_s"]
    drop = (pk["packing_fraction"] / pk["insert_fraction"] - 1.0) * geo["depth"] * d_l
    speed = math.sqrt(2.0 * GRAVITY * math.cos(math.radians(geo["angle"])) * drop)

    ratio = sp["R_rho"] * sp["R_d"] ** 3
    d_min = min(sp["d_s"], geo["base_diameter"] * sp["d_s"])
    return impact_overlap(speed, con["t_c"], con["restitution"], max(ratio, 1.0 / ratio), d_min)


def load_chute(
    source: str | Path | Mapping[str, Any],
    overrides: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Resolve a chute scene from a YAML file or a mapping and check it.

    Parameters
    ----------
    source : str, Path or mapping
        The path of a chute YAML file, or an already parsed mapping.
    overrides : mapping, optional
        Nested fields applied on top (e.g. one point of a calibration grid).

    Returns
    -------
    dict
        The full scene with every field present (lengths of the box in ``d_l``,
        everything else SI).

    Raises
    ------
    ConfigError
        Naming the file, the field path, the value and what is allowed.

    >>> load_chute({"mixture": {"c_l": 1.0}})
    Traceback (most recent call last):
    ...
    granmix.core.errors.ConfigError: <dict>: mixture.c_l = 1.0: must be < 1
    """
    return resolve("chute", source, overrides, check=lambda s, where: check_chute(s, source=where))


def check_chute(scene: Mapping[str, Any], *, source: str) -> None:
    """Checks that involve more than one field; raise :class:`ConfigError` on failure."""
    sp, geo = scene["species"], scene["geometry"]
    check_run(scene, source=source)
    ratio = sp["R_rho"] * sp["R_d"] ** 3
    if max(ratio, 1.0 / ratio) > MAX_MASS_RATIO * (1.0 + 1e-9):
        raise ConfigError(
            f"{source}: species.R_rho * species.R_d^3 = {ratio:.4g}: one particle would be more than "
            f"{MAX_MASS_RATIO:g} times as heavy as the other, beyond what the stability battery ran safely "
            f"(docs/stability.md); keep the mass ratio between 1/{MAX_MASS_RATIO:g} and {MAX_MASS_RATIO:g}"
        )
    impact = settling_impact_scale(scene)
    if impact > MAX_SETTLING_IMPACT_SCALE * (1.0 + 1e-9):
        raise ConfigError(
            f"{source}: species.R_d = {sp['R_d']!r} with species.R_rho = {sp['R_rho']!r}: the heaviest particles land "
            f"on the lightest with an overlap scale of {impact:.3f} as the loose start settles, above "
            f"{MAX_SETTLING_IMPACT_SCALE:g}: in the calibration runs a chute at R_d = 3, R_rho = 3 (0.776) lost a "
            f"particle while its loose start settled, and every chute up to 0.705 (R_d = 2.75, R_rho = 3.5) "
            f"ran; shorten contacts.t_c, raise packing.insert_fraction (a shorter drop) or lower the depth"
        )
    d_l = sp["R_d"] * sp["d_s"]
    d_b = geo["base_diameter"] * sp["d_s"]
    n_x = math.floor(geo["length"] * d_l / d_b + 1e-9)
    if n_x < MIN_BASE_PARTICLES_ALONG:
        raise ConfigError(
            f"{source}: geometry.length = {geo['length']!r} d_l holds only {n_x} base particles along the flow; "
            f"at least {MIN_BASE_PARTICLES_ALONG} are needed"
        )


def derive(scene: Mapping[str, Any]) -> dict[str, Any]:
    """Every number a chute scene's LIGGGHTS input and its analysis need.

    Parameters
    ----------
    scene : mapping
        A resolved chute scene (see :func:`load_chute`).

    Returns
    -------
    dict
        Plain data (JSON-serialisable). Besides the keys :func:`granmix.runs.runner.run`
        reads (``dt``, ``steps_total``, ``insert_every``, ``feed_mass_rate``), it holds
        ``types``, ``geometry`` (``length``, ``gap``, ``box_lo``, ``box_hi`` in m),
        ``base`` (diameter, lattice counts, ``top``: height of the base's top, m),
        ``bed_height`` (nominal settled bed thickness above the base top, m) and the
        expected particle counts.
    """
    sp, mix, geo, pk, con, run = (scene[k] for k in ("species", "mixture", "geometry", "packing", "contacts", "run"))
    d_s, d_l = sp["d_s"], sp["R_d"] * sp["d_s"]
    rho_s, rho_l = sp["rho_s"], sp["R_rho"] * sp["rho_s"]
    c_l = mix["c_l"]
    w_l = mass_fraction_large(c_l, rho_l, rho_s)
    species = [
        {"species": "small", "type": 1, "diameter": d_s, "radius": 0.5 * d_s, "density": rho_s, "volume_fraction": 1.0 - c_l, "mass_fraction": 1.0 - w_l},
        {"species": "large", "type": 2, "diameter": d_l, "radius": 0.5 * d_l, "density": rho_l, "volume_fraction": c_l, "mass_fraction": w_l},
    ]
    for s in species:
        # One particle template per species, in the shape of the heap scenes' derived block.
        s["templates"] = [{"radius": s["radius"], "mass_fraction": s["mass_fraction"]}]
    engine = engine_block(scene, species)

    d_b = geo["base_diameter"] * d_s
    n_x = math.floor(geo["length"] * d_l / d_b + 1e-9)
    length = n_x * d_b
    gap = geo["gap"] * d_l
    n_y = math.floor(gap / d_b + 1e-9)
    bed = geo["depth"] * d_l
    solid = length * gap * bed * pk["packing_fraction"]
    fill_height = bed * pk["packing_fraction"] / pk["insert_fraction"]
    z_lo_fill = d_b
    z_hi_fill = z_lo_fill + fill_height
    box_hi_z = z_hi_fill + d_l
    theta = math.radians(geo["angle"])
    v_s, v_l = (math.pi / 6.0 * s["diameter"] ** 3 for s in species)
    return {
        "template": "chute.liggghts.j2",
        "kind": "chute",
        "types": {str(s["type"]): {"species": s["species"], "diameter": s["diameter"], "density": s["density"]} for s in species},
        "species": species,
        **engine,
        # The runner's insertion check: one insertion at the first step, no feed rate.
        "insert_every": 1,
        "feed_mass_rate": 0.0,
        "feed_volume_rate": 0.0,
        "mass_fraction_large": w_l,
        "gravity_vector": [math.sin(theta), 0.0, -math.cos(theta)],
        "geometry": {
            "length": length,
            "gap": gap,
            "box_lo": [0.0, 0.0, 0.0],
            "box_hi": [length, gap, box_hi_z],
        },
        "base": {"diameter": d_b, "density": rho_s, "n_x": n_x, "n_y": n_y, "y_hi": n_y * d_b, "top": d_b},
        "fill": {"z_lo": z_lo_fill, "z_hi": z_hi_fill},
        "bed_height": bed,
        "solid_volume": solid,
        "expected_particles": {"small": solid * (1.0 - c_l) / v_s, "large": solid * c_l / v_l},
        "d_max": d_l,
        "d_min": min(d_s, d_b),
        "skin": 0.5 * min(d_s, d_b),
        "seeds": liggghts_primes(run["seed"], 4),
        "dump_columns": list(DUMP_COLUMNS),
    }


def work(scene: Mapping[str, Any]) -> Work:
    """Expected work of a chute run: the bed and the frozen base for every step.

    >>> w = work(load_chute({}))
    >>> w.particle_steps == w.particles * w.steps
    True
    """
    d = derive(scene)
    particles = round(sum(d["expected_particles"].values()) + d["base"]["n_x"] * d["base"]["n_y"])
    return Work(particles=int(particles), steps=int(d["steps_total"]), particle_steps=float(particles) * d["steps_total"])


#: Dotted chute fields that identify a case in tables.
KEY_FIELDS: tuple[str, ...] = ("species.R_d", "species.R_rho", "mixture.c_l")

#: The periodic chute as a scene type.
CHUTE = SceneType(
    name="chute",
    schema="chute",
    load=load_chute,
    derive=derive,
    files=no_files,
    work=work,
    analysis="layer",
    key_fields=KEY_FIELDS,
)
