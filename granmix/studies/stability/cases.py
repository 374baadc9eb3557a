"""The stability battery's cases and the limits its indicators are judged against.

Each :class:`Case` is a tiny-scale heap (the ``tiny`` preset, a fraction of a second
of filling, one rank) with one thing pushed to or past its limit: the time step
``N = t_c / dt``, a ten times shorter collision time, the size and density ratios,
feeds at and near ``c_l = 0`` and ``1``, and gaps at and below the narrowest that
validation allows (:func:`battery`). The scenes go through
:func:`granmix.scenes.battery.resolve_battery_scene`, which skips the cross-field
safety checks, since finding those limits is the battery's purpose; a row passes when
every indicator (:mod:`granmix.studies.stability.measure`) is within
:data:`THRESHOLDS`.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["BASE_PRESET", "BASE_RUN", "QUICK_DURATION", "Thresholds", "THRESHOLDS", "Case", "battery", "scene_spec"]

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


def scene_spec(row: Mapping[str, Any]) -> dict[str, Any]:
    """The user-level scene of a table row (as :func:`granmix.scenes.layering.load_scene` takes it)."""
    return copy.deepcopy(json.loads(row["scene"]))
