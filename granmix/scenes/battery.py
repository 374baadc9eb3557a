"""The stability battery's heap: a heap scene resolved without its safety checks, plus samplers.

The battery (:mod:`granmix.studies.stability`) measures scenes at and beyond the
validation limits, since finding those limits is its purpose.
:func:`resolve_battery_scene` therefore layers a scene with the schema checks of
:func:`granmix.scenes.layering.resolve` but without the heap's cross-field checks
(:func:`granmix.scenes.limits.check_scene`); only the battery's fixed list of cases
comes through it, no user-facing command accepts a scene through it.
:func:`battery_derive` is :func:`granmix.scenes.heap.derive` plus what
``templates/heap_stability.liggghts.j2`` needs to sample the battery's indicators
into :data:`SAMPLES_FILE`. This module only computes; the run directory is written by
the study (:func:`granmix.studies.stability.run.render_case`).

Examples
--------
>>> scene = resolve_battery_scene({"preset": "tiny", "run": {"steps_per_collision": 4}})
>>> derived = battery_derive(scene)
>>> derived["template"], derived["stability"]["every"], derived["stability"]["file"]
('heap_stability.liggghts.j2', 1, 'post/stability.txt')
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from granmix.core.constants import GRAVITY
from granmix.scenes.heap import derive
from granmix.scenes.layering import PRESETS, resolve

__all__ = ["SAMPLES_FILE", "SAMPLES_PER_COLLISION", "TEMPLATE", "resolve_battery_scene", "stability_context", "battery_derive"]

#: File (relative to the run directory) the battery template samples its indicators into.
SAMPLES_FILE = "post/stability.txt"
#: Samples of the indicators per binary collision time (at least one per step).
SAMPLES_PER_COLLISION = 4
#: The battery's LIGGGHTS template: the heap's plus the samplers.
TEMPLATE = "heap_stability.liggghts.j2"
#: Name of a battery scene in messages.
LABEL = "stability battery scene"


def resolve_battery_scene(spec: Mapping[str, Any]) -> dict[str, Any]:
    """Resolve a battery scene: schema defaults, preset, fields, schema checks only.

    Unlike :func:`granmix.scenes.layering.load_scene` this skips the cross-field safety
    checks (:func:`granmix.scenes.limits.check_scene`), so that scenes beyond the
    validation limits can be measured. Only the battery's own cases come through here.

    Parameters
    ----------
    spec : mapping
        A scene as a user would write it, optionally naming a ``preset``.

    Returns
    -------
    dict
        The full scene, SI units.

    Raises
    ------
    ConfigError
        When a layer or the merged scene breaks the schema (named ``stability battery scene``).
    """
    return resolve("scene", spec, presets=PRESETS, check=None, label=LABEL)


def stability_context(scene: Mapping[str, Any], derived: Mapping[str, Any]) -> dict[str, Any]:
    """Constants the battery template needs, computed here (templates do no arithmetic).

    Parameters
    ----------
    scene : mapping
        A resolved heap scene.
    derived : mapping
        Its :func:`granmix.scenes.heap.derive` block.

    Returns
    -------
    dict
        ``every`` (sampling interval, steps), ``file`` (:data:`SAMPLES_FILE`), ``width``
        and ``gap`` (m), ``cos_angle`` and ``sin_angle`` of the bottom,
        ``inlet_speed_sq`` (m^2/s^2), ``two_g`` (m/s^2), ``z_top``, the top of the
        feed region at the end of the run (m), and ``z_top0`` (m), ``z_top_rate`` (m/s):
        the top of the rising feed region, ``z_top0 + z_top_rate t``, which the speed
        ratio's free fall starts from.
    """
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
        **_rising_top(derived),
    }


def _rising_top(derived: Mapping[str, Any]) -> dict[str, float]:
    """The feed region's top as it rises: ``z_top0 + z_top_rate * time`` (m, m/s), at or above
    the top of the stage in place at every time (the top at the end of each stage's time).

    Without stages (a directory rendered before the feed rose) the final top holds: rate 0.
    """
    stages = derived.get("feed_stages") or []
    if len(stages) < 2:
        return {"z_top0": float(derived["geometry"]["feed_hi"][2]), "z_top_rate": 0.0}
    dt = float(derived["dt"])
    t0, t1 = stages[0]["start_step"] * dt, stages[1]["start_step"] * dt
    rate = (float(stages[1]["z_hi"]) - float(stages[0]["z_hi"])) / (t1 - t0)
    return {"z_top0": float(stages[0]["z_hi"]), "z_top_rate": rate}


def battery_derive(scene: Mapping[str, Any]) -> dict[str, Any]:
    """The derived block of a battery scene: the heap's, with the battery's template and samplers.

    The dump interval is rounded to a multiple of the sampling interval so that the
    last dump and the last sample fall on the same step.

    Parameters
    ----------
    scene : mapping
        A scene from :func:`resolve_battery_scene`.

    Returns
    -------
    dict
        :func:`granmix.scenes.heap.derive` with ``template`` = :data:`TEMPLATE`,
        ``stability`` (:func:`stability_context`) and the rounded ``dump_every``
        (steps) and ``dump_interval`` (s).
    """
    derived = derive(scene)
    derived["template"] = TEMPLATE
    derived["stability"] = stability_context(scene, derived)
    every = derived["stability"]["every"]
    derived["dump_every"] = max(every, round(derived["dump_every"] / every) * every)
    derived["dump_interval"] = derived["dump_every"] * derived["dt"]
    return derived
