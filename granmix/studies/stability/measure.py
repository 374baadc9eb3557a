"""What a battery run measured, and the verdict on it.

Every run is measured by the engine itself (``templates/heap_stability.liggghts.j2``
samples the indicators every few steps into
:data:`granmix.scenes.battery.SAMPLES_FILE`) and by its log and last dump
(:func:`measure_run`):

- the largest particle-particle and particle-wall overlap, over the smallest diameter
  present in the scene;
- the kinetic energy (translation and rotation) over the most that gravity and the
  inlet speed can have supplied to the particles present (energy conservation makes
  this ratio at most 1 in any correct run; numerical heating pushes it above);
- the largest particle speed over the free-fall speed from the top of the feed region;
- particles lost by LIGGGHTS or found outside the walls in the last dump;
- neighbour-list dangerous builds;
- the insertion shortfall against the requested feed.

:func:`judge` names every indicator beyond its :class:`~granmix.studies.stability.cases.Thresholds`
and :func:`verdict_of` turns the reasons into ``pass``, ``warn`` or ``fail``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from granmix.core.constants import GRAVITY
from granmix.scenes.battery import SAMPLES_FILE
from granmix.studies.stability.cases import THRESHOLDS, Thresholds

__all__ = ["SAMPLE_COLUMNS", "WALLS", "read_samples", "frame_overlaps", "Indicators", "measure_run", "judge", "verdict_of"]

_DANGEROUS = re.compile(r"^Dangerous builds = (\d+)", re.M)
_LOST = re.compile(r"Lost atoms: original (\d+) current (\d+)")
_THERMO = re.compile(r"^\s*(\d+)\s+(\d+)\s+(\S+)\s+(\S+)\s*$")
#: Columns of the samples file, in the order of the template's ``fix ave/time``.
SAMPLE_COLUMNS: tuple[str, ...] = (
    "step", "pair", "wall_x0", "wall_x1", "wall_y0", "wall_y1", "wall_bottom", "speed_ratio", "ke", "mass", "mass_z",
)
WALLS: tuple[str, ...] = ("wall_x0", "wall_x1", "wall_y0", "wall_y1", "wall_bottom")


def read_samples(path: str | Path) -> np.ndarray:
    """The battery template's samples as an (M, 11) array in :data:`SAMPLE_COLUMNS` order.

    Reductions over no particles (before the first insertion) come out of LIGGGHTS as
    -1e20; they are returned as NaN. Lines that are not complete rows (a run killed
    while writing) are skipped.
    """
    rows = []
    p = Path(path)
    if not p.exists():
        return np.empty((0, len(SAMPLE_COLUMNS)))
    with p.open(errors="replace") as fh:
        for line in fh:
            if line.startswith("#"):
                continue
            parts = line.split()
            if len(parts) != len(SAMPLE_COLUMNS):
                continue
            try:
                rows.append([float(v) for v in parts])
            except ValueError:
                continue
    data = np.array(rows, dtype=float).reshape(-1, len(SAMPLE_COLUMNS))
    data[data < -1e19] = np.nan
    return data


def frame_overlaps(
    positions: np.ndarray, radii: np.ndarray, *, width: float, gap: float, angle_deg: float,
) -> tuple[float, float]:
    """Largest pair and wall overlap of one frame, from positions alone, m.

    An independent check of the engine's samplers: nearest pairs from a k-d tree,
    walls from the heap geometry (x = 0, x = W, y = 0, y = T, bottom
    ``z = (W - x) tan(theta)``).

    Parameters
    ----------
    positions : (N, 3) ndarray
        Particle centres, m.
    radii : (N,) ndarray
        Particle radii, m.
    width, gap : float
        Heap width and gap, m.
    angle_deg : float
        Bottom angle, degrees.

    Returns
    -------
    (float, float)
        Largest pair overlap and largest wall overlap, m (0 when nothing touches).

    >>> pos = np.array([[0.01, 0.002, 0.05], [0.01195, 0.002, 0.05]])
    >>> pair, wall = frame_overlaps(pos, np.array([0.001, 0.001]), width=0.06, gap=0.007, angle_deg=0)
    >>> round(pair * 1e6, 3), round(wall * 1e6, 3)
    (50.0, 0.0)
    """
    from scipy.spatial import cKDTree

    pos = np.asarray(positions, dtype=float)
    rad = np.asarray(radii, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3 or rad.shape != (pos.shape[0],):
        raise ValueError(f"positions must be (N, 3) and radii (N,); got {pos.shape} and {rad.shape}")
    pair = 0.0
    if len(pos) > 1:
        pairs = cKDTree(pos).query_pairs(r=2.0 * float(rad.max()), output_type="ndarray")
        if len(pairs):
            dist = np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)
            pair = max(0.0, float(np.max(rad[pairs[:, 0]] + rad[pairs[:, 1]] - dist)))
    wall = 0.0
    if len(pos):
        theta = math.radians(angle_deg)
        x, y, z = pos.T
        dist_bottom = z * math.cos(theta) - (width - x) * math.sin(theta)
        walls = np.stack([x, width - x, y, gap - y, dist_bottom])
        wall = max(0.0, float(np.max(rad - walls)))
    return pair, wall


@dataclass
class Indicators:
    """What one battery run measured (NaN where the run produced no data)."""

    steps_done: int = 0
    particles: int = 0
    inserted: int = 0
    pair_overlap: float = math.nan
    wall_overlap: float = math.nan
    worst_wall: str = ""
    energy_ratio: float = math.nan
    speed_ratio: float = math.nan
    dangerous_builds: int = 0
    lost: int = 0
    outside: int = 0
    shortfall: float = math.nan
    mass_shortfall: float = math.nan
    last_dump_pair_overlap: float = math.nan
    last_dump_wall_overlap: float = math.nan


def measure_run(rundir: str | Path) -> Indicators:
    """Read a battery run's samples, log and last dump into :class:`Indicators`.

    Works on finished and on failed runs (with whatever they wrote). Overlaps are
    fractions of the smallest diameter in the scene; the energy ratio is
    ``KE / (M (v0^2/2 + g z_top) - g sum(m z))`` at each sample, maximised over time.

    Parameters
    ----------
    rundir : str or Path
        A run directory written by :func:`granmix.studies.stability.run.render_case`.
    """
    from granmix.runs.rundir import load_run

    out = Path(rundir)
    scene, derived = load_run(out)
    ind = Indicators()
    _from_samples(ind, read_samples(out / SAMPLES_FILE), derived)
    log = out / "log.liggghts"
    _from_log(ind, log.read_text(errors="replace") if log.exists() else "", derived)
    _from_last_dump(ind, out, scene, derived)
    return ind


def _from_samples(ind: Indicators, samples: np.ndarray, derived: Mapping[str, Any]) -> None:
    """Overlaps, speed and energy ratio from the engine's samples (:func:`read_samples`)."""
    if not len(samples):
        return
    d_min = derived["d_min"]
    col = {name: samples[:, k] for k, name in enumerate(SAMPLE_COLUMNS)}
    ind.steps_done = int(col["step"][-1])
    if np.isfinite(col["pair"]).any():
        ind.pair_overlap = max(0.0, float(np.nanmax(col["pair"]))) / d_min
    walls = np.stack([col[w] for w in WALLS])
    if np.isfinite(walls).any():
        worst = np.nanmax(walls, axis=1)
        ind.wall_overlap = max(0.0, float(np.nanmax(worst))) / d_min
        ind.worst_wall = WALLS[int(np.nanargmax(worst))].removeprefix("wall_")
    if np.isfinite(col["speed_ratio"]).any():
        ind.speed_ratio = float(np.nanmax(col["speed_ratio"]))
    s = derived["stability"]
    supply = col["mass"] * (0.5 * s["inlet_speed_sq"] + GRAVITY * s["z_top"]) - GRAVITY * col["mass_z"]
    ok = (col["mass"] > 0) & (supply > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(ok, col["ke"] / np.where(ok, supply, 1.0), np.nan)
    if (~np.isfinite(col["ke"]) & (col["mass"] > 0)).any():
        ind.energy_ratio = math.inf
    elif np.isfinite(ratio).any():
        ind.energy_ratio = float(np.nanmax(ratio))


def _from_log(ind: Indicators, log: str, derived: Mapping[str, Any]) -> None:
    """Insertions, shortfalls, dangerous builds, lost particles and the last thermo line."""
    from granmix.runs.runner import LogMonitor, expected_inserted_mass, expected_inserted_particles, feed_shortfall

    feed = LogMonitor(int(derived.get("steps_total", 0)))  # the totals of every insertion fix (a rising feed has one per stage)
    for line in log.splitlines():
        feed.feed(line)
    ind.inserted, inserted_mass, last_insert = feed.total_inserted, feed.total_mass, feed.last_insert_step
    expected = expected_inserted_mass(dict(derived), last_insert)
    ind.mass_shortfall = max(0.0, 1.0 - inserted_mass / expected) if expected > 0 else math.nan
    # The engine controls the number of particles per event; the inserted mass also
    # carries the random draw of the composition (large when a few heavy particles make
    # much of the mass), so the battery counts the shortfall in particles.
    requested = expected_inserted_particles(dict(derived), last_insert)
    ind.shortfall = feed_shortfall(dict(derived), ind.inserted, last_insert) if requested > 0 else math.nan
    ind.dangerous_builds = sum(int(v) for v in _DANGEROUS.findall(log))
    lost = _LOST.findall(log)
    if lost:
        ind.lost = int(lost[-1][0]) - int(lost[-1][1])
    thermo = [m for m in (_THERMO.match(line) for line in log.splitlines()) if m]
    if thermo:
        ind.particles = int(thermo[-1].group(2))
        ind.steps_done = max(ind.steps_done, int(thermo[-1].group(1)))


def _from_last_dump(ind: Indicators, rundir: Path, scene: Mapping[str, Any], derived: Mapping[str, Any]) -> None:
    """Overlaps recomputed from the last dump (:func:`frame_overlaps`), and particles outside the walls."""
    from granmix.measure.dumps import dump_files, read_frames

    dumps = dump_files(rundir)
    if not dumps:
        return
    frame = None
    for frame in read_frames(dumps[-1]):
        pass
    if frame is None or not len(frame):
        return
    types = frame["type"].astype(int)
    if "radius" in frame:
        radii = frame["radius"]
    else:
        diameter = {int(t): v["diameter"] for t, v in derived["types"].items()}
        radii = np.array([0.5 * diameter[t] for t in types])
    pos = np.column_stack([frame["x"], frame["y"], frame["z"]])
    geo = scene["geometry"]
    pair, wall = frame_overlaps(pos, radii, width=geo["width"], gap=geo["gap"], angle_deg=geo["bottom_angle"])
    d_min = derived["d_min"]
    ind.last_dump_pair_overlap, ind.last_dump_wall_overlap = pair / d_min, wall / d_min
    theta = math.radians(geo["bottom_angle"])
    x, y, z = pos.T
    beyond = (x < 0) | (x > geo["width"]) | (y < 0) | (y > geo["gap"]) | (z * math.cos(theta) - (geo["width"] - x) * math.sin(theta) < 0)
    ind.outside = int(beyond.sum())


def judge(ind: Indicators, error: str | None = None, thresholds: Thresholds = THRESHOLDS) -> list[str]:
    """Reasons a row fails (empty when it passes).

    Parameters
    ----------
    ind : Indicators
        The measurements.
    error : str, optional
        The first line of a :class:`~granmix.core.errors.SimulationError`, if the run failed.
    thresholds : Thresholds
        The limits.
    """
    t = thresholds
    reasons = []
    if error:
        reasons.append("run failed")

    def over(value: float, limit: float) -> bool:
        return not math.isnan(value) and value > limit

    if over(ind.pair_overlap, t.pair_overlap):
        reasons.append(f"pair overlap {ind.pair_overlap:.1%} > {t.pair_overlap:.0%}")
    if over(ind.wall_overlap, t.wall_overlap):
        reasons.append(f"wall overlap {ind.wall_overlap:.1%} > {t.wall_overlap:.0%}")
    if over(ind.energy_ratio, t.energy_ratio):
        reasons.append(f"energy ratio {ind.energy_ratio:.3g} > {t.energy_ratio:g}")
    if over(ind.speed_ratio, t.speed_ratio):
        reasons.append(f"speed ratio {ind.speed_ratio:.3g} > {t.speed_ratio:g}")
    if ind.dangerous_builds > t.dangerous_builds:
        reasons.append(f"{ind.dangerous_builds} dangerous builds")
    if ind.lost + ind.outside > t.lost:
        reasons.append(f"{ind.lost} lost, {ind.outside} outside the walls")
    if over(ind.shortfall, t.shortfall):
        reasons.append(f"feed {ind.shortfall:.1%} short")
    return reasons


def verdict_of(reasons: list[str]) -> str:
    """``pass`` without reasons; ``warn`` when every reason is an overlap; else ``fail``.

    Deep overlaps alone come from soft contacts between particles of very different
    mass: the run stays stable and a shorter ``t_c`` cures them, so validation warns
    (:class:`~granmix.core.errors.SoftContactWarning`). Everything else (a failed run,
    created energy, thrown particles, dangerous builds, lost particles, a short feed) is
    unsafe and validation refuses it.
    """
    if not reasons:
        return "pass"
    return "warn" if all("overlap" in r for r in reasons) else "fail"
