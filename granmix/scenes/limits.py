"""The limits a scene must respect before any run, and the checks that span several fields.

The limits were set by measurement (the stability battery, ``docs/stability.md``, and
the accuracy study, ``docs/accuracy.md``); each constant says where its value comes
from. :func:`check_scene` (heap) and :func:`check_run` (every scene type) raise
:class:`~granmix.core.errors.ConfigError` naming the field and the remedy;
:func:`mass_ratio` and :func:`overlap_scale` are the scene measures the limits are
stated in.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from granmix.core.errors import ConfigError
from granmix.core.schema import check_finite

#: Smallest N = t_c / dt at which the heaps of the stability battery stay stable
#: (``docs/stability.md``, ``granmix check-stability``): dt = t_c/10 passes at t_c = 5e-4
#: and 5e-5 s; dt = t_c/8 exceeds the overlap limit (pair overlaps 14.1 % and wall
#: overlaps 19.2 % of the smallest diameter, against 10 %) and, at t_c = 5e-5 s, throws
#: particles at 8.6 times their free-fall speed; from t_c/6 energy is created and
#: from t_c/5 LIGGGHTS loses particles.
MIN_STABLE_STEPS_PER_COLLISION = 10
#: Smallest allowed N = t_c / dt, for accuracy. Measured in LIGGGHTS
#: (``docs/stability.md``): over a sweep of contact phases, the worst contact-duration
#: error is 6.0 % at N = 12 and 4.6 % at N = 15.
MIN_STEPS_PER_COLLISION = 15
#: Largest overlap scale (:func:`overlap_scale`: the peak overlap, in
#: smallest diameters, of a heavy particle landing at 1 m/s on a light one backed by the
#: heap) accepted without a :class:`~granmix.core.errors.SoftContactWarning`. Above it the
#: battery's runs stayed stable (no energy growth, no loss) but overlapped by more than
#: 10 % of the smallest diameter; the source study used t_c = 0.5 ms throughout, so such
#: scenes are run with a warning naming the t_c that would cure it, not refused.
#: The stability battery ran within its 10 % overlap limit: R_rho = 3 at
#: t_c = 5e-4 s, scale 0.2254, 8.1 %. Every battery scene above it (within
#: MAX_MASS_RATIO) exceeded the limit, from R_rho = 4 (scale 0.26, 10.3 %) through
#: R_d = 2 with R_rho = 2 to 4 (15.9 to 18.7 %) to R_d = 3 (23.5 %); halving t_c brought
#: the extremes back within it.
MAX_OVERLAP_SCALE = 0.2254
#: Largest ratio of the heaviest to the lightest particle mass that the stability battery
#: ran safely: 135 (R_d = 3, R_rho = 5 at t_c = 1e-4 s). At 270 (R_d = 3, R_rho = 10)
#: light particles were thrown out of the heap at up to 18.6 times their free-fall speed
#: and LIGGGHTS lost particles, with t_c down to 5e-5 s and N up to 40.
MAX_MASS_RATIO = 135.0
#: Smallest gap between the side plates, in largest-particle diameters. Below two the
#: large particles can no longer pass each other across the gap and the flow is no
#: longer a quasi-2D granular layer. (The stability battery ran gaps down to
#: 1.2 largest diameters without an instability; at 1.05 the feed jams.)
MIN_GAP_IN_LARGE_DIAMETERS = 2.0
#: Largest solid fraction the particles of the feed region may fill at an insertion
#: event, those just inserted and those of earlier events that have not yet fallen out
#: (:func:`feed_region_fill`): random placement with an overlap check fails to place all
#: particles well before 0.3. Measured in the 40 cm `paper` heap: every run places its
#: feed at 0.10 (inlet 0.5 m/s) and the `tiny` heap at 0.17; at 0.23 (inlet 0.1 m/s) and
#: 0.29 (at rest) LIGGGHTS placed 76 of 80 and 75 of 80 particles within five events.
MAX_FEED_REGION_FILL = 0.2

#: Reference impact speed of :func:`overlap_scale`, m/s: a particle fed at 0.5 m/s that
#: falls a few centimetres onto the heap, as in the battery's heaps.
IMPACT_SPEED = 1.0


def _particle_masses_and_diameters(scene: Mapping[str, Any]) -> tuple[list[float], list[float]]:
    from granmix.scenes.engine import feed_species, sphere_mass

    masses, diameters = [], []
    for s in feed_species(scene):
        for t in s["templates"]:
            masses.append(sphere_mass(2.0 * t["radius"], s["density"]))
            diameters.append(2.0 * t["radius"])
    return masses, diameters


def mass_ratio(scene: Mapping[str, Any]) -> float:
    """Mass of the heaviest particle over that of the lightest in the feed (1 for one size).

    >>> from granmix.scenes.layering import load_scene
    >>> round(mass_ratio(load_scene("tiny")), 3)   # R_d = 1.5, R_rho = 1
    3.375
    """
    masses, _ = _particle_masses_and_diameters(scene)
    return max(masses) / min(masses)


def overlap_scale(scene: Mapping[str, Any]) -> float:
    """Estimated worst overlap of a scene's contacts, in smallest diameters.

    The contact stiffness of each type pair is set from the pair's effective mass, so
    that a *free* binary collision lasts ``t_c``. A heavy particle landing on a light
    one that is backed by the heap or a wall instead meets the light pair's spring with
    its own mass, and takes ``sqrt(m_heavy / m_light)`` times longer to stop. The peak
    overlap of that undamped impact at :data:`IMPACT_SPEED` is::

        U t_c sqrt(m_max / m_min) / (sqrt(pi^2 + ln(e)^2) d_min)

    with ``m_max / m_min`` the ratio of the heaviest to the lightest particle present
    (1 for a monodisperse feed) and ``d_min`` the smallest diameter. The battery's
    measured overlaps are 0.3 to 0.8 times this scale; it orders the scenes, and the
    battery sets the largest safe value (docs/stability.md).

    Parameters
    ----------
    scene : mapping
        A resolved scene.

    >>> from granmix.scenes.layering import load_scene
    >>> round(overlap_scale(load_scene("tiny")), 3)
    0.13
    """
    masses, diameters = _particle_masses_and_diameters(scene)
    con = scene["contacts"]
    return impact_overlap(IMPACT_SPEED, con["t_c"], con["restitution"], max(masses) / min(masses), min(diameters))


def impact_overlap(speed: float, t_c: float, restitution: float, mass_ratio: float, d_min: float) -> float:
    """Peak overlap, in units of ``d_min``, of a heavy particle stopped by a light pair's spring.

    ``speed * t_c * sqrt(mass_ratio) / (sqrt(pi^2 + ln(e)^2) * d_min)``: the undamped
    overlap of an impact at ``speed`` (m/s) on a contact whose stiffness gives a free
    binary collision of the light pair the duration ``t_c`` (s), met by a particle
    ``mass_ratio`` times heavier; ``d_min`` is the smallest diameter (m). Shared by
    :func:`overlap_scale` and :func:`granmix.scenes.chute.settling_impact_scale`.

    >>> round(impact_overlap(1.0, 5e-4, 0.2, 1.0, 0.002), 4)
    0.0708
    """
    stiffness = math.sqrt(math.pi**2 + math.log(restitution) ** 2)
    return speed * t_c * math.sqrt(mass_ratio) / (stiffness * d_min)


def feed_region_fill(scene: Mapping[str, Any], d_max: float) -> tuple[float, float]:
    """Solid fraction of the feed region one insertion event places, and the region's fill.

    The fill counts the particles of every event still inside the region when the next
    one is placed: the stream holds ``max(1, t_fall / insert_interval)`` events, with
    ``t_fall`` the time to fall through the region from the inlet speed
    (:func:`granmix.scenes.geometry.feed_residence_time`). The fraction of one event is
    ``phi q dt / (feed_length h)`` (``phi`` the feed's packing fraction, ``q`` its volume
    rate per unit gap in m^2/s, ``dt`` the insertion interval in s, ``feed_length`` and the
    region's height ``h`` in m); at a steady rate the fill is the solid fraction of a
    stream through the feed opening, ``phi q / (feed_length v)`` at its mean speed ``v``.
    Both are dimensionless; ``d_max`` is the largest particle diameter, m.
    """
    from granmix.scenes.geometry import feed_region_height, feed_residence_time

    feed, geo = scene["feed"], scene["geometry"]
    height = feed_region_height(feed["inlet_speed"], feed["insert_interval"], d_max)
    per_event = feed["packing_fraction"] * feed["q"] * feed["insert_interval"] / (geo["feed_length"] * height)
    held = max(1.0, feed_residence_time(feed["inlet_speed"], height) / feed["insert_interval"])
    return per_event, per_event * held


def check_scene(scene: Mapping[str, Any], *, source: str) -> None:
    """Checks that involve more than one field; raise :class:`ConfigError` on failure.

    Parameters
    ----------
    scene : mapping
        A resolved scene (every field present).
    source : str
        File name or label for the message.
    """
    from granmix.scenes.geometry import required_height, scene_layout

    check_finite(scene, source=source)  # every comparison below is false for NaN
    sp, geo, feed, con, run = (scene[k] for k in ("species", "geometry", "feed", "contacts", "run"))
    d_l = sp["R_d"] * sp["d_s"]
    d_max = max(d_l, sp["d_s"]) * (1.0 + sp["size_spread"])
    min_gap = MIN_GAP_IN_LARGE_DIAMETERS * d_max
    if geo["gap"] < min_gap:
        raise ConfigError(
            f"{source}: geometry.gap = {geo['gap']!r} m cannot hold the large particles: it must be at least "
            f"{MIN_GAP_IN_LARGE_DIAMETERS:g} largest diameters = {min_gap:.4g} m (largest diameter {d_max:.4g} m)"
        )
    check_run(scene, source=source)
    dt = con["t_c"] / run["steps_per_collision"]
    if feed["insert_interval"] < dt:
        raise ConfigError(f"{source}: feed.insert_interval = {feed['insert_interval']!r} s is shorter than the time step {dt:.4g} s")
    if geo["feed_length"] < 3.0 * d_max or geo["feed_length"] > 0.5 * geo["width"]:
        raise ConfigError(
            f"{source}: geometry.feed_length = {geo['feed_length']!r} m: must lie between three largest diameters "
            f"({3.0 * d_max:.4g} m) and half the heap width ({0.5 * geo['width']:.4g} m)"
        )
    per_event, fill = feed_region_fill(scene, d_max)
    if fill > MAX_FEED_REGION_FILL:
        raise ConfigError(
            f"{source}: the feed region cannot take feed.q = {feed['q']!r} m^2/s at feed.inlet_speed = "
            f"{feed['inlet_speed']!r} m/s: one insertion event places {per_event:.0%} of the region's volume in "
            f"solid, and with the earlier events' particles still falling through it the region would be "
            f"{fill:.0%} full, where at most {MAX_FEED_REGION_FILL:.0%} can be placed without overlaps; lengthen "
            "geometry.feed_length or raise feed.inlet_speed"
        )
    layout = scene_layout(scene, d_max)
    if geo["height"] is not None and geo["height"] < required_height(layout):
        raise ConfigError(
            f"{source}: geometry.height = {geo['height']!r} m is too low: the feed region above the final heap "
            f"needs at least {required_height(layout):.4g} m (or set it to null to derive it)"
        )
    if not math.isfinite(dt) or dt <= 0:
        raise ConfigError(f"{source}: the time step t_c/N = {dt!r} s is not positive")
    ratio = mass_ratio(scene)
    if ratio > MAX_MASS_RATIO * (1.0 + 1e-9):
        raise ConfigError(
            f"{source}: species.R_d = {sp['R_d']!r} with species.R_rho = {sp['R_rho']!r} makes the heaviest particle "
            f"{ratio:.4g} times as heavy as the lightest: the stability battery (docs/stability.md) ran mass ratios "
            f"up to {MAX_MASS_RATIO:g} safely, and at 270 (R_d = 3, R_rho = 10) light particles were thrown out of the "
            f"heap at up to 18.6 times their free-fall speed even with t_c = 5e-5 s and dt = t_c/40; "
            f"keep R_rho * R_d^3 (with the size spread) between 1/{MAX_MASS_RATIO:g} and {MAX_MASS_RATIO:g}"
        )
    scale = overlap_scale(scene)
    if scale > MAX_OVERLAP_SCALE * (1.0 + 1e-9):
        import warnings

        from granmix.core.errors import SoftContactWarning

        t_c_max = con["t_c"] * MAX_OVERLAP_SCALE / scale
        warnings.warn(
            SoftContactWarning(
                f"{source}: contacts.t_c = {con['t_c']!r} s is soft for particles whose masses differ {ratio:.3g}-fold: "
                f"a heavy particle landing on a light one meets the light pair's spring and overlaps it deeply "
                f"(overlap scale {scale:.3g}, above {MAX_OVERLAP_SCALE:.4g}); in the stability battery (docs/stability.md) "
                f"such scenes ran stably but exceeded the overlap limit of 10 % of the smallest diameter "
                f"(at t_c = 5e-4 s: R_rho = 4 10.3 %, R_d = 2 with R_rho = 4 18.7 %, R_d = 3 23.5 %); "
                f"contacts.t_c <= {t_c_max:.3g} s keeps overlaps within it"
            ),
            stacklevel=3,
        )
    check_retire(scene, source=source)
    check_stop_when(scene, source=source)


def check_stop_when(scene: Mapping[str, Any], *, source: str) -> None:
    """Checks of ``run.stop_when`` (heap scenes): the check interval against the dumps and the run."""
    from granmix.core.schema import optional_block

    run = scene["run"]
    block = optional_block("scene", "run.stop_when", scene)
    if block is None:
        return
    ratio = float(block["check_interval"]) / float(run["dump_interval"])
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise ConfigError(
            f"{source}: run.stop_when.check_interval = {block['check_interval']!r} s must be a whole multiple of "
            f"run.dump_interval = {run['dump_interval']!r} s: a check analyses the dumps written up to it"
        )
    if float(block["check_interval"]) >= float(run["duration"]):
        raise ConfigError(
            f"{source}: run.stop_when.check_interval = {block['check_interval']!r} s is not shorter than run.duration = "
            f"{run['duration']!r} s, so the run could never stop early; shorten it or leave run.stop_when out"
        )


def check_retire(scene: Mapping[str, Any], *, source: str) -> None:
    """Checks of ``run.retire`` (heap scenes): the interval against the dumps and the run, skin within depth."""
    from granmix.core.schema import optional_block

    run = scene["run"]
    block = optional_block("scene", "run.retire", scene)
    if block is None or block["interval"] is None:
        return
    interval = float(block["interval"])
    ratio = interval / float(run["dump_interval"])
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise ConfigError(
            f"{source}: run.retire.interval = {block['interval']!r} s must be a whole multiple of run.dump_interval = "
            f"{run['dump_interval']!r} s: a retirement reads the dump written at its step "
            "(run.retire.interval: null turns retirement off)"
        )
    if interval >= float(run["duration"]):
        raise ConfigError(
            f"{source}: run.retire.interval = {block['interval']!r} s is not shorter than run.duration = "
            f"{run['duration']!r} s, so nothing would be retired; shorten it, or set run.retire.interval: null "
            "(or leave run.retire out) to turn retirement off"
        )
    depth, skin = block["depth"], block["skin"]
    if skin > depth:
        raise ConfigError(
            f"{source}: run.retire.skin = {skin!r} must not exceed run.retire.depth = {depth!r} (large diameters): "
            "the held skin lies between the flowing layer and the retired deposit"
        )


def check_run(scene: Mapping[str, Any], *, source: str) -> None:
    """Checks of the ``run`` block shared by every scene kind (heap, chute).

    The time step against the stability and accuracy limits, and the output intervals
    against the time step and the duration; :class:`ConfigError` on failure.
    """
    check_finite(scene, source=source)
    con, run = scene["contacts"], scene["run"]
    n = run["steps_per_collision"]
    if n < MIN_STABLE_STEPS_PER_COLLISION:
        raise ConfigError(
            f"{source}: run.steps_per_collision = {n}: dt = t_c/{n} is unstable: dt = t_c/8 exceeded the overlap "
            f"limit in the stability battery (docs/stability.md: overlaps of 14.1 % of the smallest diameter "
            f"between particles and 19.2 % against a wall, 10 % allowed; at t_c = 5e-5 s particles thrown at "
            f"8.6 times their free-fall speed), and from t_c/5 on LIGGGHTS lost particles; "
            f"use run.steps_per_collision >= {MIN_STEPS_PER_COLLISION}"
        )
    if n < MIN_STEPS_PER_COLLISION:
        raise ConfigError(
            f"{source}: run.steps_per_collision = {n}: dt = t_c/{n} is coarser than the safety limit "
            f"t_c/{MIN_STEPS_PER_COLLISION}: in LIGGGHTS a binary collision then lasts more than 5 % shorter than t_c "
            f"and its restitution is off by up to 30 % (docs/stability.md), and at t_c/10 the demo heap's bed never came "
            f"to rest (docs/accuracy.md); use run.steps_per_collision >= {MIN_STEPS_PER_COLLISION}"
        )
    dt = con["t_c"] / n
    for field in ("dump_interval", "restart_interval", "thermo_interval"):
        if run[field] < dt:
            raise ConfigError(f"{source}: run.{field} = {run[field]!r} s is shorter than the time step {dt:.4g} s")
    if run["dump_interval"] > run["duration"]:
        raise ConfigError(
            f"{source}: run.dump_interval = {run['dump_interval']!r} s exceeds run.duration = {run['duration']!r} s: "
            "the run would write no particle dump"
        )
