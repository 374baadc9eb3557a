"""Binary collisions in LIGGGHTS against the time step: how far ``t_c`` and ``e`` drift at small ``N``.

:func:`collision_sweep` runs head-on collisions of the battery's base scene
(:func:`granmix.scenes.collision.measure_collision`) at several ``N = t_c / dt`` and
contact phases and keeps the worst errors; :func:`collision_markdown` tabulates them
for ``battery.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from granmix.studies.stability.cases import BASE_PRESET

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["COLLISION_STEPS", "COLLISION_PHASES", "COLLISION_PAIRS", "collision_sweep", "collision_markdown"]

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

    Parameters
    ----------
    steps : sequence of int
        The ``N = t_c / dt`` to sweep.
    phases : int
        Contact phases per ``N`` and pair.
    liggghts : str
        LIGGGHTS executable.

    Returns
    -------
    pandas.DataFrame
        One row per ``(N, pair)``: ``t_c_error`` and ``restitution_error`` (signed,
        the largest in magnitude over the phases).
    """
    import pandas as pd

    from granmix.scenes.collision import INITIAL_GAP, measure_collision
    from granmix.scenes.layering import load_scene

    scene = load_scene(BASE_PRESET)
    diameter = {"small": scene["species"]["d_s"], "large": scene["species"]["d_s"] * scene["species"]["R_d"]}
    rows = []
    for n in steps:
        dt = scene["contacts"]["t_c"] / n
        for pair in COLLISION_PAIRS:
            gap0 = INITIAL_GAP * 0.5 * diameter[pair[0]]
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
    """The collision sweep as a Markdown table (errors in %).

    >>> import pandas as pd
    >>> print(collision_markdown(pd.DataFrame([{"N": 10, "pair": "small-wall", "phases": 8,
    ...                                        "t_c_error": 0.0712, "restitution_error": -0.01}])), end="")
    | N | pair | phases | worst t_c error % | worst restitution error % |
    | --- | --- | --- | --- | --- |
    | 10 | small-wall | 8 | +7.12 | -1.00 |
    """
    lines = ["| N | pair | phases | worst t_c error % | worst restitution error % |", "| --- | --- | --- | --- | --- |"]
    for r in table.to_dict("records"):
        lines.append(f"| {r['N']} | {r['pair']} | {r['phases']} | {100 * r['t_c_error']:+.2f} | {100 * r['restitution_error']:+.2f} |")
    return "\n".join(lines) + "\n"

