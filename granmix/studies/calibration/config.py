"""A calibration's configuration and its grid of chute runs, with their size before they run.

A calibration file (``workflow/schemas/calibration.schema.yaml``) names the fit grid
``R_d x R_rho`` (less ``fit.exclude``), the initial ``c_l`` of each run, the seeds, the
held-out points and the seed repeats, and the chute fields every run shares.
:func:`load_calibration` checks it, :func:`cases` expands it into one :class:`Case` per
chute run, and :func:`plan` and :func:`runtime_minutes` size the runs with the one cost
model (:func:`granmix.scenes.cost.estimate_cost`).

A case's id is :func:`granmix.core.ids.case_id` of its resolved scene with numbers
``as-written``: the run directories and the shipped tables
(``granmix/data/coefficients/*.bins.csv``, ``*.costs.csv``) are keyed on it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from granmix.core.errors import ConfigError
from granmix.core.ids import case_id
from granmix.core.schema import deep_merge, load_schema, read_yaml, schema_defaults, validate


def _points(pts: Any) -> set[tuple[float, ...]]:
    return {tuple(map(float, pt)) for pt in pts}


def _check_grid(cfg: Mapping[str, Any], label: str) -> None:
    """The grid checks of :func:`load_calibration`."""
    for axis in ("R_d", "R_rho"):
        vals = cfg["fit"][axis]
        if any(b <= a for a, b in zip(vals, vals[1:])):
            raise ConfigError(f"{label}: fit.{axis} = {vals}: must be strictly increasing")
    grid = {(float(a), float(b)) for a in cfg["fit"]["R_d"] for b in cfg["fit"]["R_rho"]}
    for pt in cfg["fit"].get("exclude", []):
        if tuple(map(float, pt)) not in grid:
            raise ConfigError(f"{label}: fit.exclude point {pt} is not on the grid R_d {cfg['fit']['R_d']} x "
                              f"R_rho {cfg['fit']['R_rho']}")
    if len(grid) - len(_points(cfg["fit"].get("exclude", []))) < 1:
        raise ConfigError(f"{label}: fit.exclude leaves no grid point to fit")
    for pt in cfg["held_out"]:
        if tuple(map(float, pt)) in grid:
            raise ConfigError(f"{label}: held_out point {pt} is on the fit grid; a held-out point must not be fitted")
        if pt[0] < 1:
            raise ConfigError(f"{label}: held_out point {pt}: R_d must be >= 1")
    for pt in cfg["seed_repeat"].get("points", []):
        if tuple(map(float, pt)) not in grid:
            raise ConfigError(f"{label}: seed_repeat point {pt} is not on the fit grid")
    overlap = set(cfg["seed_repeat"].get("seeds", [])) & set(cfg["seeds"])
    if cfg["seed_repeat"].get("points") and overlap:
        raise ConfigError(f"{label}: seed_repeat.seeds {sorted(overlap)} are also grid seeds; a repeat needs other seeds")


def load_calibration(source: str | Path | Mapping[str, Any]) -> dict[str, Any]:
    """Read and check a calibration configuration (``workflow/schemas/calibration.schema.yaml``).

    Parameters
    ----------
    source : str, Path or mapping
        YAML file or parsed mapping.

    Returns
    -------
    dict
        The configuration with every default filled in.

    Raises
    ------
    ConfigError
        On a schema violation, a held-out point on the fit grid, a seed-repeat point
        off it, or a scene field the grid sets.
    """
    if isinstance(source, Mapping):
        label, data = "<dict>", dict(source)
    else:
        label, data = str(source), read_yaml(Path(source))
    data = validate(data, "calibration", source=label)
    cfg = deep_merge(schema_defaults(load_schema("calibration")), data)
    cfg.setdefault("scene", {})
    for section, key in (("species", "R_d"), ("species", "R_rho"), ("mixture", "c_l"), ("run", "seed")):
        if key in cfg["scene"].get(section, {}):
            raise ConfigError(f"{label}: scene.{section}.{key} is set by the calibration grid; remove it from scene")
    _check_grid(cfg, label)
    from granmix.scenes.chute import load_chute

    load_chute(cfg["scene"])  # the shared scene fields must make a valid chute on their own
    return cfg


@dataclass(frozen=True)
class Case:
    """One chute run of a calibration.

    Attributes
    ----------
    id : str
        Short stable hash of the resolved chute scene (its directory name).
    role : str
        ``"fit"``, ``"held_out"`` or ``"repeat"``.
    R_d, R_rho, c_l : float
        Size ratio, density ratio and initial large-particle volume fraction.
    seed : int
        Packing seed.
    scene : dict
        The resolved chute scene.
    """

    id: str
    role: str
    R_d: float
    R_rho: float
    c_l: float
    seed: int
    scene: dict[str, Any]

    def record(self) -> dict[str, Any]:
        """The case's ``case.json`` content: id, role and grid values."""
        return {"id": self.id, "role": self.role, "R_d": self.R_d, "R_rho": self.R_rho, "c_l": self.c_l,
                "seed": self.seed}


def fit_points(cfg: Mapping[str, Any]) -> list[tuple[Any, Any]]:
    """The fitted ``(R_d, R_rho)`` points: the grid's rectangle without ``fit.exclude``."""
    out = _points(cfg["fit"].get("exclude", []))
    return [(a, b) for a in cfg["fit"]["R_d"] for b in cfg["fit"]["R_rho"] if (float(a), float(b)) not in out]


def cases(cfg: Mapping[str, Any]) -> list[Case]:
    """Every chute run of a calibration, fit grid first, then held-out points, then repeats.

    A case's id is :func:`granmix.core.ids.case_id` of its scene with numbers
    ``as-written`` (the ids the shipped tables are keyed on); its scene is named
    ``chute-<id>``.
    """
    from granmix.scenes.chute import load_chute

    wanted: list[tuple[str, float, float, float, int]] = []
    for R_d, R_rho in fit_points(cfg):
        for seed in cfg["seeds"]:
            wanted += [("fit", R_d, R_rho, c, seed) for c in cfg["c_l"]]
    for R_d, R_rho in cfg["held_out"]:
        wanted += [("held_out", R_d, R_rho, c, cfg["seeds"][0]) for c in cfg["c_l"]]
    for R_d, R_rho in cfg["seed_repeat"].get("points", []):
        for seed in cfg["seed_repeat"].get("seeds", []):
            wanted += [("repeat", R_d, R_rho, c, seed) for c in cfg["c_l"]]
    out = []
    for role, R_d, R_rho, c_l, seed in wanted:
        point = {"species": {"R_d": float(R_d), "R_rho": float(R_rho)}, "mixture": {"c_l": float(c_l)}, "run": {"seed": int(seed)}}
        scene = load_chute(deep_merge(cfg["scene"], point))
        cid = case_id(scene, numbers="as-written")
        scene["name"] = f"chute-{cid}"
        out.append(Case(cid, role, float(R_d), float(R_rho), float(c_l), int(seed), scene))
    return out


def plan(cfg: Mapping[str, Any], *, throughput: float, jobs: int = 1) -> dict[str, Any]:
    """Size of a calibration before any core-hour is spent.

    Parameters
    ----------
    cfg : mapping
        A loaded calibration (:func:`load_calibration`).
    throughput : float
        Particle-steps per second that one single-rank run sustains (measure it with
        :func:`granmix.studies.calibration.runs.run_costs` on a few finished runs).
    jobs : int
        Runs executed side by side (one per core).

    Returns
    -------
    dict
        ``runs``, ``particle_steps`` (moving and frozen particles times steps, summed;
        :func:`granmix.scenes.chute.work`), ``largest_run`` (particles) and ``hours``
        (at the given throughput and jobs).
    """
    from granmix.scenes.chute import work

    runs = cases(cfg)
    sizes = [work(case.scene) for case in runs]
    total = sum(w.particle_steps for w in sizes)
    largest = max((w.particles for w in sizes), default=0)
    return {"runs": len(runs), "particle_steps": total, "largest_run": largest,
            "hours": total / (throughput * jobs) / 3600.0}


def runtime_minutes(case: Case, attempt: int = 1) -> int:
    """Scheduler wall-time limit of one single-rank chute run, min.

    The one cost model, :func:`granmix.scenes.cost.estimate_cost`: particles (bed plus
    frozen base) times steps over 5e6 particle-steps/s (5.5e6 per CPU-second measured
    for the chute on one rank), a factor 2 of margin, 5 minutes of start-up, rounded up
    to a whole minute; ``attempt`` scales it for a resubmitted job.
    """
    from granmix.scenes.cost import estimate_cost

    return estimate_cost(case.scene, 1, attempt, scene_type="chute").runtime_min
