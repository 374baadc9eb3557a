"""What a grid costs before it runs: plain heaps, retiring heaps, and self-stopping ones.

:func:`plan_grid` prices every case of a grid once, as configured and as a plain heap,
and (when asked) as a retiring heap and as a self-stopping one. A self-stopping case
(``run.stop_when``) ends at the first check that decides its class; when that happens
is estimated from the model's predicted offset and the uncertainty measured in the
40 cm heap (docs/cost.md), so the estimate is only as good as the model's offset. A
case the estimate leaves undecided runs to its full duration.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from granmix.core.constants import MIXED_BAND

#: Start-up transient of the 40 cm heap, s: its deposit was steady from 6 s on at
#: c_l = 0.1 and 0.6 (docs/accuracy.md, docs/cost.md). Scaled with the square of the
#: heap width for other heaps (the demo's 0.5 s is close to 6 s x (0.1 / 0.4)^2).
TRANSIENT_40CM_S = 6.0
#: Standard error of xbar_l of a 40 cm heap once it has 2 s of steady deposit, and from
#: then on: measured 0.011 to 0.012 from 8 to 16 s at R_d = 1.5, R_rho = 1, c_l = 0.1
#: (docs/cost.md: the error does not fall with the length of the deposit).
SE_STEADY = 0.012
#: Steady deposit the analysis needs before its first decision, s.
FIRST_DECISION_AFTER_S = 2.0


@dataclass(frozen=True)
class StopEstimate:
    """When a self-stopping case is expected to stop.

    Attributes
    ----------
    time_s : float
        Simulated time at which it stops, s (the run's duration when undecided).
    decided : bool
        Whether the estimate expects a decision before the duration.
    offset : float
        The predicted offset ``xbar_l - 0.5`` it rests on.
    """

    time_s: float
    decided: bool
    offset: float


def expected_stop(scene: Mapping[str, Any], offset: float, rule: Mapping[str, Any]) -> StopEstimate:
    """When a case whose true offset is ``offset`` stops under ``rule`` (``run.stop_when``).

    The first check after :data:`FIRST_DECISION_AFTER_S` s of steady deposit decides
    rising or sinking when ``|offset| - z u > band`` with ``u = hypot(SE_STEADY,
    se_floor)``, confirmed on ``confirm`` checks in a row; a mixed decision needs
    ``|offset| + z u <= band``. Otherwise (or with a ``se`` target below the floor)
    the case runs to ``run.duration``.

    >>> from granmix.scenes.layering import load_scene
    >>> paper = load_scene("paper")
    >>> rule = {"check_interval": 2, "z": 2, "se": None, "se_floor": 0.01, "confirm": 2}
    >>> expected_stop(paper, 0.3, rule).time_s, expected_stop(paper, 0.02, rule).time_s
    (10.0, 40.0)
    """
    duration = float(scene["run"]["duration"])
    width = float(scene["geometry"]["width"])
    t_first = TRANSIENT_40CM_S * (width / 0.4) ** 2 + FIRST_DECISION_AFTER_S
    every = float(rule["check_interval"])
    t_check = every * math.ceil(t_first / every - 1e-9) + every * (max(1, int(rule.get("confirm", 1))) - 1)
    u = math.hypot(SE_STEADY, float(rule.get("se_floor", 0.0)))
    z = float(rule["z"])
    decided = abs(offset) - z * u > MIXED_BAND or abs(offset) + z * u <= MIXED_BAND
    if rule.get("se") is not None and u <= float(rule["se"]):
        decided = True
    if not decided or t_check >= duration:
        return StopEstimate(time_s=duration, decided=False, offset=offset)
    return StopEstimate(time_s=t_check, decided=True, offset=offset)


def predicted_offsets(cases: list[Any], coefficients: str | None) -> dict[str, float]:
    """The continuum model's offset of each heap case (``{case id: offset}``); empty without a set."""
    if not coefficients:
        return {}
    import numpy as np

    from granmix.model import continuum
    from granmix.model.coefficients import load_coefficients
    from granmix.scenes.heap import FLOW_LAYER_DEPTH_D_L

    cs = load_coefficients(coefficients)
    out: dict[str, float] = {}
    for c in cases:
        sp, geo, feed = c.scene["species"], c.scene["geometry"], c.scene["feed"]
        R_d, d_s = float(sp["R_d"]), float(sp["d_s"])
        sol = continuum.solve_heap(np.array([R_d]), np.array([float(sp["R_rho"])]), np.array([float(feed["c_l"])]), cs,
                                   L=float(geo["width"]), delta=FLOW_LAYER_DEPTH_D_L * R_d * d_s, d_s=d_s,
                                   q=float(feed["q"]), warn=False)
        out[c.id] = float(sol.offset[0])
    return out


def plan_grid(grid: Any, series: list[Any], *, retire: list[float] | None = None,
              stop_rule: Mapping[str, Any] | None = None) -> tuple[list[tuple[str, dict[str, float]]], dict[str, float]]:
    """Core-hours of every series of a grid (each case counted once) and of the whole grid.

    Variants: ``as configured``, ``plain``; with ``retire`` (interval s, depth in large
    diameters) ``retiring``; with ``stop_rule`` (a ``run.stop_when`` block)
    ``retiring + stopping`` (or ``stopping`` without ``retire``), each case priced at
    its :func:`expected_stop` time with the model's predicted offset.
    """
    from granmix.core.schema import deep_merge
    from granmix.scenes.cost import estimate_cost

    def hours(scene: Mapping[str, Any]) -> float:
        return estimate_cost(scene, 1, scene_type=grid.scene_type).core_seconds / 3600.0

    unique: dict[str, Any] = {}
    for s in series:
        for c in s.cases:
            unique.setdefault(c.id, c)
    offsets = predicted_offsets(list(unique.values()), grid.coefficients) if stop_rule is not None else {}
    seen: set[str] = set()
    rows: list[tuple[str, dict[str, float]]] = []
    totals: dict[str, float] = {}
    for s in series:
        sums: dict[str, float] = {}
        for c in s.cases:
            if c.id in seen:
                continue
            seen.add(c.id)
            run = {k: v for k, v in c.scene["run"].items() if k not in ("retire", "stop_when")}
            plain = {**c.scene, "run": run}
            got = {"as configured": hours(c.scene), "plain": hours(plain)}
            base = plain
            if retire is not None:
                base = deep_merge(plain, {"run": {"retire": {"interval": retire[0], "depth": retire[1]}}})
                got["retiring"] = hours(base)
            if stop_rule is not None and c.id in offsets:
                stop = expected_stop(c.scene, offsets[c.id], stop_rule)
                short = deep_merge(base, {"run": {"duration": stop.time_s}})
                got["retiring + stopping" if retire is not None else "stopping"] = hours(short)
            for k, v in got.items():
                sums[k] = sums.get(k, 0.0) + v
        rows.append((s.name, sums))
        for k, v in sums.items():
            totals[k] = totals.get(k, 0.0) + v
    return rows, totals
