"""Calibrating ``C_1`` and ``C_2`` of the segregation model from periodic-chute runs.

Physics brief §3 and §7. Each calibration point ``(R_d, R_rho)`` is run as a few
periodic chutes (:mod:`granmix.scenes.chute`) started from uniform mixtures at several
``c_l``. In every run the particles are binned normal to the base; in time windows
the local large-particle volume concentration ``c_l``, the shear rate
``gamma_dot = du/dz`` and the segregation velocity ``w_l`` (mean normal velocity of
the large particles minus the mixture's, by volume) are measured per bin with
:mod:`granmix.measure.kinematics`, and their standard errors come from the scatter of time
blocks (:func:`measure_run`). The dimensionless ``w_l / (gamma_dot d_s)`` of all bins
of a point are fitted to ``(1 - c_l)(C_1 + C_2 c_l)`` by weighted linear least squares
(:func:`fit_point`), which is exact because the model is linear in ``C_1, C_2``.
The fitted values are smoothed over ``(ln R_d, ln R_rho)`` by a weighted polynomial
(:func:`fit_surfaces`) and written as a coefficient set in the format of
:mod:`granmix.model.coefficients`, valid over the calibrated range only.

The stages, each a function here and a ``granmix calibrate`` command:

1. :func:`cases` and :func:`run_cases`: the grid of chute runs (``calibrate run``);
2. :func:`measure_cases`: per-bin measurements of every run into one table
   (``calibrate measure``), the raw data shipped beside the coefficient file;
3. :func:`fit_table`, :func:`fit_surfaces`, :func:`build_set`: per-point fits,
   surfaces, held-out and seed-repeat checks (``calibrate fit``);
4. :func:`report_text`: the fit report (``calibrate report``).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.core.schema import deep_merge, load_schema, read_yaml, schema_defaults, validate
from granmix.core.errors import AnalysisError, ConfigError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

#: Mixture diffusion coefficient prefactor A of D = A gamma_dot dbar^2 (physics brief §3).
DIFFUSION_A = 0.042
#: Prefactor of the size-only percolation anchor S = 0.26 d_s ln R_d (physics brief §3).
PERCOLATION_ANCHOR = 0.26
#: Columns of the per-bin measurement table, in order.
TABLE_COLUMNS: tuple[str, ...] = (
    "case", "role", "R_d", "R_rho", "c_l0", "seed", "t_lo", "t_hi", "z_d_l",
    "n_blocks", "n_large", "n_small", "solid_fraction",
    "c_l", "c_l_se", "shear_rate", "shear_rate_se", "w_l", "w_l_se", "dcdz",
    "y", "y_se", "y_diffusion",
)


# ---------------------------------------------------------------------- configuration and cases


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
    validate(data, "calibration", source=label)
    cfg = deep_merge(schema_defaults(load_schema("calibration")), data)
    cfg.setdefault("scene", {})
    for section, key in (("species", "R_d"), ("species", "R_rho"), ("mixture", "c_l"), ("run", "seed")):
        if key in cfg["scene"].get(section, {}):
            raise ConfigError(f"{label}: scene.{section}.{key} is set by the calibration grid; remove it from scene")
    for axis in ("R_d", "R_rho"):
        vals = cfg["fit"][axis]
        if any(b <= a for a, b in zip(vals, vals[1:])):
            raise ConfigError(f"{label}: fit.{axis} = {vals}: must be strictly increasing")
    grid = {(float(a), float(b)) for a in cfg["fit"]["R_d"] for b in cfg["fit"]["R_rho"]}
    for pt in cfg["fit"].get("exclude", []):
        if tuple(map(float, pt)) not in grid:
            raise ConfigError(f"{label}: fit.exclude point {pt} is not on the grid R_d {cfg['fit']['R_d']} x "
                              f"R_rho {cfg['fit']['R_rho']}")
    if len(grid) - len({tuple(map(float, pt)) for pt in cfg["fit"].get("exclude", [])}) < 1:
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


def case_id(scene: Mapping[str, Any]) -> str:
    """Stable 10-character id of a resolved chute scene (its name excluded).

    >>> from granmix.scenes.chute import load_chute
    >>> case_id(load_chute({})) == case_id(load_chute({"name": "other"}))
    True
    """
    body = {k: v for k, v in scene.items() if k != "name"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:10]


def fit_points(cfg: Mapping[str, Any]) -> list[tuple[Any, Any]]:
    """The fitted ``(R_d, R_rho)`` points: the grid's rectangle without ``fit.exclude``."""
    out = {tuple(map(float, pt)) for pt in cfg["fit"].get("exclude", [])}
    return [(a, b) for a in cfg["fit"]["R_d"] for b in cfg["fit"]["R_rho"] if (float(a), float(b)) not in out]


def cases(cfg: Mapping[str, Any]) -> list[Case]:
    """Every chute run of a calibration, fit grid first, then held-out points, then repeats."""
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
        cid = case_id(scene)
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
        :func:`run_costs` on a few finished runs).
    jobs : int
        Runs executed side by side (one per core).

    Returns
    -------
    dict
        ``runs``, ``particle_steps`` (moving and frozen particles times steps, summed),
        ``largest_run`` (particles) and ``hours`` (at the given throughput and jobs).
    """
    from granmix.scenes.chute import derive

    total, largest = 0.0, 0
    for case in cases(cfg):
        d = derive(case.scene)
        n = sum(d["expected_particles"].values()) + d["base"]["n_x"] * d["base"]["n_y"]
        total += n * d["steps_total"]
        largest = max(largest, round(n))
    runs = len(cases(cfg))
    return {"runs": runs, "particle_steps": total, "largest_run": largest, "hours": total / (throughput * jobs) / 3600.0}


def runtime_minutes(case: Case, attempt: int = 1) -> float:
    """Scheduler wall-time estimate of one chute run, min.

    Particles (bed plus frozen base) times steps over 5e6 particle-steps/s (5.5e6 per
    CPU-second measured for the chute on one rank), a factor 2 of margin, 5 minutes of
    start-up; ``attempt`` scales it for a resubmitted job.
    """
    from granmix.scenes.chute import derive as chute_derive

    d = chute_derive(case.scene)
    work = (sum(d["expected_particles"].values()) + d["base"]["n_x"] * d["base"]["n_y"]) * d["steps_total"]
    return attempt * (2 * work / 5e6 / 60 + 5)


def render_cases(cfg: Mapping[str, Any], workdir: str | Path, shard: tuple[int, int] = (0, 1),
                 only: Sequence[str] | None = None) -> list[Path]:
    """Write the run directory ``<workdir>/<case id>`` of every case (of a shard, or of ``only``), with ``case.json``."""
    from granmix.scenes.chute import render

    work = Path(workdir)
    dirs = []
    for k, case in enumerate(cases(cfg)):
        if k % shard[1] != shard[0] or (only is not None and case.id not in only):
            continue
        d = render(case.scene, work / case.id)
        info = {"id": case.id, "role": case.role, "R_d": case.R_d, "R_rho": case.R_rho, "c_l": case.c_l, "seed": case.seed}
        (d / "case.json").write_text(json.dumps(info, indent=1))
        dirs.append(d)
    return dirs


def run_cases(
    cfg: Mapping[str, Any],
    workdir: str | Path,
    *,
    mpi: str | None = None,
    liggghts: str = "liggghts",
    progress: bool = False,
    log: Any = None,
    shard: tuple[int, int] = (0, 1),
    only: Sequence[str] | None = None,
) -> list[dict[str, Any]]:
    """Render and run every case not yet finished; return their ``run.json`` contents.

    Finished runs (``run.json`` present) are skipped, interrupted ones resume
    (:func:`granmix.runs.runner.run`), so the command can be repeated after a stop.
    ``shard = (k, n)`` runs only the cases whose position in :func:`cases` is ``k``
    modulo ``n``, so ``n`` independent processes can share a grid; ``only`` restricts
    the run to the given case ids (one workflow job per case).
    """
    from granmix.runs.runner import run

    k_shard, n_shard = shard
    if not 0 <= k_shard < n_shard:
        raise ConfigError(f"shard = {k_shard}/{n_shard}: need 0 <= k < n")
    results = []
    if only is not None:
        known = {c.id for c in cases(cfg)}
        unknown = sorted(set(only) - known)
        if unknown:
            raise ConfigError(f"case id(s) {unknown} are not in this calibration; `granmix calibrate plan` lists them")
    dirs = [d for d in render_cases(cfg, workdir, shard=shard, only=only)]
    for k, d in enumerate(dirs, start=1):
        t0 = time.monotonic()
        res = run(d, ranks=cfg["ranks"], mpi=mpi, liggghts=liggghts, progress=progress)
        results.append(res)
        if log is not None:
            print(f"[{k}/{len(dirs)}] {d.name}: {res['steps']} steps, {res['particles']} atoms, "
                  f"{res['wall_time_s']:.1f} s wall ({time.monotonic() - t0:.1f} s this call)", file=log, flush=True)
    return results


# ---------------------------------------------------------------------- measurement


def _window_stats(blocks_w: np.ndarray, blocks_g: np.ndarray, d_s: float) -> tuple[np.ndarray, np.ndarray]:
    """``y = mean(w) / (mean(g) d_s)`` per bin and its standard error from block scatter.

    ``blocks_w``, ``blocks_g`` are (B, M) arrays of per-block ``w_l`` and shear rate.
    The error is the delta-method one with the block covariance of ``w`` and ``g``.
    """
    ok = np.isfinite(blocks_w) & np.isfinite(blocks_g)
    B = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(ok, blocks_w, 0.0).sum(axis=0) / B
        g = np.where(ok, blocks_g, 0.0).sum(axis=0) / B
        dw = np.where(ok, blocks_w - w, 0.0)
        dg = np.where(ok, blocks_g - g, 0.0)
        var_w = (dw**2).sum(axis=0) / (B - 1) / B
        var_g = (dg**2).sum(axis=0) / (B - 1) / B
        cov = (dw * dg).sum(axis=0) / (B - 1) / B
        y = w / (g * d_s)
        var_y = (var_w + (y * d_s) ** 2 * var_g - 2.0 * y * d_s * cov) / (g * d_s) ** 2
    y = np.where(B >= 2, y, np.nan)
    return y, np.sqrt(np.where(B >= 2, np.maximum(var_y, 0.0), np.nan))


def _block_mean_se(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ok = np.isfinite(a)
    n = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = np.where(ok, a, 0.0).sum(axis=0) / n
        v = (np.where(ok, a - m, 0.0) ** 2).sum(axis=0) / (n - 1)
        se = np.sqrt(v / n)
    return np.where(n > 0, m, np.nan), np.where(n > 1, se, np.nan), n


def measure_run(
    rundir: str | Path,
    *,
    t_start: float = 0.5,
    window: float = 0.5,
    block: float = 0.05,
    bin_width: float = 1.0,
) -> "pd.DataFrame":
    """Per-bin ``c_l``, shear rate and ``w_l`` of one chute run, in time windows.

    Parameters
    ----------
    rundir : str or Path
        A finished chute run directory (:func:`granmix.scenes.chute.render`, then run).
    t_start : float
        Frames before this simulated time are skipped (settling, start of flow), s.
    window : float
        Length of the time windows, s; each window gives one row per bin.
    block : float
        Length of the time blocks within a window, s. Means over blocks give the
        values; their scatter gives the standard errors, so velocity correlations
        shorter than a block do not make the errors optimistic.
    bin_width : float
        Bin thickness normal to the base, in large diameters.

    Returns
    -------
    pandas.DataFrame
        One row per (window, bin) with both species present, columns
        :data:`TABLE_COLUMNS` (``z_d_l``: bin centre above the base's top in ``d_l``;
        ``w_l`` m/s, ``shear_rate`` 1/s, ``dcdz`` 1/m; ``y = w_l / (gamma_dot d_s)``
        and its error ``y_se``; ``y_diffusion = A dbar^2 (dc_l/dz) / (c_l d_s)``, the
        Fickian part the relative velocity lacks, dimensionless).
    """
    import pandas as pd

    from granmix.measure.dumps import dump_files, read_frames
    from granmix.measure.kinematics import combine_kinematics, frame_kinematics
    from granmix.runs.rundir import load_run

    run_dir = Path(rundir)
    if not (run_dir / "run.json").exists():
        raise AnalysisError(f"{run_dir}: no run.json; the run has not finished (run it with `granmix calibrate run`)")
    scene, derived = load_run(run_dir)
    if derived.get("kind") != "chute":
        raise AnalysisError(f"{run_dir}: not a chute run directory (derived.kind = {derived.get('kind')!r})")
    case = json.loads((run_dir / "case.json").read_text()) if (run_dir / "case.json").exists() else {}
    sp = scene["species"]
    d_s, d_l = sp["d_s"], sp["R_d"] * sp["d_s"]
    dt = derived["dt"]
    length, gap = derived["geometry"]["length"], derived["geometry"]["gap"]
    z0 = derived["base"]["top"]
    top = derived["geometry"]["box_hi"][2] - z0
    normal_edges = np.arange(0.0, top + bin_width * d_l, bin_width * d_l)
    along_edges = np.array([0.0, length])
    vol_of_type = {int(t): math.pi / 6.0 * v["diameter"] ** 3 for t, v in derived["types"].items()}
    large_type = next(int(t) for t, v in derived["types"].items() if v["species"] == "large")
    files = dump_files(run_dir)
    if not files:
        raise AnalysisError(f"{run_dir}: no dump files in post/")
    frames = []
    for fr in read_frames(files, columns=["type", "x", "z", "vx", "vz"]):
        t = fr.timestep * dt
        if t < t_start - 1e-9:
            continue
        typ = fr["type"].astype(int)
        keep = typ != derived["wall_type"]
        typ = typ[keep]
        volume = np.vectorize(vol_of_type.get, otypes=[float])(typ) if typ.size else np.zeros(0)
        fk = frame_kinematics(fr["x"][keep], fr["z"][keep], fr["vx"][keep], fr["vz"][keep], typ == large_type,
                              volume, (z0, 0.0), along_edges, normal_edges, timestep=fr.timestep)
        frames.append((t, fk))
    if not frames:
        raise AnalysisError(f"{run_dir}: no frame after t_start = {t_start} s")
    t_end = derived["steps_total"] * dt
    rows = []
    bin_volume = length * gap * np.diff(normal_edges)
    centres = 0.5 * (normal_edges[1:] + normal_edges[:-1])
    n_windows = max(1, int(math.floor((t_end - t_start) / window + 1e-6)))
    for iw in range(n_windows):
        t_lo, t_hi = t_start + iw * window, t_start + (iw + 1) * window
        in_w = [(t, f) for t, f in frames if t_lo - 1e-9 <= t < t_hi - 1e-9]
        n_blocks = max(1, int(round(window / block)))
        blocks = []
        for ib in range(n_blocks):
            b_lo, b_hi = t_lo + ib * block, t_lo + (ib + 1) * block
            fb = [f for t, f in in_w if b_lo - 1e-9 <= t < b_hi - 1e-9]
            if fb:
                blocks.append(combine_kinematics(fb, along_edges, normal_edges))
        if len(blocks) < 2:
            continue
        c_b = np.stack([k.c_l[0] for k in blocks])
        g_b = np.stack([k.shear_rate[0] for k in blocks])
        w_b = np.stack([k.w_l[0] for k in blocks])
        c_m, c_se, _ = _block_mean_se(c_b)
        g_m, g_se, _ = _block_mean_se(g_b)
        w_m, w_se, nb = _block_mean_se(w_b)
        y, y_se = _window_stats(w_b, g_b, d_s)
        v_all = np.sum([f.v_all[0] for _, f in in_w], axis=0)
        phi = v_all / (len(in_w) * bin_volume)
        n_l = np.sum([f.n_large[0] for _, f in in_w], axis=0)
        n_s = np.sum([f.n_small[0] for _, f in in_w], axis=0)
        dcdz = np.gradient(c_m, centres) if centres.size > 1 else np.zeros_like(c_m)
        dbar = c_m * d_l + (1.0 - c_m) * d_s
        with np.errstate(invalid="ignore", divide="ignore"):
            y_diff = DIFFUSION_A * dbar**2 * dcdz / (c_m * d_s)
        for j in range(centres.size):
            if not (n_l[j] > 0 and n_s[j] > 0 and np.isfinite(y[j])):
                continue
            rows.append({
                "case": case.get("id", run_dir.name), "role": case.get("role", ""),
                "R_d": sp["R_d"], "R_rho": sp["R_rho"], "c_l0": scene["mixture"]["c_l"], "seed": scene["run"]["seed"],
                "t_lo": round(t_lo, 6), "t_hi": round(t_hi, 6), "z_d_l": centres[j] / d_l,
                "n_blocks": int(nb[j]), "n_large": int(n_l[j]), "n_small": int(n_s[j]), "solid_fraction": phi[j],
                "c_l": c_m[j], "c_l_se": c_se[j], "shear_rate": g_m[j], "shear_rate_se": g_se[j],
                "w_l": w_m[j], "w_l_se": w_se[j], "dcdz": dcdz[j],
                "y": y[j], "y_se": y_se[j], "y_diffusion": y_diff[j],
            })
    return pd.DataFrame(rows, columns=list(TABLE_COLUMNS))


# ---------------------------------------------------------------------- selection and per-point fits


def select_bins(
    table: "pd.DataFrame",
    *,
    min_solid_fraction: float = 0.45,
    min_shear_rate: float = 0.1,
    diffusion_correction: bool = True,
) -> "pd.DataFrame":
    """Rows of a measurement table used in the fit, with the fitted quantity ``y_fit``.

    A bin is used when it is dense (solid fraction at least ``min_solid_fraction``,
    which drops the dilute surface), sheared (shear rate at least ``min_shear_rate``
    times the largest shear rate among the dense bins of its run, which drops the
    creeping bed), and
    has a finite, positive error from at least three blocks.

    Parameters
    ----------
    table : pandas.DataFrame
        Rows of :func:`measure_run` (columns :data:`TABLE_COLUMNS`).
    min_solid_fraction, min_shear_rate : float
        The two thresholds.
    diffusion_correction : bool
        Fit ``y + y_diffusion`` instead of ``y``.

    Returns
    -------
    pandas.DataFrame
        The used rows with an added ``y_fit`` column.
    """
    t = table.copy()
    dense = t["solid_fraction"] >= min_solid_fraction
    gmax = t["shear_rate"].where(dense).groupby(t["case"]).transform("max")
    ok = (
        dense
        & (t["shear_rate"] >= min_shear_rate * gmax)
        & (t["n_blocks"] >= 3)
        & np.isfinite(t["y"]) & np.isfinite(t["y_se"]) & (t["y_se"] > 0)
    )
    t = t[ok].copy()
    t["y_fit"] = t["y"] + (t["y_diffusion"].fillna(0.0) if diffusion_correction else 0.0)
    return t


@dataclass(frozen=True)
class PointFit:
    """Weighted least-squares fit of ``y = (1 - c)(C_1 + C_2 c)`` at one (R_d, R_rho).

    Attributes
    ----------
    C_1, C_2 : float
        Fitted coefficients (dimensionless).
    cov : (2, 2) ndarray
        Their covariance from the bin errors alone.
    chi2 : float
        Weighted sum of squared residuals.
    dof : int
        Bins minus 2.
    scale : float
        ``sqrt(max(1, chi2 / dof))``: the factor applied to the errors when the scatter
        exceeds the bin errors.
    n : int
        Bins fitted.
    c_range : tuple of float
        Smallest and largest local ``c_l`` fitted.
    cubic_C_3, cubic_C_3_se : float
        Coefficient of an added ``(1 - c) c^2`` term and its error: a test of the
        quadratic form (|C_3| / se well above 2 means the data need more than it).
    cubic_delta_chi2 : float
        Drop in chi^2 when that term is added.
    """

    C_1: float
    C_2: float
    cov: np.ndarray
    chi2: float
    dof: int
    scale: float
    n: int
    c_range: tuple[float, float]
    cubic_C_3: float
    cubic_C_3_se: float
    cubic_delta_chi2: float

    @property
    def C_1_se(self) -> float:
        """Stated error of ``C_1``: the covariance's, scaled by :attr:`scale`."""
        return float(self.scale * math.sqrt(self.cov[0, 0]))

    @property
    def C_2_se(self) -> float:
        """Stated error of ``C_2``: the covariance's, scaled by :attr:`scale`."""
        return float(self.scale * math.sqrt(self.cov[1, 1]))

    @property
    def chi2_dof(self) -> float:
        """chi^2 per degree of freedom (NaN without degrees of freedom)."""
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    @property
    def p_value(self) -> float:
        """Probability of a chi^2 at least this large if the form and the errors were right."""
        from scipy.stats import chi2 as chi2_dist

        return float(chi2_dist.sf(self.chi2, self.dof)) if self.dof > 0 else math.nan

    def predict(self, c_l: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Model ``y`` at ``c_l`` and its stated error (from the scaled covariance)."""
        c = np.asarray(c_l, dtype=float)
        X = np.stack([(1.0 - c), (1.0 - c) * c], axis=-1)
        y = X @ np.array([self.C_1, self.C_2])
        var = np.einsum("...i,ij,...j->...", X, self.cov * self.scale**2, X)
        return y, np.sqrt(var)


def _wls(X: np.ndarray, y: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    w = 1.0 / sigma
    A = X * w[:, None]
    b = y * w
    cov = np.linalg.inv(A.T @ A)
    beta = cov @ (A.T @ b)
    chi2 = float(np.sum(((X @ beta - y) * w) ** 2))
    return beta, cov, chi2


def fit_point(
    c_l: np.ndarray,
    y: np.ndarray,
    y_se: np.ndarray,
    c_l_se: np.ndarray | None = None,
) -> PointFit:
    """Fit ``y = (1 - c)(C_1 + C_2 c)`` by weighted linear least squares.

    Parameters
    ----------
    c_l : (N,) ndarray
        Local large-particle volume concentrations of the bins.
    y : (N,) ndarray
        Measured ``w_l / (gamma_dot d_s)`` (dimensionless).
    y_se : (N,) ndarray
        Standard errors of ``y``; the weights are ``1 / y_se^2``.
    c_l_se : (N,) ndarray, optional
        Standard errors of ``c_l``; when given they are added to ``y_se`` through the
        model's slope (effective variance, two passes).

    Returns
    -------
    PointFit

    Examples
    --------
    >>> c = np.linspace(0.1, 0.9, 9)
    >>> f = fit_point(c, (1 - c) * (0.1 - 0.2 * c), np.full(9, 0.01))
    >>> round(f.C_1, 6), round(f.C_2, 6), f.dof
    (0.1, -0.2, 7)
    """
    c = np.asarray(c_l, dtype=float)
    yv = np.asarray(y, dtype=float)
    s = np.asarray(y_se, dtype=float)
    if not (c.ndim == yv.ndim == s.ndim == 1 and c.shape == yv.shape == s.shape):
        raise AnalysisError(f"c_l, y and y_se must be (N,) arrays of one length; got {c.shape}, {yv.shape}, {s.shape}")
    if c.size < 2:
        raise AnalysisError(f"a fit of C_1 and C_2 needs at least 2 bins; got {c.size}")
    if np.any(~(s > 0)) or np.any(~np.isfinite(yv)) or np.any(~np.isfinite(c)):
        raise AnalysisError("every bin needs a finite c_l and y and a positive finite error")
    X = np.stack([1.0 - c, (1.0 - c) * c], axis=1)
    sigma = s
    beta, cov, chi2 = _wls(X, yv, sigma)
    if c_l_se is not None:
        cse = np.nan_to_num(np.asarray(c_l_se, dtype=float))
        for _ in range(2):
            slope = -beta[0] + beta[1] * (1.0 - 2.0 * c)
            sigma = np.sqrt(s**2 + (slope * cse) ** 2)
            beta, cov, chi2 = _wls(X, yv, sigma)
    dof = c.size - 2
    scale = math.sqrt(max(1.0, chi2 / dof)) if dof > 0 else 1.0
    if c.size >= 4:
        X3 = np.column_stack([X, (1.0 - c) * c**2])
        b3, cov3, chi2_3 = _wls(X3, yv, sigma)
        c3, c3_se, dchi = float(b3[2]), float(math.sqrt(cov3[2, 2]) * math.sqrt(max(1.0, chi2_3 / (c.size - 3)))), chi2 - chi2_3
    else:
        c3, c3_se, dchi = math.nan, math.nan, math.nan
    return PointFit(float(beta[0]), float(beta[1]), cov, chi2, dof, scale, int(c.size),
                    (float(c.min()), float(c.max())), c3, c3_se, float(dchi))


def fit_table(table: "pd.DataFrame", *, c_l_errors: bool = True) -> "pd.DataFrame":
    """Fit every (role, R_d, R_rho, seed group) of a selected table; one row per fit.

    Rows of role ``fit`` and ``held_out`` are fitted per point over their seeds;
    ``repeat`` rows are fitted on their own per point, to compare with the ``fit`` row
    of the same point.

    Returns
    -------
    pandas.DataFrame
        Columns ``role, R_d, R_rho, n, C_1, C_1_se, C_2, C_2_se, cov_12, chi2, dof,
        chi2_dof, p_value, scale, c_min, c_max, C_3, C_3_se, delta_chi2, shear_trend,
        shear_trend_se`` (the last two from :func:`_shear_trend`).
    """
    import pandas as pd

    out = []
    for (role, R_d, R_rho), g in table.groupby(["role", "R_d", "R_rho"], sort=True):
        if len(g) < 3:
            continue
        f = fit_point(g["c_l"].to_numpy(), g["y_fit"].to_numpy(), g["y_se"].to_numpy(),
                      g["c_l_se"].to_numpy() if c_l_errors else None)
        trend, trend_se = _shear_trend(f, g)
        out.append({
            "role": role, "R_d": R_d, "R_rho": R_rho, "n": f.n,
            "C_1": f.C_1, "C_1_se": f.C_1_se, "C_2": f.C_2, "C_2_se": f.C_2_se,
            "cov_12": float(f.cov[0, 1] * f.scale**2), "chi2": f.chi2, "dof": f.dof, "chi2_dof": f.chi2_dof,
            "p_value": f.p_value, "scale": f.scale, "c_min": f.c_range[0], "c_max": f.c_range[1],
            "C_3": f.cubic_C_3, "C_3_se": f.cubic_C_3_se, "delta_chi2": f.cubic_delta_chi2,
            "shear_trend": trend, "shear_trend_se": trend_se,
        })
    return pd.DataFrame(out)


def _shear_trend(f: PointFit, g: "pd.DataFrame") -> tuple[float, float]:
    """Slope of the fit residuals against ``ln gamma_dot`` (weighted), and its error.

    The model makes ``w_l`` proportional to the local shear rate; a residual slope well
    beyond its error says ``w_l / (gamma_dot d_s)`` also depends on the shear rate (or on
    what goes with it: depth, pressure, inertial number).
    """
    y_hat, _ = f.predict(g["c_l"].to_numpy())
    r = g["y_fit"].to_numpy() - y_hat
    x = np.log(g["shear_rate"].to_numpy())
    x = x - np.average(x, weights=1 / g["y_se"].to_numpy() ** 2)
    if len(r) < 3 or not np.ptp(x) > 1e-9:
        return math.nan, math.nan
    X = np.stack([np.ones_like(x), x], axis=1)
    beta, cov, chi2 = _wls(X, r, g["y_se"].to_numpy())
    dof = len(r) - 2
    scale = math.sqrt(max(1.0, chi2 / dof)) if dof > 0 else 1.0
    return float(beta[1]), float(scale * math.sqrt(cov[1, 1]))


# ---------------------------------------------------------------------- surfaces over (R_d, R_rho)


@dataclass(frozen=True)
class Surface:
    """Weighted polynomial ``C = sum_ij a_ij (ln R_d)^i (ln R_rho)^j`` fitted to point values.

    Attributes
    ----------
    a : (I + 1, J + 1) ndarray
        Coefficients, row i the power of ln R_d, column j the power of ln R_rho.
    cov : (K, K) ndarray
        Covariance of the flattened coefficients (row-major), scaled by
        ``max(1, chi2 / dof)`` when the points scatter more than their errors.
    chi2 : float
        Weighted residual sum over the points.
    dof : int
        Points minus coefficients.
    """

    a: np.ndarray
    cov: np.ndarray
    chi2: float
    dof: int

    def _design(self, R_d: np.ndarray, R_rho: np.ndarray) -> np.ndarray:
        lx, ly = np.log(np.asarray(R_d, float)), np.log(np.asarray(R_rho, float))
        I, J = self.a.shape
        return np.stack([lx**i * ly**j for i in range(I) for j in range(J)], axis=-1)

    def predict(self, R_d: np.ndarray | float, R_rho: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Value and standard error of the surface at the given ratios."""
        X = self._design(np.asarray(R_d), np.asarray(R_rho))
        val = X @ self.a.ravel()
        err = np.sqrt(np.einsum("...i,ij,...j->...", X, self.cov, X))
        return val, err


def fit_surface_poly(
    R_d: np.ndarray, R_rho: np.ndarray, value: np.ndarray, error: np.ndarray, *, degree_R_d: int, degree_R_rho: int
) -> Surface:
    """Fit one coefficient over the points by weighted least squares in ``(ln R_d, ln R_rho)``.

    Parameters
    ----------
    R_d, R_rho : (P,) ndarray
        The calibrated points.
    value, error : (P,) ndarray
        Fitted coefficient and its stated error at each point.
    degree_R_d, degree_R_rho : int
        Highest powers; each must be below the number of distinct values on its axis.
    """
    R_d, R_rho = np.asarray(R_d, float), np.asarray(R_rho, float)
    for name, axis, deg in (("R_d", R_d, degree_R_d), ("R_rho", R_rho, degree_R_rho)):
        if deg >= np.unique(axis).size:
            raise ConfigError(
                f"surface.degree_{name} = {deg}: the grid has only {np.unique(axis).size} value(s) of {name}; "
                f"the degree must be at most {np.unique(axis).size - 1}"
            )
    lx, ly = np.log(R_d), np.log(R_rho)
    X = np.stack([lx**i * ly**j for i in range(degree_R_d + 1) for j in range(degree_R_rho + 1)], axis=1)
    beta, cov, chi2 = _wls(X, np.asarray(value, float), np.asarray(error, float))
    dof = R_d.size - X.shape[1]
    if dof > 0:
        cov = cov * max(1.0, chi2 / dof)
    return Surface(beta.reshape(degree_R_d + 1, degree_R_rho + 1), cov, chi2, dof)


def fit_surfaces(fits: "pd.DataFrame", *, degree_R_d: int = 1, degree_R_rho: int = 1) -> tuple[Surface, Surface]:
    """Surfaces of ``C_1`` and ``C_2`` from the ``fit``-role rows of :func:`fit_table`."""
    f = fits[fits["role"] == "fit"]
    if f.empty:
        raise AnalysisError("no fitted grid points: the surfaces need rows of role 'fit'")
    out = []
    for key in ("C_1", "C_2"):
        out.append(fit_surface_poly(f["R_d"].to_numpy(), f["R_rho"].to_numpy(), f[key].to_numpy(), f[f"{key}_se"].to_numpy(),
                                    degree_R_d=degree_R_d, degree_R_rho=degree_R_rho))
    return out[0], out[1]


def surface_checks(fits: "pd.DataFrame", table: "pd.DataFrame", s1: Surface, s2: Surface) -> "pd.DataFrame":
    """Surface against every fitted point, held-out point and seed repeat.

    One row per row of ``fits`` with the surface's ``C_1``, ``C_2`` and errors there, the
    differences in units of the combined error (``z_1``, ``z_2``), and, from the point's
    bins, the chi^2 per bin of the measured ``y`` against the surface's prediction
    (bin error and surface error combined; ``bins_chi2_n``).
    """
    import pandas as pd

    rows = []
    for _, r in fits.iterrows():
        c1, e1 = (float(v) for v in s1.predict(r["R_d"], r["R_rho"]))
        c2, e2 = (float(v) for v in s2.predict(r["R_d"], r["R_rho"]))
        g = table[(table["role"] == r["role"]) & (table["R_d"] == r["R_d"]) & (table["R_rho"] == r["R_rho"])]
        c = g["c_l"].to_numpy()
        pred = (1 - c) * (c1 + c2 * c)
        perr = np.sqrt(((1 - c) * e1) ** 2 + ((1 - c) * c * e2) ** 2)
        chi = np.sum((g["y_fit"].to_numpy() - pred) ** 2 / (g["y_se"].to_numpy() ** 2 + perr**2)) if len(g) else math.nan
        rows.append({
            "role": r["role"], "R_d": r["R_d"], "R_rho": r["R_rho"],
            "C_1": r["C_1"], "C_1_se": r["C_1_se"], "C_1_surface": c1, "C_1_surface_se": e1,
            "z_1": (r["C_1"] - c1) / math.hypot(r["C_1_se"], e1) if r["role"] != "fit" else (r["C_1"] - c1) / r["C_1_se"],
            "C_2": r["C_2"], "C_2_se": r["C_2_se"], "C_2_surface": c2, "C_2_surface_se": e2,
            "z_2": (r["C_2"] - c2) / math.hypot(r["C_2_se"], e2) if r["role"] != "fit" else (r["C_2"] - c2) / r["C_2_se"],
            "bins": len(g), "bins_chi2_n": chi / len(g) if len(g) else math.nan,
        })
    return pd.DataFrame(rows)


def seed_checks(fits: "pd.DataFrame") -> "pd.DataFrame":
    """Each ``repeat`` fit against the ``fit`` of the same point: differences in combined errors."""
    import pandas as pd

    rows = []
    base = fits[fits["role"] == "fit"].set_index(["R_d", "R_rho"])
    for _, r in fits[fits["role"] == "repeat"].iterrows():
        key = (r["R_d"], r["R_rho"])
        if key not in base.index:
            continue
        b = base.loc[key]
        rows.append({
            "R_d": r["R_d"], "R_rho": r["R_rho"],
            "C_1_a": b["C_1"], "C_1_b": r["C_1"], "z_1": (r["C_1"] - b["C_1"]) / math.hypot(r["C_1_se"], b["C_1_se"]),
            "C_2_a": b["C_2"], "C_2_b": r["C_2"], "z_2": (r["C_2"] - b["C_2"]) / math.hypot(r["C_2_se"], b["C_2_se"]),
        })
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------- the coefficient set and the report


def measure_cases(cfg: Mapping[str, Any], workdir: str | Path) -> "pd.DataFrame":
    """Measurement table of every finished case of a calibration (:func:`measure_run` rows).

    Cases whose run has not finished are left out and named on standard error.
    """
    import sys

    import pandas as pd

    an = cfg["analysis"]
    parts = []
    for case in cases(cfg):
        d = Path(workdir) / case.id
        if not (d / "run.json").exists():
            print(f"calibrate: case {case.id} ({case.role}, R_d={case.R_d:g}, R_rho={case.R_rho:g}, c_l={case.c_l:g}) "
                  "has not finished; left out", file=sys.stderr)
            continue
        parts.append(measure_run(d, t_start=an["t_start"], window=an["window"], block=an["block"], bin_width=an["bin_width"]))
    if not parts:
        raise AnalysisError(f"{workdir}: no finished calibration run")
    return pd.concat(parts, ignore_index=True)


def run_costs(cfg: Mapping[str, Any], workdir: str | Path) -> "pd.DataFrame":
    """Wall time, particles and steps of every finished case (from ``run.json``)."""
    import pandas as pd

    rows = []
    for case in cases(cfg):
        p = Path(workdir) / case.id / "run.json"
        if p.exists():
            r = json.loads(p.read_text())
            rows.append({"case": case.id, "role": case.role, "R_d": case.R_d, "R_rho": case.R_rho, "c_l0": case.c_l,
                         "seed": case.seed, "particles": r["particles"], "steps": r["steps"], "ranks": r["ranks"],
                         "wall_time_s": r["wall_time_s"]})
    return pd.DataFrame(rows)


def write_table(table: "pd.DataFrame", path: str | Path) -> Path:
    """Write a measurement table as compact CSV (6 significant digits), atomically."""
    p = Path(path)
    tmp = p.with_name(p.name + ".in_progress")
    table.to_csv(tmp, index=False, float_format="%.6g")
    tmp.replace(p)
    return p


def read_table(path: str | Path) -> "pd.DataFrame":
    """Read a measurement table written by :func:`write_table`; check its columns."""
    import pandas as pd

    p = Path(path)
    try:
        t = pd.read_csv(p, dtype={"case": str, "role": str})
    except FileNotFoundError as err:
        raise ConfigError(f"{p}: no such measurement table") from err
    missing = [c for c in TABLE_COLUMNS if c not in t.columns]
    if missing:
        raise ConfigError(f"{p}: not a calibration table; missing columns {missing}")
    return t


def analyse_table(cfg: Mapping[str, Any], table: "pd.DataFrame") -> dict[str, Any]:
    """Selection, per-point fits, surfaces and checks from a measurement table.

    Returns
    -------
    dict
        ``selected`` (rows used), ``fits`` (:func:`fit_table`), ``surfaces``
        (``(C_1, C_2)`` :class:`Surface`), ``checks`` (:func:`surface_checks`),
        ``seeds`` (:func:`seed_checks`) and ``sanity`` (:func:`sanity_checks`).
    """
    an, su = cfg["analysis"], cfg["surface"]
    sel = select_bins(table, min_solid_fraction=an["min_solid_fraction"], min_shear_rate=an["min_shear_rate"],
                      diffusion_correction=an["diffusion_correction"])
    fits = fit_table(sel)
    s1, s2 = fit_surfaces(fits, degree_R_d=su["degree_R_d"], degree_R_rho=su["degree_R_rho"])
    return {
        "selected": sel, "fits": fits, "surfaces": (s1, s2),
        "checks": surface_checks(fits, sel, s1, s2), "seeds": seed_checks(fits),
        "sanity": sanity_checks(fits, s1, s2),
        "sensitivity": sensitivity(table, an),
    }


def sensitivity(table: "pd.DataFrame", analysis: Mapping[str, Any]) -> "pd.DataFrame":
    """Point fits of the ``fit`` role under other selections: the chosen one, without the
    diffusion correction, and with the flowing-layer threshold raised to 0.25 of the
    largest shear rate (only the faster-sheared bins)."""
    import pandas as pd

    variants = [
        ("as configured", dict(analysis)),
        ("no diffusion correction", {**analysis, "diffusion_correction": False}),
        ("shear rate >= 0.25 of largest", {**analysis, "min_shear_rate": 0.25}),
    ]
    parts = []
    for label, an in variants:
        sel = select_bins(table[table["role"] == "fit"], min_solid_fraction=an["min_solid_fraction"],
                          min_shear_rate=an["min_shear_rate"], diffusion_correction=an["diffusion_correction"])
        f = fit_table(sel)
        f.insert(0, "selection", label)
        parts.append(f)
    return pd.concat(parts, ignore_index=True)


def sanity_checks(fits: "pd.DataFrame", s1: Surface, s2: Surface) -> list[dict[str, Any]]:
    """The physics brief's qualitative anchors, evaluated (not imposed).

    - at ``R_rho = 1`` large particles rise at all concentrations: ``C_1 > 0`` and
      ``C_1 + C_2 > 0`` (per fitted point, with the number of errors);
    - size-only magnitude: ``C_1`` at ``R_rho = 1`` against ``0.26 ln R_d``;
    - ``R_d = 1.5``, ``c_l = 0.1``: rise at ``R_rho = 1``, near-mixed at 2, sink at 3,
      from the surfaces (value and error of ``w_l / (gamma_dot d_s)``).
    """
    out: list[dict[str, Any]] = []
    f = fits[(fits["role"] == "fit") & np.isclose(fits["R_rho"], 1.0)]
    for _, r in f.iterrows():
        s_sum = math.sqrt(r["C_1_se"] ** 2 + r["C_2_se"] ** 2 + 2 * r["cov_12"])
        anchor = PERCOLATION_ANCHOR * math.log(r["R_d"])
        out.append({"check": f"R_rho=1, R_d={r['R_d']:g}: C_1 > 0", "value": r["C_1"], "error": r["C_1_se"], "pass": bool(r["C_1"] > 0)})
        out.append({"check": f"R_rho=1, R_d={r['R_d']:g}: C_1 + C_2 > 0", "value": r["C_1"] + r["C_2"], "error": s_sum,
                    "pass": bool(r["C_1"] + r["C_2"] > 0)})
        out.append({"check": f"R_rho=1, R_d={r['R_d']:g}: C_1 / (0.26 ln R_d)", "value": r["C_1"] / anchor,
                    "error": r["C_1_se"] / anchor, "pass": None})
    c = 0.1
    for R_rho, want in ((1.0, "rising"), (2.0, "mixed"), (3.0, "sinking")):
        c1, e1 = (float(v) for v in s1.predict(1.5, R_rho))
        c2, e2 = (float(v) for v in s2.predict(1.5, R_rho))
        y = (1 - c) * (c1 + c2 * c)
        e = (1 - c) * math.hypot(e1, c * e2)
        if abs(y) <= 2 * e:
            got = "mixed"
        else:
            got = "rising" if y > 0 else "sinking"
        out.append({"check": f"R_d=1.5, c_l=0.1, R_rho={R_rho:g}: expect {want}", "value": y, "error": e, "pass": got == want, "got": got})
    return out


def build_set(cfg: Mapping[str, Any], result: Mapping[str, Any], *, config_name: str, costs: "pd.DataFrame | None" = None,
              date: str | None = None, engine: str = "LIGGGHTS-PUBLIC 3.8.0 (Debian package liggghts, Open MPI)") -> Any:
    """The coefficient set (:class:`granmix.model.coefficients.CoefficientSet`) with its provenance.

    The surfaces are the polynomial fits; the validity range is the calibrated one:
    the fit grid's ``R_d`` and ``R_rho`` span and the fitted local ``c_l`` span.
    ``config_name`` is recorded relative to the working directory when it lies inside
    it, so that a set carries no directory of the machine it was made on.
    """
    import datetime as dt
    import os

    if os.path.isabs(config_name) and not os.path.relpath(config_name).startswith(".."):
        config_name = Path(os.path.relpath(config_name)).as_posix()

    from granmix.scenes.chute import load_chute
    from granmix.model.coefficients import CoefficientSet, Validity

    s1, s2 = result["surfaces"]
    sel = result["selected"]
    fitsel = sel[sel["role"] == "fit"]
    # A grid without its excluded corner is valid only up to the largest fitted mass ratio.
    heaviest = max(float(b) * float(a) ** 3 for a, b in fit_points(cfg)) if cfg["fit"].get("exclude") else float("inf")
    validity = Validity(
        (float(min(cfg["fit"]["R_d"])), float(max(cfg["fit"]["R_d"]))),
        (float(min(cfg["fit"]["R_rho"])), float(max(cfg["fit"]["R_rho"]))),
        (round(float(fitsel["c_l"].min()), 3), round(float(fitsel["c_l"].max()), 3)),
        heaviest,
    )
    scene = load_chute(cfg["scene"])
    g, an = scene["geometry"], cfg["analysis"]
    fits = result["fits"]
    table = "; ".join(
        f"(R_d={r.R_d:g}, R_rho={r.R_rho:g}): C_1={r.C_1:.4f}+-{r.C_1_se:.4f}, C_2={r.C_2:.4f}+-{r.C_2_se:.4f}, chi2/dof={r.chi2_dof:.2f}"
        for r in fits[fits["role"] == "fit"].itertuples()
    )
    cost = ""
    if costs is not None and not costs.empty:
        cost = (f" {len(costs)} runs, {costs['wall_time_s'].sum() / 3600:.2f} h of wall time in total on "
                f"{int(costs['ranks'].max())} rank(s) each (median {costs['wall_time_s'].median():.0f} s per run).")
    prov = {
        "source": f"granmix calibration {cfg['name']} ({config_name})",
        "method": (
            "Per point: w_l/(gamma_dot d_s) against local c_l in bins normal to the base of periodic-chute runs "
            f"(bins of {an['bin_width']:g} d_l, windows of {an['window']:g} s from t = {an['t_start']:g} s, errors from "
            f"{an['block']:g} s blocks; bins with solid fraction >= {an['min_solid_fraction']:g} and shear rate >= "
            f"{an['min_shear_rate']:g} of the run's largest), fitted to (1 - c_l)(C_1 + C_2 c_l) by weighted linear least "
            "squares, errors scaled by sqrt(chi2/dof) where above 1"
            + (", Fickian part A gamma_dot dbar^2 (dc/dz)/c with A = 0.042 added back" if an["diffusion_correction"] else "")
            + f". Surfaces: weighted polynomials of degree {cfg['surface']['degree_R_d']} in ln R_d and "
            f"{cfg['surface']['degree_R_rho']} in ln R_rho through the point values."
        ),
        "date": date or dt.date.today().isoformat(),
        "engine": engine,
        "scene": (
            f"granmix chute (templates/chute.liggghts.j2, workflow/schemas/chute.schema.yaml): periodic length "
            f"{g['length']:g} d_l, gap {g['gap']:g} d_l, bed {g['depth']:g} d_l on a base of frozen d_s spheres, "
            f"{g['angle']:g} degrees, d_s = {scene['species']['d_s']:g} m, rho_s = {scene['species']['rho_s']:g} kg/m^3, "
            f"t_c = {scene['contacts']['t_c']:g} s, e = {scene['contacts']['restitution']:g}, mu = {scene['contacts']['friction']:g}, "
            f"dt = t_c/{scene['run']['steps_per_collision']}, {scene['run']['duration']:g} s of flow per run"
        ),
        "notes": (
            f"Grid R_d {cfg['fit']['R_d']} x R_rho {cfg['fit']['R_rho']}"
            + (f" without {cfg['fit']['exclude']}" if cfg["fit"].get("exclude") else "")
            + f", initial c_l {cfg['c_l']}, seeds {cfg['seeds']}; "
            f"held out {cfg['held_out']}; seed repeat {cfg['seed_repeat'].get('points', [])} with seeds "
            f"{cfg['seed_repeat'].get('seeds', [])}.{cost} Regenerate: granmix calibrate run {config_name} -w WORKDIR && "
            f"granmix calibrate measure {config_name} -w WORKDIR -o {cfg['name']}.bins.csv && granmix calibrate fit "
            f"{config_name} {cfg['name']}.bins.csv -o {cfg['name']}.yaml (the fit alone from the shipped bins table needs "
            f"only the last step). Point fits: {table}."
        ),
    }
    return CoefficientSet.polynomial(s1.a, s2.a, prov, validity, name=cfg["name"])


def _fmt(v: Any, nd: int = 4) -> str:
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return "nan" if not math.isfinite(f) else f"{f:.{nd}g}"


def _md_table(df: "pd.DataFrame", cols: Sequence[str]) -> str:
    head = "| " + " | ".join(cols) + " |\n| " + " | ".join("---" for _ in cols) + " |\n"
    body = "".join("| " + " | ".join(_fmt(r[c]) for c in cols) + " |\n" for _, r in df.iterrows())
    return head + body


def report_text(cfg: Mapping[str, Any], result: Mapping[str, Any], costs: "pd.DataFrame | None" = None) -> str:
    """The fit report as Markdown: point fits, form test, surfaces, held-out and seed checks, anchors, cost."""
    import pandas as pd

    fits, checks, seeds = result["fits"], result["checks"], result["seeds"]
    s1, s2 = result["surfaces"]
    lines = [f"# Calibration {cfg['name']}\n"]
    lines.append("## Point fits: w_l/(gamma_dot d_s) = (1 - c_l)(C_1 + C_2 c_l)\n")
    lines.append("Errors are the weighted-least-squares ones scaled by `scale = sqrt(max(1, chi2/dof))`. "
                 "`C_3` is the coefficient of an added `(1 - c_l) c_l^2` term: where `|C_3|/C_3_se` is well above 2 "
                 "the quadratic form does not describe the data. `shear_trend` is the slope of the residuals against "
                 "ln gamma_dot: where it is well beyond its error, w_l is not proportional to the shear rate alone.\n")
    lines.append(_md_table(fits, ["role", "R_d", "R_rho", "n", "C_1", "C_1_se", "C_2", "C_2_se", "chi2_dof", "p_value",
                                  "c_min", "c_max", "C_3", "C_3_se", "shear_trend", "shear_trend_se"]))
    eq = []
    for _, r in fits.iterrows():
        ceq = -r["C_1"] / r["C_2"] if r["C_2"] != 0 else math.nan
        eq.append({"role": r["role"], "R_d": r["R_d"], "R_rho": r["R_rho"], "c_eq": ceq if 0 < ceq < 1 else math.nan,
                   "class": "bidirectional" if 0 < ceq < 1 else ("rising" if r["C_1"] > 0 else "sinking")})
    lines.append("\n## Equilibrium concentration per point (-C_1/C_2 where in (0, 1))\n")
    lines.append(_md_table(pd.DataFrame(eq), ["role", "R_d", "R_rho", "c_eq", "class"]))
    lines.append("\n## Surfaces\n")
    for name, s in (("C_1", s1), ("C_2", s2)):
        lines.append(f"- {name} = sum a_ij (ln R_d)^i (ln R_rho)^j, a = {np.array2string(s.a, precision=5)}, "
                     f"chi2 = {s.chi2:.3g} on {s.dof} dof\n")
    lines.append("\n## Surface against points (z: difference in combined errors; bins_chi2_n: measured bins against the surface's curve)\n")
    lines.append(_md_table(checks, ["role", "R_d", "R_rho", "C_1", "C_1_surface", "C_1_surface_se", "z_1", "C_2", "C_2_surface",
                                    "C_2_surface_se", "z_2", "bins", "bins_chi2_n"]))
    if not seeds.empty:
        lines.append("\n## Seed repeat (a: grid seeds, b: other seeds)\n")
        lines.append(_md_table(seeds, ["R_d", "R_rho", "C_1_a", "C_1_b", "z_1", "C_2_a", "C_2_b", "z_2"]))
    if "sensitivity" in result:
        lines.append("\n## Sensitivity of the point fits to the selection\n")
        lines.append(_md_table(result["sensitivity"], ["selection", "R_d", "R_rho", "n", "C_1", "C_1_se", "C_2", "C_2_se", "chi2_dof"]))
    lines.append("\n## Physics anchors (evaluated, not imposed)\n")
    lines.append(_md_table(pd.DataFrame(result["sanity"]).fillna("-"), ["check", "value", "error", "pass"]))
    if costs is not None and not costs.empty:
        lines.append("\n## Cost\n")
        lines.append(f"{len(costs)} runs, {costs['wall_time_s'].sum():.0f} s wall in total "
                     f"({costs['wall_time_s'].sum() / 3600:.2f} h), {costs['particles'].mean():.0f} particles and "
                     f"{costs['steps'].iloc[0]} steps per run on average; per run: median {costs['wall_time_s'].median():.0f} s, "
                     f"max {costs['wall_time_s'].max():.0f} s. Throughput "
                     f"{(costs['particles'] * costs['steps']).sum() / costs['wall_time_s'].sum():.3g} particle-steps per second per run.\n")
    return "".join(lines)


def plot_fits(result: Mapping[str, Any], path: str | Path) -> Path:
    """One panel per point: measured bins with errors, the point fit and the surface's curve."""
    import matplotlib

    matplotlib.use("agg")
    import matplotlib.pyplot as plt

    fits, sel = result["fits"], result["selected"]
    s1, s2 = result["surfaces"]
    n = len(fits)
    cols = min(4, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False, sharex=True)
    c = np.linspace(0, 1, 101)
    for ax, (_, r) in zip(axes.ravel(), fits.iterrows()):
        g = sel[(sel["role"] == r["role"]) & (sel["R_d"] == r["R_d"]) & (sel["R_rho"] == r["R_rho"])]
        ax.errorbar(g["c_l"], g["y_fit"], yerr=g["y_se"], fmt=".", ms=3, lw=0.6, color="0.4")
        ax.plot(c, (1 - c) * (r["C_1"] + r["C_2"] * c), color="C3", label="point fit")
        a1, _ = s1.predict(r["R_d"], r["R_rho"])
        a2, _ = s2.predict(r["R_d"], r["R_rho"])
        ax.plot(c, (1 - c) * (float(a1) + float(a2) * c), color="C0", ls="--", label="surface")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_title(f"{r['role']} R_d={r['R_d']:g} R_rho={r['R_rho']:g}", fontsize=8)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    axes[0, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("local c_l")
    for ax in axes[:, 0]:
        ax.set_ylabel("w_l / (gamma_dot d_s)")
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p
