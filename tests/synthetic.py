"""Deterministic synthetic deposits, flowing layers and run directories.

Every generator takes a ``seed`` and returns the same data for the same arguments.
Each construction has an answer known in closed form, given in its docstring, so the
tests can compare the analysis against it.
"""

from __future__ import annotations

import gzip
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

D_SMALL = 0.002   # m
D_LARGE = 0.003   # m
RHO = 1000.0      # kg/m^3


def sphere_volume(d: float | np.ndarray) -> float | np.ndarray:
    """Volume (m^3) of a sphere of diameter d (m)."""
    return np.pi / 6.0 * np.asarray(d) ** 3


@dataclass(frozen=True)
class Deposit:
    """A synthetic deposit: (N,) arrays."""

    x: np.ndarray          # m
    z: np.ndarray          # m
    is_large: np.ndarray   # bool
    diameter: np.ndarray   # m

    @property
    def volume(self) -> np.ndarray:
        return sphere_volume(self.diameter)


def stratified(lo: float, hi: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """n positions in [lo, hi), one in each of n equal cells at a random place in it.

    Any sub-interval of length ``l`` then holds ``n l / (hi - lo)`` positions to within one.
    """
    return lo + (np.arange(n) + rng.random(n)) * (hi - lo) / n


def banded_deposit(c_l: float, mode: str, heap_length: float = 1.0, n_small: int = 20000,
                   d_s: float = D_SMALL, d_l: float = D_LARGE, seed: int = 0) -> Deposit:
    """Deposit whose large-particle volume fraction overall is ``c_l``.

    mode "downstream": large particles fill ``[(1 - c_l) L, L]`` and small ones the rest,
    with the same deposited volume per unit length everywhere, so (continuum)
    ``xbar_l = 1 - c_l / 2``; "upstream": large fill ``[0, c_l L]``, ``xbar_l = c_l / 2``;
    "uniform": both species spread over ``[0, L]``, ``xbar_l = 0.5``.
    """
    rng = np.random.default_rng(seed)
    v_s, v_l = sphere_volume(d_s), sphere_volume(d_l)
    v_total = n_small * v_s / (1.0 - c_l)
    n_large = int(round(c_l * v_total / v_l))
    L = heap_length
    if mode == "downstream":
        xl = stratified((1 - c_l) * L, L, n_large, rng)
        xs = stratified(0.0, (1 - c_l) * L, n_small, rng)
    elif mode == "upstream":
        xl = stratified(0.0, c_l * L, n_large, rng)
        xs = stratified(c_l * L, L, n_small, rng)
    elif mode == "uniform":
        xl = stratified(0.0, L, n_large, rng)
        xs = stratified(0.0, L, n_small, rng)
    else:
        raise ValueError(mode)
    x = np.concatenate([xs, xl])
    is_large = np.concatenate([np.zeros(n_small, bool), np.ones(n_large, bool)])
    diam = np.where(is_large, d_l, d_s)
    z = rng.random(x.size) * 0.05
    perm = rng.permutation(x.size)
    return Deposit(x=x[perm], z=z[perm], is_large=is_large[perm], diameter=diam[perm])


def ramp_deposit(bins: int = 20, heap_length: float = 1.0, volume_per_bin: float = 4e-6,
                 c_lo: float = 0.1, c_hi: float = 0.6, d_s: float = D_SMALL, d_l: float = 0.004,
                 seed: int = 0) -> tuple[Deposit, np.ndarray]:
    """Deposit whose volume concentration rises linearly from ``c_lo`` to ``c_hi``.

    Each bin receives whole particles numbering ``round(c_p V / v_l)`` large and
    ``round((1 - c_p) V / v_s)`` small, placed inside the bin.  Returns the deposit and
    the exact per-bin volume concentration realised by those counts, from which
    ``xbar_l`` follows in closed form.  With ``d_l = 2 d_s`` the count fraction differs
    strongly from the volume fraction, so a count-weighted analysis gives another answer.
    """
    rng = np.random.default_rng(seed)
    v_s, v_l = sphere_volume(d_s), sphere_volume(d_l)
    edges = np.linspace(0, heap_length, bins + 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    c_target = c_lo + (c_hi - c_lo) * centres / heap_length
    xs, large, c_exact = [], [], np.empty(bins)
    for p in range(bins):
        nl = int(round(c_target[p] * volume_per_bin / v_l))
        ns = int(round((1 - c_target[p]) * volume_per_bin / v_s))
        c_exact[p] = nl * v_l / (nl * v_l + ns * v_s)
        w = edges[p + 1] - edges[p]
        xs.append(edges[p] + w * (0.01 + 0.98 * rng.random(nl + ns)))
        large.append(np.r_[np.ones(nl, bool), np.zeros(ns, bool)])
    x = np.concatenate(xs)
    is_large = np.concatenate(large)
    diam = np.where(is_large, d_l, d_s)
    return Deposit(x=x, z=rng.random(x.size) * 0.05, is_large=is_large, diameter=diam), c_exact


# --------------------------------------------------------------------------- flowing layers


@dataclass(frozen=True)
class LayerFrame:
    x: np.ndarray
    z: np.ndarray
    vx: np.ndarray
    vz: np.ndarray
    is_large: np.ndarray
    diameter: np.ndarray
    ids: np.ndarray | None = None  # particle ids; None: 1..N in the order given

    @property
    def volume(self) -> np.ndarray:
        return sphere_volume(self.diameter)


def flowing_layer_frames(n_frames: int = 30, n_particles: int = 4000, c_l: float = 0.4,
                         shear_rate: float = 20.0, w_l: float = 0.004, depth: float = 0.02,
                         length: float = 0.1, angle_deg: float = 25.0, a: float = 0.05,
                         noise: float = 0.02, d_s: float = D_SMALL, d_l: float = D_LARGE,
                         u_slip: float = 0.0, seed: int = 0) -> list[LayerFrame]:
    """Frames of a flowing layer under the inclined surface ``z_s = a - tan(angle) x``.

    In surface coordinates (``s`` along, ``n`` normal, ``n = 0`` at the surface,
    ``-depth`` at the bed) the along-surface velocity is
    ``u = shear_rate * (n + depth)``, so ``du/dn = shear_rate``; the large particles move
    normal to the surface at ``w_l`` and the small ones at ``-c_l w_l / (1 - c_l)``, so
    the volume-weighted mixture has zero mean normal velocity and the segregation
    velocity is ``w_l``.  The large particles move along the surface ``u_slip`` (m/s)
    faster than the profile, the small ones at it.  Each particle velocity carries Gaussian noise of standard
    deviation ``noise`` (m/s) per component.  The large volume fraction is ``c_l``.

    A particle's top sits at ``n + r <= 0``, so the third-highest top per bin lies
    just below the surface line.
    """
    rng = np.random.default_rng(seed)
    v_s, v_l = sphere_volume(d_s), sphere_volume(d_l)
    frac_large_count = (c_l / v_l) / (c_l / v_l + (1 - c_l) / v_s)
    b = -np.tan(np.radians(angle_deg))
    g = np.hypot(1.0, b)
    w_small = -c_l * w_l / (1 - c_l)
    frames = []
    for _ in range(n_frames):
        is_large = rng.random(n_particles) < frac_large_count
        diam = np.where(is_large, d_l, d_s)
        r = diam / 2
        s = rng.random(n_particles) * length * g  # the foot of the normal spans x in [0, length]
        n = -r - rng.random(n_particles) * (depth - r)
        u = shear_rate * (n + depth) + np.where(is_large, u_slip, 0.0) + noise * rng.standard_normal(n_particles)
        w = np.where(is_large, w_l, w_small) + noise * rng.standard_normal(n_particles)
        # back to (x, z): position = (0, a) + s t + n nhat, t = (1, b)/g, nhat = (-b, 1)/g
        x = (s - b * n) / g
        z = a + (b * s + n) / g
        vx = (u - b * w) / g
        vz = (b * u + w) / g
        frames.append(LayerFrame(x=x, z=z, vx=vx, vz=vz, is_large=is_large, diameter=diam))
    return frames


def balanced_layer_frames(n_frames: int = 40, n_particles: int = 6000, c_l: float = 0.4,
                          shear_rate: float = 20.0, depth: float = 0.02, length: float = 0.1,
                          decay_length: float = 0.15, angle_deg: float = 25.0, a: float = 0.05,
                          noise: float = 0.01, d_s: float = D_SMALL, d_l: float = D_LARGE,
                          large_speedup: float = 0.0, seed: int = 0) -> list[LayerFrame]:
    """Frames of a steady flowing layer that conserves each species' volume.

    In surface coordinates (``s`` the distance along the surface, m, the foot ``x`` in
    ``[0, length]``; ``n`` normal, 0 at the surface) the small particles move along the
    surface at ``u = shear_rate (n + depth) (1 - s / decay_length)`` and the large ones at
    ``(1 + large_speedup) u``: the layer slows along the surface and material leaves it
    through the bed. A species' centres fill ``[-depth, -r]`` uniformly (``r`` its radius,
    number fraction of the large ones from ``c_l`` by volume), so volume conservation
    ``d(u_i)/ds + d(w_i)/dn = 0`` per species, with nothing crossing the top of its band,
    gives its normal velocity ``w_i(n) = -(1 + k_i) / decay_length int_n^{-r_i} shear_rate
    (n' + depth) dn'`` (``k_i`` the species' speed-up). With no speed-up the two bands' tops
    alone make the large particles move relative to the mixture:
    ``w_L - w_S = (shear_rate / decay_length) (depth (r_L - r_S) - (r_L^2 - r_S^2) / 2)``.
    Gaussian noise of standard deviation ``noise`` (m/s) per component.
    """
    rng = np.random.default_rng(seed)
    v_s, v_l = sphere_volume(d_s), sphere_volume(d_l)
    frac_large_count = (c_l / v_l) / (c_l / v_l + (1 - c_l) / v_s)
    b = -np.tan(np.radians(angle_deg))
    g = np.hypot(1.0, b)
    frames = []
    for _ in range(n_frames):
        is_large = rng.random(n_particles) < frac_large_count
        diam = np.where(is_large, d_l, d_s)
        r = diam / 2
        s = rng.random(n_particles) * length * g
        n = -r - rng.random(n_particles) * (depth - r)
        speed = 1.0 + np.where(is_large, large_speedup, 0.0)
        u = speed * shear_rate * (n + depth) * (1 - s / decay_length) + noise * rng.standard_normal(n_particles)
        prim = lambda m: 0.5 * m ** 2 + depth * m  # noqa: E731  (int of (n + depth) dn)
        w = -speed * (shear_rate / decay_length) * (prim(-r) - prim(n)) + noise * rng.standard_normal(n_particles)
        x = (s - b * n) / g
        z = a + (b * s + n) / g
        frames.append(LayerFrame(x=x, z=z, vx=(u - b * w) / g, vz=(b * u + w) / g, is_large=is_large, diameter=diam))
    return frames


def growing_heap_frames(n_frames: int = 24, n_layer: int = 6000, c_upper: float = 0.4, c_lower: float = 0.2,
                        c_deposit: float = 0.2, lower: float = 0.006, depth: float = 0.02, length: float = 0.1,
                        frame_dt: float = 0.05, rise: float = 0.02, speed: float = 0.05, shear_rate: float = 10.0,
                        angle_deg: float = 25.0, a: float = 0.05, noise: float = 0.005, d_s: float = D_SMALL,
                        d_l: float = D_LARGE, switch: tuple[float, float, float] | None = None,
                        seed: int = 0) -> list[LayerFrame]:
    """Frames of a heap whose flowing layer lays down a bed of a chosen concentration.

    The surface ``z_s = a + rise t - tan(angle) x`` rises at ``rise`` (m/s) while a layer
    of normal depth ``depth`` (m) flows on it at ``u = speed + shear_rate (n + depth)``
    (m/s, every particle above the threshold speed), its centres uniform in ``[-depth, -r_l]``
    normal to the surface. Its large volume fraction is ``c_lower`` in the lowest ``lower``
    (m) and ``c_upper`` above. Layer particles have new ids in every frame, so none is ever
    deposited. Below it the bed grows with the surface at the layer's volume per area: a
    particle laid down at ``t_i`` sits at rest from then on, just below the layer's bottom of
    that moment, a large one with volume fraction ``c_deposit``. So a measurement of the
    bed's uptake finds the deposit's concentration ``c_deposit``, the layer's bottom's
    ``c_lower`` for a bottom band that stays within ``lower`` of the bottom, and the
    layer's flux concentration ``int c V u dn / int V u dn`` over the centres' band
    (``V(n)`` the mean particle volume at ``n``: centres are uniform by count).
    ``switch = (t_s, c_lower_late, c_deposit_late)`` changes the bottom zone's and the
    bed's concentrations at ``t_s`` (s): frames after it and particles laid down after it
    have the late ones.
    """
    rng = np.random.default_rng(seed)
    v_s, v_l = sphere_volume(d_s), sphere_volume(d_l)
    b = -np.tan(np.radians(angle_deg))
    g = np.hypot(1.0, b)
    r_l = d_l / 2

    def species(c: np.ndarray | float, n: int) -> np.ndarray:
        p_large = (np.asarray(c) / v_l) / (np.asarray(c) / v_l + (1 - np.asarray(c)) / v_s)
        return rng.random(n) < p_large

    def mean_volume(c: float) -> float:
        p = (c / v_l) / (c / v_l + (1 - c) / v_s)
        return p * v_l + (1 - p) * v_s

    c_mean = (c_lower * lower + c_upper * (depth - r_l - lower)) / (depth - r_l)
    per_area = n_layer * mean_volume(c_mean) / (length * g * (depth - r_l))  # m^3 per m^2 of the x-z plane
    t_total = n_frames * frame_dt
    n_dep = int(round(per_area * length * rise * t_total / mean_volume(c_deposit)))
    t_dep = np.sort(rng.random(n_dep)) * t_total
    dep_large = species(c_deposit, n_dep)
    if switch is not None:
        late = t_dep > switch[0]
        dep_large[late] = species(switch[2], int(late.sum()))
    x_dep = rng.random(n_dep) * length
    # just below the layer's bottom at t_i: normal position -depth, then fixed in space
    z_dep = a + rise * t_dep + b * x_dep - depth * g - 1e-4 * rng.random(n_dep)
    frames = []
    for k in range(1, n_frames + 1):
        t = k * frame_dt
        s = rng.random(n_layer) * length * g
        n = -r_l - rng.random(n_layer) * (depth - r_l)
        c_low = switch[1] if switch is not None and t > switch[0] else c_lower
        is_large = species(np.where(n < -depth + lower, c_low, c_upper), n_layer)
        u = speed + shear_rate * (n + depth) + noise * rng.standard_normal(n_layer)
        w = noise * rng.standard_normal(n_layer)
        x = (s - b * n) / g
        z = a + rise * t + (b * s + n) / g
        there = t_dep <= t
        nd = int(there.sum())
        ids = np.r_[n_dep + 1 + (k - 1) * n_layer + np.arange(n_layer), 1 + np.flatnonzero(there)]
        large = np.r_[is_large, dep_large[there]]
        frames.append(LayerFrame(x=np.r_[x, x_dep[there]], z=np.r_[z, z_dep[there]],
                                 vx=np.r_[(u - b * w) / g, np.full(nd, 1e-5)], vz=np.r_[(b * u + w) / g, np.zeros(nd)],
                                 is_large=large, diameter=np.where(large, d_l, d_s), ids=ids))
    return frames


# --------------------------------------------------------------------------- run directories


def write_frame(fh, timestep: int, ids: np.ndarray, types: np.ndarray, cols: dict[str, np.ndarray],
                box: tuple[float, ...] = (0.0, 0.1, 0.0, 0.01, 0.0, 0.1)) -> None:
    """Write one frame in LIGGGHTS dump-custom layout (``%g``, trailing spaces)."""
    names = ["id", "type", *cols]
    fh.write(f"ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{ids.size}\n"
             f"ITEM: BOX BOUNDS ff ff ff\n{box[0]:g} {box[1]:g}\n{box[2]:g} {box[3]:g}\n{box[4]:g} {box[5]:g}\n"
             f"ITEM: ATOMS {' '.join(names)} \n")
    arrays = [ids, types, *cols.values()]
    fmt = "%d %d " + " ".join(["%g"] * len(cols)) + " \n"
    fh.write("".join(fmt % row for row in zip(*arrays)))


def write_scene_json(run_dir: Path, heap_length: float, dt: float, c_feed_volume: float,
                     d_s: float = D_SMALL, d_l: float = D_LARGE, rho_s: float = RHO,
                     rho_l: float = RHO, dump_every: int = 0, steps_total: int = 0) -> None:
    w = c_feed_volume * rho_l / (c_feed_volume * rho_l + (1 - c_feed_volume) * rho_s)
    derived = {
        "types": {"1": {"species": "small", "diameter": d_s, "density": rho_s},
                  "2": {"species": "large", "diameter": d_l, "density": rho_l}},
        "wall_type": 3,
        "dt": dt, "steps_total": steps_total, "dump_every": dump_every, "dump_interval": dump_every * dt,
        "restart_every": 0,
        "heap_length": heap_length,
        "bottom": {"angle_deg": 0.0, "z_at_feed": 0.0, "z_at_end": 0.0},
        "feed_mass_fraction_large": w, "feed_volume_rate": 1e-5, "feed_mass_rate": 1e-2,
    }
    (run_dir / "scene.json").write_text(json.dumps({"name": "synthetic", "derived": derived}, indent=1))


def write_layer_run(run_dir: Path, frames: list[LayerFrame], *, c_feed: float, gap: float, length: float,
                    frame_dt: float = 0.05, dt: float = 1e-4, R_d: float = 1.5, seed: int = 0,
                    feed_length: float | None = None) -> Path:
    """A finished heap run directory (scene.json, post/dump.*, run.json last) whose frames are ``frames``.

    ``gap`` is the plate distance (m), ``length`` the heap length (m), ``frame_dt`` the time
    between frames (s); ``feed_length`` (m), when given, is recorded as the scene's
    ``geometry.feed_length``.
    """
    (run_dir / "post").mkdir(parents=True)
    every = int(round(frame_dt / dt))
    write_scene_json(run_dir, length, dt, c_feed, dump_every=every, steps_total=every * len(frames))
    doc = json.loads((run_dir / "scene.json").read_text())
    doc["derived"]["geometry"] = {"gap": gap}
    geometry: dict[str, float] = {"gap": gap} if feed_length is None else {"gap": gap, "feed_length": feed_length}
    doc["scene"] = {"species": {"d_s": D_SMALL, "R_d": R_d, "R_rho": 1.0}, "feed": {"c_l": c_feed},
                    "run": {"seed": seed}, "geometry": geometry}
    (run_dir / "scene.json").write_text(json.dumps(doc))
    for k, f in enumerate(frames, start=1):
        n = f.x.size
        cols = {"x": f.x, "y": np.full(n, gap / 2), "z": f.z, "vx": f.vx, "vz": f.vz}
        with open(run_dir / "post" / f"dump.{k * every}.liggghts", "w") as fh:
            write_frame(fh, k * every, np.arange(1, n + 1) if f.ids is None else f.ids, np.where(f.is_large, 2, 1), cols,
                        box=(-0.01, length + 0.01, 0.0, gap, -0.05, 0.1))
    (run_dir / "run.json").write_text(json.dumps({"wall_time_s": 1.0, "ranks": 1, "steps": every * len(frames)}))
    return run_dir


@dataclass(frozen=True)
class SyntheticHeap:
    """What a synthetic rising-heap run directory was built with."""

    run_dir: Path
    heap_length: float
    c_feed: float
    t_transient: float
    times: np.ndarray        # frame times (s)
    deposit_time: np.ndarray  # (N,) per particle id - 1
    delta: float
    xbar_steady: float


def rising_heap_run(run_dir: Path, n_particles: int = 3000, n_frames: int = 16, c_feed: float = 0.3,
                    heap_length: float = 0.1, t_total: float = 4.0, t_transient: float = 1.0,
                    delta: float = 0.01, radius_column: bool = True, one_file: bool = False,
                    gz: bool = False, mode: str = "downstream", seed: int = 0,
                    engine_layout: bool = False) -> SyntheticHeap:
    """A run directory imitating a rising heap, with closed-form deposit statistics.

    Particle ``i`` deposits at time ``t_i`` (uniform over ``[0, t_total]``).  During
    the start-up transient (``t_i < t_transient``) deposit lands mixed in
    ``[L/2, L]``; afterwards the heap rises evenly and is perfectly segregated
    downstream: large particles land in ``[(1 - c) L, L]``, small ones in
    ``[0, (1 - c) L]``, so the steady deposit has ``xbar_l = 1 - c/2`` (``c = 0.3``
    puts the boundary on a bin edge of 20 bins: no binning error).  With
    ``mode="mixed"`` both species land anywhere on the heap: ``xbar_l = 1/2``.  Before deposition
    a particle flows for 0.5 s at 0.2 m/s in a layer of thickness ``delta`` above
    the deposit surface; deposited particles move at 1e-4 m/s.  Frames are written
    at ``t_k = k t_total / n_frames``, k = 1..n_frames; ``run.json`` is written last.
    With ``engine_layout`` the run is laid out as the engine's: a frame of no particles
    at step 0 (before the feed starts), and ``scene.json`` records the frame interval as
    ``dump_every`` (a whole number of steps) and the last frame's step as ``steps_total``
    and run.json ``steps``; otherwise ``dump_every`` is 0 (not recorded).
    """
    run_dir = Path(run_dir)
    (run_dir / "post").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    L = heap_length
    dt = 1e-4
    v_s, v_l = sphere_volume(D_SMALL), sphere_volume(D_LARGE)
    p_large = (c_feed / v_l) / (c_feed / v_l + (1 - c_feed) / v_s)
    is_large = rng.random(n_particles) < p_large
    t_dep = np.sort(rng.random(n_particles)) * t_total
    x = np.empty(n_particles)
    tr = t_dep < t_transient
    x[tr] = L * (0.5 + 0.5 * rng.random(tr.sum()))
    st = ~tr
    if mode == "downstream":
        x[st & is_large] = L * ((1 - c_feed) + c_feed * rng.random((st & is_large).sum()))
        x[st & ~is_large] = L * (1 - c_feed) * rng.random((st & ~is_large).sum())
    elif mode == "mixed":
        x[st] = L * rng.random(st.sum())
    else:
        raise ValueError(mode)
    rise = 0.01  # m/s
    h = lambda t: 0.005 + rise * t  # noqa: E731  deposit surface height (m)
    z_dep = h(t_dep) - 0.002 * rng.random(n_particles)
    frac = rng.random(n_particles)
    diam = np.where(is_large, D_LARGE, D_SMALL)
    ids = np.arange(1, n_particles + 1)
    types = np.where(is_large, 2, 1)
    times = np.arange(1, n_frames + 1) * t_total / n_frames
    spacing = t_total / n_frames / dt
    if engine_layout and abs(spacing - round(spacing)) > 1e-6:
        raise ValueError(f"engine_layout needs a whole number of steps between frames, got {spacing}")
    every = int(round(spacing)) if engine_layout else 0
    last_step = int(round(times[-1] / dt))
    write_scene_json(run_dir, L, dt, c_feed, dump_every=every, steps_total=last_step if every else 0)
    opener = gzip.open if gz else open
    suffix = ".liggghts.gz" if gz else ".liggghts"
    fh_all = opener(run_dir / "post" / f"dump.0{suffix}", "wt") if one_file else None
    try:
        if engine_layout:
            empty = {"x": np.empty(0), "y": np.empty(0), "z": np.empty(0), "vx": np.empty(0), "vz": np.empty(0),
                     **({"radius": np.empty(0)} if radius_column else {})}
            if one_file:
                write_frame(fh_all, 0, ids[:0], types[:0], empty)
            else:
                with opener(run_dir / "post" / f"dump.0{suffix}", "wt") as fh:
                    write_frame(fh, 0, ids[:0], types[:0], empty)
        for t in times:
            step = int(round(t / dt))
            present = t >= t_dep - 0.5
            dep = t >= t_dep
            zz = np.where(dep, z_dep, h(t) + 0.001 + (delta - 0.001) * frac)
            speed = np.where(dep, 1e-4, 0.2)
            cols = {"x": x[present], "y": np.full(present.sum(), 0.005), "z": zz[present],
                    "vx": speed[present] * 0.8, "vz": -speed[present] * 0.6}
            if radius_column:
                cols["radius"] = diam[present] / 2
            if one_file:
                write_frame(fh_all, step, ids[present], types[present], cols)
            else:
                with opener(run_dir / "post" / f"dump.{step}{suffix}", "wt") as fh:
                    write_frame(fh, step, ids[present], types[present], cols)
    finally:
        if fh_all is not None:
            fh_all.close()
    record = {"wall_time_s": 12.5, "ranks": 1, **({"steps": last_step} if every else {})}
    (run_dir / "run.json").write_text(json.dumps(record))
    return SyntheticHeap(run_dir=run_dir, heap_length=L, c_feed=c_feed, t_transient=t_transient,
                         times=times, deposit_time=t_dep, delta=delta,
                         xbar_steady=1 - c_feed / 2 if mode == "downstream" else 0.5)
