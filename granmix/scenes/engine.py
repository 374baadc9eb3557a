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
#: Relative size offsets of the discrete sizes that stand for a spread species, in
#: units of the half-width ``size_spread``: the sizes run from ``d (1 - s)`` to ``d (1 + s)``.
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
    """The particle types of the feed, each with its LIGGGHTS type and template.

    One type per species, or with a size spread (``species.size_spread = s > 0``) one
    type per discrete size ``d (1 + s k)``, ``k`` in :data:`SPREAD_OFFSETS`, each with
    an equal share of its species' volume: every size then gets the contact constants
    of its own mass (:func:`engine_block`), so each type pair collides with the
    scene's ``t_c`` and ``e``. Each entry has ``species``, ``diameter`` (m, the size
    itself), ``nominal_diameter`` (m, the species'), ``size_offset`` ``k``, ``density``
    (kg/m^3), ``volume_fraction`` and ``mass_fraction`` in the feed, ``type`` and
    ``templates`` (one: radius m, mass fraction).

    >>> scene = {"species": {"d_s": 0.002, "R_d": 1.5, "R_rho": 1.0, "rho_s": 1000.0, "size_spread": 0.1},
    ...          "feed": {"c_l": 0.5}}
    >>> [(t["type"], t["species"], round(t["diameter"] * 1e3, 2)) for t in feed_species(scene)][3:7]
    [(4, 'small', 2.1), (5, 'small', 2.2), (6, 'large', 2.7), (7, 'large', 2.85)]
    """
    sp, c_l = scene["species"], scene["feed"]["c_l"]
    rho_l = sp["R_rho"] * sp["rho_s"]
    w_l = mass_fraction_large(c_l, rho_l, sp["rho_s"])
    candidates = [
        {"species": "small", "diameter": sp["d_s"], "density": sp["rho_s"], "volume_fraction": 1.0 - c_l, "mass_fraction": 1.0 - w_l},
        {"species": "large", "diameter": sp["R_d"] * sp["d_s"], "density": rho_l, "volume_fraction": c_l, "mass_fraction": w_l},
    ]
    spread = sp["size_spread"]
    offsets = SPREAD_OFFSETS if spread > 0 else (0.0,)
    types: list[dict[str, Any]] = []
    for s in (c for c in candidates if c["volume_fraction"] > 0.0):
        for k in offsets:
            d = s["diameter"] * (1.0 + spread * k)
            types.append({**s, "diameter": d, "nominal_diameter": s["diameter"], "size_offset": k,
                          "volume_fraction": s["volume_fraction"] / len(offsets),
                          "mass_fraction": s["mass_fraction"] / len(offsets)})
    for atom_type, t in enumerate(types, start=1):
        t["type"] = atom_type
        t["templates"] = [{"radius": 0.5 * t["diameter"], "mass_fraction": t["mass_fraction"]}]
    return types


def contact_model(contacts: Mapping[str, Any]) -> tuple[str, str]:
    """The LIGGGHTS granular model of the scene's contacts: its model words and its settings.

    The model is ``hooke/stiffness tangential history``, with ``rolling_friction
    epsd2`` when ``contacts.rolling_friction > 0``; the settings are
    ``tangential_damping off`` when ``contacts.tangential_damping == 0`` and
    ``limitForce on`` with ``contacts.limit_force``. The pair style takes the settings
    after the model, a ``wall/gran`` fix at the end of its line (LIGGGHTS reads them
    only there). The defaults leave the model as it always was.

    >>> contact_model({})
    ('hooke/stiffness tangential history', '')
    >>> contact_model({"rolling_friction": 0.05, "tangential_damping": 0.0, "limit_force": True})
    ('hooke/stiffness tangential history rolling_friction epsd2', 'tangential_damping off limitForce on')
    """
    words = ["hooke/stiffness", "tangential", "history"]
    if float(contacts.get("rolling_friction", 0.0)) > 0.0:
        words += ["rolling_friction", "epsd2"]
    settings = []
    if float(contacts.get("tangential_damping", 1.0)) == 0.0:
        settings += ["tangential_damping", "off"]
    if contacts.get("limit_force", False):
        settings += ["limitForce", "on"]
    return " ".join(words), " ".join(settings)


def contact_delivery(contacts: Mapping[str, Any], steps_per_collision: int) -> dict[str, Any]:
    """The restitution the constants are built from, and what the time step delivers.

    ``input_restitution`` is ``contacts.restitution`` itself (``restitution_target:
    nominal``) or the one that delivers it at ``N = steps_per_collision``
    (``delivered``, :func:`granmix.scenes.contacts.input_restitution`). ``t_c_s`` (s),
    ``restitution`` (mean over contact phases) and ``restitution_worst_phase`` are what
    a binary collision delivers at ``N``: the same for every type pair and the walls.

    >>> d = contact_delivery({"t_c": 5e-4, "restitution": 0.2, "restitution_target": "nominal"}, 20)
    >>> d["input_restitution"], round(d["restitution"], 3), round(d["t_c_s"] * 1e3, 3)
    (0.2, 0.184, 0.484)
    """
    from granmix.scenes.contacts import delivered_contact, input_restitution

    target = contacts.get("restitution_target", "nominal")
    limit = bool(contacts.get("limit_force", False))
    e = float(contacts["restitution"])
    e_in = input_restitution(e, steps_per_collision, limit_force=limit) if target == "delivered" else e
    got = delivered_contact(float(contacts["t_c"]), e_in, steps_per_collision, limit_force=limit)
    return {"target": target, "input_restitution": e_in, "steps_per_collision": steps_per_collision,
            "t_c_s": got.t_c, "restitution": got.restitution, "restitution_worst_phase": got.restitution_worst}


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
    delivery = contact_delivery(con, int(run["steps_per_collision"]))
    model, settings = contact_model(con)
    matrix = type_matrix(masses, t_c=con["t_c"], restitution=delivery["input_restitution"], kt_over_kn=con["kt_over_kn"],
                         gammat_over_gamman=float(con.get("tangential_damping", 1.0)))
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
        "contact_model": model,
        "contact_settings": settings,
        "rolling_friction": float(con.get("rolling_friction", 0.0)),
        "contact_delivery": delivery,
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
    env.filters["words"] = lambda text: f" {text}" if text else ""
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
    start_step: int = 0,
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
    start_step : int
        The step the input starts at (that of ``resume_from``; 0 for a fresh start):
        a scene whose feed rises (``derived["feed_stages"]``) sets up the stage that
        holds it and switches to each later stage this process reaches (``feed_legs``).

    The template is ``derived["template"]``, so other scene kinds that extend
    ``base.liggghts.j2`` reuse the runner and its resume logic unchanged.
    """
    template = environment().get_template(derived["template"])
    # run directories rendered before the derived block carried gravity had 9.81 written in
    derived = {"gravity": GRAVITY, **derived}
    end_step = int(segment["end_step"]) if segment else int(derived["steps_total"])
    legs = feed_legs(derived.get("feed_stages") or [], start_step, end_step)
    return template.render(scene=scene, d=derived, resume_from=resume_from, segment=segment, feed_legs=legs)


def feed_legs(stages: list[Mapping[str, Any]], start_step: int, end_step: int) -> list[dict[str, Any]]:
    """The feed stages one engine process passes through, from ``start_step`` to ``end_step``.

    Each leg is its stage (``start_step``, ``z_lo``, ``z_hi`` m, ``seed``) with its index
    ``k``, ``switch_step``, the step at which the process puts it in place (its own
    start, or ``start_step`` for the stage the process starts in), and the LIGGGHTS ids
    of its insertion fix and region (``ins``/``feedreg`` for the first stage, so that a
    restart written in it restores the insertion's state; ``ins<k>``/``feedreg<k>``
    after). An empty list when the scene's feed does not rise.

    >>> st = [{"start_step": 0}, {"start_step": 100}, {"start_step": 200}]
    >>> [(g["k"], g["switch_step"]) for g in feed_legs(st, 150, 300)]
    [(1, 150), (2, 200)]
    >>> [g["k"] for g in feed_legs(st, 0, 200)]
    [0, 1]
    """
    legs: list[dict[str, Any]] = []
    for k, stage in enumerate(stages):
        nxt = stages[k + 1]["start_step"] if k + 1 < len(stages) else None
        if nxt is not None and nxt <= start_step:
            continue
        if stage["start_step"] >= end_step and legs:
            break
        suffix = "" if k == 0 else str(k)
        legs.append({**stage, "k": k, "switch_step": max(int(stage["start_step"]), start_step),
                     "fix_id": f"ins{suffix}", "region_id": f"feedreg{suffix}"})
    return legs
