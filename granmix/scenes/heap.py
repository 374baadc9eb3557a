"""The bounded heap of the source study as a scene type (physics brief §4).

:func:`derive` computes every number the engine needs (types, masses, contact
matrices, time step, feed rates, geometry) in Python; the Jinja2 template
``templates/heap.liggghts.j2`` only places them. :data:`HEAP` is the heap's
:class:`~granmix.scenes.protocol.SceneType`: its run directory adds the inclined
bottom as ``meshes/bottom.stl``, and its dumps are measured by the deposit analysis.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from granmix.core.schema import optional_block
from granmix.scenes.engine import DUMP_COLUMNS, engine_block, feed_species, liggghts_primes
from granmix.scenes.geometry import bottom_stl_text, feed_stages, scene_layout
from granmix.scenes.layering import load_scene
from granmix.scenes.protocol import SceneType, Work

#: Dotted scene fields that identify a heap case in tables.
KEY_FIELDS: tuple[str, ...] = ("species.R_d", "species.R_rho", "feed.c_l")


def derive(scene: Mapping[str, Any]) -> dict[str, Any]:
    """Every number a heap scene's LIGGGHTS input needs.

    Parameters
    ----------
    scene : mapping
        A resolved scene (see :func:`granmix.scenes.layering.load_scene`).

    Returns
    -------
    dict
        Plain data (JSON-serialisable); the keys documented in ``docs/run-directory.md``
        and the template context.
    """
    sp, geo, feed, con, run = (scene[k] for k in ("species", "geometry", "feed", "contacts", "run"))
    species = feed_species(scene)
    d_max = max(t["radius"] for s in species for t in s["templates"]) * 2.0
    engine = engine_block(scene, species)
    dt = engine["dt"]

    layout = scene_layout(scene, d_max)
    solid_rate = feed["packing_fraction"] * feed["q"] * geo["gap"]
    mean_density = sum(s["volume_fraction"] * s["density"] for s in species)
    mass_rate = solid_rate * mean_density
    n_templates = sum(len(s["templates"]) for s in species)
    insert_every = max(1, round(feed["insert_interval"] / dt))
    stages = feed_stages(layout, q=feed["q"], dt=dt, insert_every=insert_every, steps_total=engine["steps_total"],
                         rise_step=feed["rise_step"])
    primes = liggghts_primes(run["seed"], 2 + n_templates + len(stages) - 1)
    # stage 0 inserts with the first seed; each later stage gets its own prime
    for k, stage in enumerate(stages):
        stage["seed"] = primes[0] if k == 0 else primes[1 + n_templates + k]
    primes = primes[: 2 + n_templates]
    d_min = min(t["radius"] for s in species for t in s["templates"]) * 2.0
    out = {
        "template": "heap.liggghts.j2",
        "types": {str(s["type"]): {"species": s["species"], "diameter": s["diameter"], "density": s["density"]} for s in species},
        "species": species,
        **engine,
        "insert_every": insert_every,
        "feed_stages": stages,
        "heap_length": geo["width"],
        "geometry": layout.as_dict(),
        "bottom": {"angle_deg": geo["bottom_angle"], "z_at_feed": layout.z_at_feed, "z_at_end": layout.z_at_end},
        "feed_mass_fraction_large": sum(s["mass_fraction"] for s in species if s["species"] == "large"),
        "feed_volume_rate": solid_rate,
        "feed_mass_rate": mass_rate,
        "d_max": d_max,
        "d_min": d_min,
        "skin": 0.5 * d_min,
        "seeds": primes,
        "dump_columns": list(DUMP_COLUMNS) + (["radius"] if sp["size_spread"] > 0 else []),
    }
    retire = retire_settings(scene, engine)
    if retire is not None:
        out["retire"] = retire
        # The held skin is held by leaving it out of the integration, not by fix freeze:
        # the granular pair style gives a contact with a frozen particle the moving
        # particle's mass as its effective mass, which multiplies the dashpot of a large
        # particle on a frozen small one by about the mass ratio and, on a large particle
        # caged by frozen small ones, makes the explicit integration unstable (docs/cost.md).
        out["integrated_group"] = INTEGRATED_GROUP
    stop = stop_settings(scene, engine)
    if stop is not None:
        out["stop_when"] = stop
    return out


#: The LIGGGHTS group a retiring heap integrates: every particle the feed inserts joins it,
#: a held particle leaves it (:mod:`granmix.measure.control`).
INTEGRATED_GROUP = "free"


def stop_settings(scene: Mapping[str, Any], engine: Mapping[str, Any]) -> dict[str, Any] | None:
    """The self-stopping rule with its check interval in steps (``every``), or None when off."""
    block = optional_block("scene", "run.stop_when", scene)
    if block is None:
        return None
    every = engine["dump_every"] * max(1, round(block["check_interval"] / engine["dump_interval"]))
    return {**block, "every": int(every)}


def retire_settings(scene: Mapping[str, Any], engine: Mapping[str, Any]) -> dict[str, Any] | None:
    """The retirement of the buried deposit in steps and metres, or None when it is off.

    Returns ``every`` (steps between retirements, a multiple of the dump interval),
    ``depth_m`` and ``skin_m`` (below the flowing layer's bottom, m) and the settings as
    given (``interval`` s, ``depth`` and ``skin`` in large diameters).
    """
    block = optional_block("scene", "run.retire", scene)
    if block is None or block["interval"] is None:
        return None
    d_l = float(scene["species"]["R_d"]) * float(scene["species"]["d_s"])
    every = engine["dump_every"] * max(1, round(block["interval"] / engine["dump_interval"]))
    return {**block, "every": int(every), "depth_m": block["depth"] * d_l, "skin_m": block["skin"] * d_l}


def heap_geometry_from(derived: Mapping[str, Any]) -> Any:
    """Rebuild the :class:`granmix.scenes.geometry.HeapGeometry` stored in ``derived``."""
    from granmix.scenes.geometry import HeapGeometry

    g = dict(derived["geometry"])
    for key in ("box_lo", "box_hi", "feed_lo", "feed_hi"):
        g[key] = tuple(g[key])
    return HeapGeometry(**g)


def files(scene: Mapping[str, Any], derived: Mapping[str, Any]) -> dict[str, str]:
    """The heap's extra run-directory file: the inclined bottom as an ASCII STL."""
    return {"meshes/bottom.stl": bottom_stl_text(heap_geometry_from(derived))}


def expected_particles(scene: Mapping[str, Any]) -> int:
    """Particles fed over the whole run: fed solid volume over mean particle volume.

    ``phi q T duration * (c_l / v_l + (1 - c_l) / v_s)``, the solid volume (packing
    fraction times the 2D feed rate times the gap times the duration) divided among
    particle volumes ``v = pi d^3 / 6`` in the feed's volume shares.
    """
    sp, geo, feed, run = (scene[k] for k in ("species", "geometry", "feed", "run"))
    d_s = float(sp["d_s"])
    d_l = float(sp["R_d"]) * d_s
    c_l = float(feed["c_l"])
    v_s, v_l = math.pi / 6.0 * d_s**3, math.pi / 6.0 * d_l**3
    solid = float(feed["packing_fraction"]) * float(feed["q"]) * float(geo["gap"]) * float(run["duration"])
    return int(round(solid * (c_l / v_l + (1.0 - c_l) / v_s)))


#: Depth of the flowing layer a retiring heap keeps, in large diameters, for the cost
#: estimate (physics brief §4: about 5 d_l; docs/cost.md compares it with the 40 cm runs).
FLOW_LAYER_DEPTH_D_L = 5.0


def work(scene: Mapping[str, Any]) -> Work:
    """Expected work of a heap run, particle-steps.

    A plain heap fills linearly, so on average it holds half its final particles:
    ``particles * steps / 2``. A heap that retires its buried deposit (``run.retire``)
    keeps the particles of a layer ``FLOW_LAYER_DEPTH_D_L + depth`` large diameters deep
    over the heap's width and gap, plus on average half an interval's feed, ``n_cap``;
    fed at ``n_dot`` particles per second it reaches them at ``t_cap = n_cap / n_dot`` and
    holds about as many from then on.

    >>> w = work(load_scene("demo"))
    >>> 5000 < w.particles < 12000, w.steps
    (True, 100000)
    >>> paper = load_scene("paper", {"run": {"duration": 16, "retire": {"interval": None}}})
    >>> kept = load_scene("paper", {"run": {"duration": 16, "retire": {"interval": 1, "depth": 4}}})
    >>> round(work(paper).particle_steps / work(kept).particle_steps, 2)
    1.66
    """
    con, run = scene["contacts"], scene["run"]
    dt = float(con["t_c"]) / int(run["steps_per_collision"])
    steps = int(math.ceil(float(run["duration"]) / dt - 1e-9))
    particles = expected_particles(scene)
    retire = optional_block("scene", "run.retire", scene)
    if retire is None or retire["interval"] is None or particles == 0:
        return Work(particles=particles, steps=steps, particle_steps=0.5 * particles * steps)
    # between two retirements the feed adds to the kept layer: half an interval's feed on average
    n_cap = kept_particles(scene, float(retire["depth"])) + 0.5 * particles * float(retire["interval"]) / float(run["duration"])
    if n_cap >= particles:
        return Work(particles=particles, steps=steps, particle_steps=0.5 * particles * steps)
    s_cap = steps * n_cap / particles  # the step at which the kept layer is full
    return Work(particles=int(round(n_cap)), steps=steps,
                particle_steps=0.5 * n_cap * s_cap + n_cap * (steps - s_cap))


def kept_particles(scene: Mapping[str, Any], depth: float) -> float:
    """Particles in a layer ``FLOW_LAYER_DEPTH_D_L + depth`` large diameters deep over the heap."""
    sp, geo, feed = scene["species"], scene["geometry"], scene["feed"]
    d_s = float(sp["d_s"])
    d_l = float(sp["R_d"]) * d_s
    c_l = float(feed["c_l"])
    v_s, v_l = math.pi / 6.0 * d_s**3, math.pi / 6.0 * d_l**3
    layer = (FLOW_LAYER_DEPTH_D_L + depth) * d_l * float(geo["width"]) * float(geo["gap"]) * float(feed["packing_fraction"])
    return layer * (c_l / v_l + (1.0 - c_l) / v_s)


#: The bounded heap as a scene type.
HEAP = SceneType(
    name="heap",
    schema="scene",
    load=load_scene,
    derive=derive,
    files=files,
    work=work,
    analysis="deposit",
    key_fields=KEY_FIELDS,
)
