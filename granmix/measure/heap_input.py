"""What the heap analysis reads from a run: the particle types, then one pass over the frames.

:func:`load_scene` takes from ``scene.json["derived"]`` the fields the analysis uses.
:func:`track_frames` reads the dump frames once (shared among MPI ranks: whole files
when there are at least as many files as ranks, else the frames of one file
round-robin) and keeps, per frame, the free surface and the bottom of the flowing
layer in each streamwise bin (:mod:`granmix.measure.surface`) and, per particle id,
when it was first seen and last flowing (exact integer min/max over ranks, so the
parallel result is the serial one bit for bit), plus the last frame's particles.
The deposit is measured from these by :mod:`granmix.measure.heap_metrics`.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from granmix.core.errors import AnalysisError, ConfigError, DumpFormatError
from granmix.measure.dumps import Frame, read_frames
from granmix.measure.kinematics import FrameKinematics, frame_kinematics
from granmix.measure.parallel import Communicator
from granmix.measure.retired import RetiredParticles
from granmix.measure.surface import bin_index, free_surface, kth_of_flagged

__all__ = ["SceneInfo", "load_scene", "FramePlan", "FrameStats", "FinalFrame", "Tracks", "track_frames"]

#: Flowing-layer bottom: this quantile of the flowing particles' heights below the surface ...
BOTTOM_QUANTILE: float = 0.05
#: ... in a bin with at least this many of them.
BOTTOM_MIN_COUNT: int = 3
#: "Never seen" in the first-seen step of a particle id.
_BIG = np.iinfo(np.int64).max


# --------------------------------------------------------------------------- scene


@dataclass(frozen=True)
class SceneInfo:
    """What the analysis needs from ``scene.json["derived"]``.

    Attributes
    ----------
    types : dict of int to (str, float, float)
        Atom type -> (species "small"/"large", diameter (m), density (kg/m^3)).
    dt : float
        Time step (s).
    heap_length : float
        Streamwise length ``L`` binned (m).
    feed_volume_fraction_large : float or None
        Feed ``c_l`` by volume, from the feed mass fraction and the densities.
    d_small : float
        Smallest particle diameter (m), the velocity scale ``sqrt(g d_s)``.
    d_large : float
        Largest particle diameter (m).
    """

    types: dict[int, tuple[str, float, float]]
    dt: float
    heap_length: float
    feed_volume_fraction_large: float | None
    d_small: float
    d_large: float


def load_scene(run_dir: str | os.PathLike[str]) -> SceneInfo:
    """Read ``RUN_DIR/scene.json`` and return the fields the analysis uses.

    Raises
    ------
    AnalysisError
        If the file is missing or its ``derived`` block lacks a field.
    """
    from granmix.runs.rundir import SCENE_JSON, read_scene_doc

    path = Path(run_dir) / SCENE_JSON
    try:
        doc = read_scene_doc(Path(run_dir))
    except ConfigError as err:
        raise AnalysisError(f"{err} (docs/run-directory.md)") from err
    d = doc.get("derived")
    if not isinstance(d, dict):
        raise AnalysisError(f"{path}: has no 'derived' block")

    def need(key: str) -> Any:
        if key not in d:
            raise AnalysisError(f"{path}: derived.{key} is missing")
        return d[key]

    raw_types = need("types")
    types: dict[int, tuple[str, float, float]] = {}
    try:
        for key, val in raw_types.items():
            species = val["species"]
            if species not in ("small", "large"):
                raise AnalysisError(f"{path}: derived.types.{key}.species is {species!r}; "
                                    f"allowed: 'small', 'large'")
            types[int(key)] = (species, float(val["diameter"]), float(val["density"]))
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        raise AnalysisError(f"{path}: derived.types must map type -> {{species, diameter, density}} "
                            f"({err!r})") from err
    if not types:
        raise AnalysisError(f"{path}: derived.types is empty")
    dt = float(need("dt"))
    length = float(need("heap_length"))
    if not (dt > 0 and length > 0):
        raise AnalysisError(f"{path}: derived.dt ({dt}) and derived.heap_length ({length}) must be > 0")
    feed = None
    w = d.get("feed_mass_fraction_large")
    if w is not None:
        rho = {sp: dens for sp, _, dens in types.values()}
        w = float(w)
        if w <= 0:
            feed = 0.0
        elif w >= 1:
            feed = 1.0
        else:
            feed = (w / rho["large"]) / (w / rho["large"] + (1 - w) / rho["small"])
    diam = [dd for _, dd, _ in types.values()]
    return SceneInfo(types=types, dt=dt, heap_length=length, feed_volume_fraction_large=feed,
                     d_small=min(diam), d_large=max(diam))



# --------------------------------------------------------------------------- what to measure


@dataclass(frozen=True)
class FramePlan:
    """What the frame pass measures in each frame.

    Attributes
    ----------
    edges : (P + 1,) ndarray
        Streamwise bin edges over ``[0, L]`` (m).
    thresholds : (T,) ndarray
        Speed thresholds (m/s): the one used, then its half and its double.
    slice_thickness : float
        Slice height of the free surface (m), one large diameter.
    known_type, large_of_type : (t_max + 1,) ndarray of bool
        Per atom type: declared in scene.json, and of the large species.
    radius_of_type : (t_max + 1,) ndarray
        Per atom type: radius (m), used when a dump has no radius column.
    k_along, k_normal : ndarray or None
        Kinematics bin edges along and normal to the surface (m); None: not measured.
    """

    edges: np.ndarray
    thresholds: np.ndarray
    slice_thickness: float
    known_type: np.ndarray
    large_of_type: np.ndarray
    radius_of_type: np.ndarray
    k_along: np.ndarray | None = None
    k_normal: np.ndarray | None = None
    retired: RetiredParticles | None = None

    @classmethod
    def build(cls, scene: SceneInfo, edges: np.ndarray, v_th: float,
              kinematics_bins: tuple[int, int] | None = None,
              retired: RetiredParticles | None = None) -> FramePlan:
        """The plan for ``scene``.

        Parameters
        ----------
        scene : SceneInfo
            Particle types, heap length and large diameter.
        edges : (P + 1,) ndarray
            Streamwise bin edges (m).
        v_th : float
            Speed threshold (m/s); its half and its double are measured too.
        kinematics_bins : (int, int), optional
            Kinematics bins along the surface (over the heap length) and normal to it
            (one large diameter each, from the surface down); None: no kinematics.
        retired : RetiredParticles, optional
            Particles the run retired, put back at rest into every frame after their
            retirement.

        Returns
        -------
        FramePlan
        """
        tmax = int(max(scene.types))
        large_of_type = np.zeros(tmax + 1, dtype=bool)
        known_type = np.zeros(tmax + 1, dtype=bool)
        radius_of_type = np.zeros(tmax + 1)
        for t, (sp, dd, _) in scene.types.items():
            large_of_type[t] = sp == "large"
            known_type[t] = True
            radius_of_type[t] = 0.5 * dd
        k_along = k_normal = None
        if kinematics_bins is not None:
            n_along, n_normal = kinematics_bins
            k_along = np.linspace(0.0, scene.heap_length, n_along + 1)
            k_normal = np.linspace(-n_normal * scene.d_large, 0.0, n_normal + 1)
        return cls(edges=edges, thresholds=np.array([v_th, 0.5 * v_th, 2.0 * v_th]),
                   slice_thickness=scene.d_large, known_type=known_type, large_of_type=large_of_type,
                   radius_of_type=radius_of_type, k_along=k_along, k_normal=k_normal, retired=retired)

    @property
    def bins(self) -> int:
        """Number of streamwise bins ``P``."""
        return int(self.edges.size - 1)

    @property
    def centres(self) -> np.ndarray:
        """Streamwise bin centres (m), (P,) ndarray."""
        return 0.5 * (self.edges[1:] + self.edges[:-1])


# --------------------------------------------------------------------------- what one frame gives


@dataclass
class FrameStats:
    """The surface and the flowing layer of one frame.

    Attributes
    ----------
    timestep : int
        The frame's step.
    z_surface : (P,) ndarray
        Free-surface height per streamwise bin (m), NaN without a dense column.
    z_bottom : (T, P) ndarray
        Flowing-layer bottom per threshold and bin (m), NaN without a flowing layer.
    slope : float
        Fitted surface slope ``dz/dx``; NaN when fewer than two bins have a surface.
    n_particles : int
        Particles of known type in the frame.
    n_unknown_type : int
        Rows whose type scene.json does not declare (left out).
    kinematics : FrameKinematics or None
        The frame's kinematics sums, when measured and the surface could be fitted.
    surface_speed : (P,) ndarray or None
        Median in-plane speed (m/s) of the particles within one slice (one large
        diameter) below the free surface, per bin; NaN without a surface.
    """

    timestep: int
    z_surface: np.ndarray
    z_bottom: np.ndarray
    slope: float
    n_particles: int
    n_unknown_type: int
    kinematics: FrameKinematics | None = None
    surface_speed: np.ndarray | None = None


@dataclass(frozen=True)
class FinalFrame:
    """The particles of the last frame (known types only): ids, types, centres (m), radii (m)."""

    timestep: int
    ids: np.ndarray
    types: np.ndarray
    x: np.ndarray
    z: np.ndarray
    r: np.ndarray


@dataclass(frozen=True)
class _Rows:
    """The rows of a frame whose type is declared."""

    ids: np.ndarray
    types: np.ndarray
    x: np.ndarray
    z: np.ndarray
    vx: np.ndarray
    vz: np.ndarray
    r: np.ndarray
    n_unknown: int


def _known_rows(frame: Frame, plan: FramePlan) -> _Rows:
    """The frame's particles of declared type, with the particles retired by then put back
    at rest (:mod:`granmix.measure.retired`); DumpFormatError on a negative id."""
    ids = frame["id"].astype(np.int64)
    types = frame["type"].astype(np.int64)
    tmax = plan.known_type.size - 1
    known = (types >= 0) & (types <= tmax)
    known[known] = plan.known_type[types[known]]
    n_unknown = int((~known).sum())
    if n_unknown:
        ids, types = ids[known], types[known]
        x, z = frame["x"][known], frame["z"][known]
        vx, vz = frame["vx"][known], frame["vz"][known]
        r = frame["radius"][known] if "radius" in frame else plan.radius_of_type[types]
    else:  # the usual case: no copies
        x, z, vx, vz = frame["x"], frame["z"], frame["vx"], frame["vz"]
        r = frame["radius"] if "radius" in frame else plan.radius_of_type[types]
    if ids.size and ids.min() < 0:
        raise DumpFormatError(f"{frame.path}: line {frame.line}: negative particle id {ids.min()}")
    if plan.retired is not None and plan.retired.size:
        back = plan.retired.at(frame.timestep)
        if np.any(back):
            rp = plan.retired
            clash = np.intersect1d(rp.ids[back], ids)
            if clash.size:
                raise AnalysisError(f"{frame.path}: particle {int(clash[0])} is in this dump although it was retired "
                                    "before it; the retirement records do not belong to these dumps")
            n = int(back.sum())
            ids, types = np.concatenate([ids, rp.ids[back]]), np.concatenate([types, rp.types[back]])
            x, z = np.concatenate([x, rp.x[back]]), np.concatenate([z, rp.z[back]])
            vx, vz = np.concatenate([vx, np.zeros(n)]), np.concatenate([vz, np.zeros(n)])
            r = np.concatenate([r, rp.radius[back]])
    return _Rows(ids, types, x, z, vx, vz, r, n_unknown)


def _frame_stats(rows: _Rows, flowing: np.ndarray, step: int, plan: FramePlan) -> FrameStats:
    """Surface, flowing-layer bottom per threshold (rows of ``flowing``) and slope of a frame."""
    edges, bins = plan.edges, plan.bins
    x, z = rows.x, rows.z
    vol = 4.0 / 3.0 * np.pi * rows.r ** 3
    pb = bin_index(x, edges)
    zs = free_surface(x, z, vol, edges, plan.slice_thickness, _bins=pb)
    ok = np.isfinite(zs)
    zs_of = np.where(pb >= 0, zs[np.clip(pb, 0, bins - 1)], np.nan)
    under = ~(z > zs_of)  # at or below the surface (NaN surface: keep)
    order = np.lexsort((z, pb))
    z_o, b_o, u_o = z[order], pb[order], under[order]
    zb = np.empty((plan.thresholds.size, bins))
    for k in range(plan.thresholds.size):
        zb[k] = kth_of_flagged(z_o, b_o, flowing[k][order] & u_o, bins, BOTTOM_QUANTILE, BOTTOM_MIN_COUNT)
    fit = np.polyfit(plan.centres[ok], zs[ok], 1) if ok.sum() >= 2 else None
    kin = None
    if fit is not None and plan.k_along is not None and plan.k_normal is not None:
        b, a = fit
        kin = frame_kinematics(x, z, rows.vx, rows.vz, plan.large_of_type[rows.types], vol,
                               (float(a), float(b)), plan.k_along, plan.k_normal, timestep=step)
    slope = float(fit[0]) if fit is not None else float("nan")
    top = under & (z > zs_of - plan.slice_thickness) & (pb >= 0)
    speed = np.hypot(rows.vx, rows.vz)
    surf = np.full(bins, np.nan)
    for p in np.unique(pb[top]):
        surf[p] = float(np.median(speed[top & (pb == p)]))
    return FrameStats(step, zs, zb, slope, int(rows.ids.size), rows.n_unknown, kin, surf)


# --------------------------------------------------------------------------- the pass over the frames


def _grow(a: np.ndarray, n: int, fill: int) -> np.ndarray:
    if a.size >= n:
        return a
    out = np.full(max(n, 2 * a.size), fill, dtype=a.dtype)
    out[:a.size] = a
    return out


class _RankPass:
    """What one rank accumulates over its frames."""

    def __init__(self, n_thresholds: int) -> None:
        self.first_seen = np.full(0, _BIG, dtype=np.int64)
        self.last_flow = np.full((n_thresholds, 0), -1, dtype=np.int64)
        self.stats: list[FrameStats] = []
        self.last: FinalFrame | None = None

    def add(self, frame: Frame, plan: FramePlan) -> None:
        """Measure one frame and update the particle tracks."""
        rows = _known_rows(frame, plan)
        ids, step = rows.ids, frame.timestep
        n_need = int(ids.max()) + 1 if ids.size else 0
        if n_need > self.first_seen.size:
            self.first_seen = _grow(self.first_seen, n_need, _BIG)
            grown = np.full((plan.thresholds.size, self.first_seen.size), -1, dtype=np.int64)
            grown[:, :self.last_flow.shape[1]] = self.last_flow
            self.last_flow = grown
        self.first_seen[ids] = np.minimum(self.first_seen[ids], step)
        speed = np.hypot(rows.vx, rows.vz)
        flowing = speed[None, :] >= plan.thresholds[:, None]
        for k in range(plan.thresholds.size):
            self.last_flow[k, ids[flowing[k]]] = step
        self.stats.append(_frame_stats(rows, flowing, step, plan))
        if self.last is None or step > self.last.timestep:
            self.last = FinalFrame(step, ids, rows.types, rows.x, rows.z, rows.r)


@dataclass(frozen=True)
class Tracks:
    """All the frame pass keeps, on rank 0.

    Attributes
    ----------
    stats : list of FrameStats
        One per frame, by increasing step.
    steps : (F,) ndarray of int64
        The frames' steps, strictly increasing.
    times : (F,) ndarray
        Their simulated times (s).
    first_seen : (N,) ndarray of int64
        Per particle id, the first step it was seen (a huge value if never).
    last_flow : (T, N) ndarray of int64
        Per threshold and id, the last step it was flowing (-1 if never).
    final : FinalFrame
        The last frame's particles.
    ranks : int
        Number of MPI ranks that shared the frames.
    """

    stats: list[FrameStats]
    steps: np.ndarray
    times: np.ndarray
    first_seen: np.ndarray
    last_flow: np.ndarray
    final: FinalFrame
    ranks: int


def track_frames(run_dir: Path, files: Sequence[Path], plan: FramePlan, dt: float,
                 comm: Communicator) -> Tracks | None:
    """Read the dump ``files`` once, sharing them among the ranks of ``comm``.

    Parameters
    ----------
    run_dir : Path
        The run directory (for messages).
    files : sequence of Path
        The dump files, in order.
    plan : FramePlan
        What to measure in each frame.
    dt : float
        Time step (s), converting steps to simulated time.
    comm : Communicator
        The ranks; a failure on any rank raises on every rank.

    Returns
    -------
    Tracks on rank 0, None on the other ranks.

    Raises
    ------
    AnalysisError
        If there are no frames or two frames share a step.
    """
    # With several files, whole files are shared; with one multi-frame file, frames are
    # shared round-robin.
    share_files = len(files) >= comm.size
    my_files = [f for i, f in enumerate(files) if comm.owns(i)] if share_files else list(files)
    select: Callable[[int], bool] | None = None if share_files else comm.owns
    part = _RankPass(plan.thresholds.size)
    error: BaseException | None = None
    try:
        for frame in read_frames(my_files, columns=("id", "type", "x", "z", "vx", "vz"),
                                 optional_columns=("radius",), select=select):
            part.add(frame, plan)
    except BaseException as err:  # every rank must learn of a failure, or the others hang
        error = err
    comm.agree(error)
    return _reduce(run_dir, part, dt, comm)


def _reduce(run_dir: Path, part: _RankPass, dt: float, comm: Communicator) -> Tracks | None:
    """Combine the ranks' passes on rank 0: exact integer min/max, then the last frame."""
    n_ids = comm.allreduce_int(part.first_seen.size, "max")
    first_seen = _grow(part.first_seen, n_ids, _BIG)[:n_ids]
    lf = np.full((part.last_flow.shape[0], n_ids), -1, dtype=np.int64)
    lf[:, :part.last_flow.shape[1]] = part.last_flow[:, :n_ids]
    first_seen_all = comm.reduce_array(np.ascontiguousarray(first_seen), "min")
    last_flow_all = comm.reduce_array(lf, "max")
    gathered = comm.gather(part.stats)
    my_last = part.last.timestep if part.last is not None else -1
    last_step = comm.allreduce_int(my_last, "max")
    owner = comm.gather(comm.rank if my_last == last_step else comm.size)
    owner_rank = comm.bcast(min(owner) if owner is not None else 0)
    final = comm.send_to_root(part.last if comm.rank == owner_rank else None, owner_rank)
    if not comm.is_root:
        return None
    assert gathered is not None and first_seen_all is not None and last_flow_all is not None
    all_stats = sorted((s for ranks_stats in gathered for s in ranks_stats), key=lambda s: s.timestep)
    if not all_stats or final is None:
        raise AnalysisError(f"{run_dir}: the dump files hold no frames")
    steps = np.array([s.timestep for s in all_stats], dtype=np.int64)
    dup = steps[1:][np.diff(steps) == 0]
    if dup.size:
        raise AnalysisError(f"{run_dir}: two dump frames have the same timestep {int(dup[0])}")
    return Tracks(stats=all_stats, steps=steps, times=steps * dt, first_seen=first_seen_all,
                  last_flow=last_flow_all, final=final, ranks=comm.size)
