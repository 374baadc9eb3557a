"""A sensitivity screen's configuration, its two-level design and the chute case of each run.

:func:`load_screen` checks a screen file (``workflow/schemas/sensitivity.schema.yaml``):
every factor's field must be a chute field, its two levels different and each a valid
chute on its own. :func:`two_level_design` is the ``runs x factors`` matrix of -1/+1
levels taken from the columns of a Sylvester-Hadamard matrix: balanced (each level in
half the rows) and orthogonal (every pair of columns uncorrelated), so each main effect
is estimated from all runs and free of the others. :func:`cases` expands a screen into
one :class:`ScreenCase` per design row, point and repeat.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from granmix.core.errors import ConfigError
from granmix.core.ids import case_id
from granmix.grids.cases import nest
from granmix.core.schema import deep_merge, dotted_fields, load_schema, read_yaml, schema_defaults, validate

#: Fields a factor may not vary: the points, the bed composition and the repeats set them.
RESERVED_FIELDS = ("species.R_d", "species.R_rho", "mixture.c_l", "run.seed")


def two_level_design(runs: int, factors: int) -> np.ndarray:
    """The ``runs x factors`` design of -1/+1 levels (columns 1.. of a Hadamard matrix).

    >>> d = two_level_design(8, 7)
    >>> d.shape, bool((d.sum(axis=0) == 0).all()), bool((d.T @ d == 8 * np.eye(7)).all())
    ((8, 7), True, True)
    """
    from scipy.linalg import hadamard

    if factors > runs - 1:
        raise ConfigError(f"{factors} factors need a design of more than {runs} runs (at most runs - 1 factors)")
    h = hadamard(runs)
    return np.asarray(h[:, 1:factors + 1], dtype=int)


def load_screen(source: str | Path | Mapping[str, Any]) -> dict[str, Any]:
    """Read and check a screen (the ``screen`` block with every default filled in).

    Raises
    ------
    ConfigError
        On a schema violation; a factor whose field is not a chute field (with a
        suggestion), is reserved, or whose levels are equal; too many factors for the
        design; or a level or point that does not make a valid chute.
    """
    from granmix.scenes.chute import load_chute

    if isinstance(source, Mapping):
        label, data = "<dict>", dict(source)
    else:
        label, data = str(source), read_yaml(Path(source))
    data = validate(data, "sensitivity", source=label)
    cfg = deep_merge(schema_defaults(load_schema("sensitivity"))["screen"], data["screen"])
    known = dotted_fields("chute")
    for name, f in cfg["factors"].items():
        where = f"{label}: screen.factors.{name}.field = {f['field']!r}"
        if f["field"] in RESERVED_FIELDS:
            raise ConfigError(f"{where}: the points, c_l and the repeats set it; a factor cannot vary it")
        if f["field"] not in known:
            from granmix.core.schema import suggest

            hint = suggest(f["field"], known)
            raise ConfigError(f"{where} is not a chute field" + (f"; did you mean {hint!r}?" if hint else ""))
        if f["low"] == f["high"]:
            raise ConfigError(f"{label}: screen.factors.{name}: low and high are both {f['low']!r}; a factor needs two levels")
    if len(cfg["factors"]) > cfg["runs"] - 1:
        raise ConfigError(f"{label}: screen.factors: {len(cfg['factors'])} factors need screen.runs > "
                          f"{len(cfg['factors'])}; allowed runs: 4, 8, 16, 32 (at most runs - 1 factors)")
    lo, hi = cfg["analysis"]["c_l_range"]
    if hi <= lo:
        raise ConfigError(f"{label}: screen.analysis.c_l_range = {[lo, hi]}: low must be below high")
    for name, f in cfg["factors"].items():  # every level must make a valid chute with the shared fields
        for level in ("low", "high"):
            try:
                load_chute(deep_merge(cfg["scene"], nest({f["field"]: f[level]})))
            except ConfigError as err:
                raise ConfigError(f"{label}: screen.factors.{name}.{level} = {f[level]!r}: {err}") from err
    return cfg


@dataclass(frozen=True)
class ScreenCase:
    """One chute run of a screen.

    Attributes
    ----------
    id : str
        Short stable hash of the resolved chute scene (its directory name).
    row : int
        Design row (0-based).
    repeat : int
        Repeat number (its seed is ``repeat + 1``).
    R_d, R_rho, c_l : float
        Size ratio, density ratio, initial large-particle volume fraction.
    levels : dict
        Factor name -> -1 or +1.
    values : dict
        Factor name -> the field's value in this run.
    scene : dict
        The resolved chute scene.
    """

    id: str
    row: int
    repeat: int
    R_d: float
    R_rho: float
    c_l: float
    levels: dict[str, int]
    values: dict[str, Any]
    scene: dict[str, Any]

    def record(self) -> dict[str, Any]:
        """The case's ``case.json`` content."""
        return {"id": self.id, "role": "screen", "row": self.row, "repeat": self.repeat, "R_d": self.R_d,
                "R_rho": self.R_rho, "c_l": self.c_l, "seed": self.repeat + 1, "levels": self.levels,
                "values": self.values}


def cases(cfg: Mapping[str, Any]) -> list[ScreenCase]:
    """Every chute run of a screen: point by point, row by row, repeat by repeat."""
    from granmix.scenes.chute import load_chute

    names = list(cfg["factors"])
    design = two_level_design(int(cfg["runs"]), len(names))
    out = []
    for R_d, R_rho in cfg["points"]:
        for row, levels in enumerate(design):
            for repeat in range(int(cfg["repeats"])):
                scene_over: dict[str, Any] = {"species": {"R_d": float(R_d), "R_rho": float(R_rho)},
                                              "mixture": {"c_l": float(cfg["c_l"])}, "run": {"seed": repeat + 1}}
                values = {}
                for name, level in zip(names, levels):
                    f = cfg["factors"][name]
                    values[name] = f["high"] if level > 0 else f["low"]
                    scene_over = deep_merge(scene_over, nest({f["field"]: values[name]}))
                scene = load_chute(deep_merge(cfg["scene"], scene_over))
                cid = case_id(scene)
                scene["name"] = f"screen-{cid}"
                out.append(ScreenCase(cid, row, repeat, float(R_d), float(R_rho), float(cfg["c_l"]),
                                      {n: int(v) for n, v in zip(names, levels)}, values, scene))
    return out


def plan(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """Runs, particle-steps and core-hours of a screen before it runs (the one cost model)."""
    from granmix.scenes.cost import estimate_cost

    runs = cases(cfg)
    costs = [estimate_cost(c.scene, 1, scene_type="chute") for c in runs]
    return {"runs": len(runs), "particle_steps": sum(c.particle_steps for c in costs),
            "core_hours": sum(c.core_seconds for c in costs) / 3600.0,
            "largest_run": max((c.particles for c in costs), default=0)}
