"""Which calibration scene gives the smaller error in w_l/(gamma_dot d_s) per core-hour: heap or chute?

Usage::

    python bench/calibration_scene.py [HEAP_RUN_DIR CHUTE_RUN_DIR [CHUTE_RUN_DIR ...]]

Without arguments it renders and runs, in a temporary directory, the demo heap
(``R_d = 1.5``, ``R_rho = 1``, feed ``c_l = 0.1``) and the default chute at the same
ratios started from ``c_l = 0.25``, one rank each (a few minutes on an idle core).

Both kinds of run are measured the same way: frames 0.1 s apart (the demo heap's dump
interval; the chute's frames are thinned to it), per-bin ``y = w_l / (gamma_dot d_s)``
from :mod:`granmix.measure.kinematics` with its frame-to-frame standard error (delta method,
shear-rate and ``w_l`` errors combined), bins used where the shear rate is at least a
tenth of the run's largest dense-bin value and at least ten frames contributed. The
figure of merit is the information ``I = sum over used bins of 1 / se_y^2`` per
particle-step and per hour of single-rank wall time (both recorded by the run); ``1 /
sqrt(I)`` is the error of a ``y`` pooled over those bins, and a fit's ``C_1, C_2`` errors
scale with it. The range of local ``c_l`` the used bins cover is printed too: the heap
at one feed sees only concentrations near its feed.
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

import numpy as np


def _particle_steps(run_dir: Path) -> float:
    """Sum over thermo intervals of atoms x steps (a filling heap grows during the run)."""
    thermo = re.compile(r"^\s*(\d+)\s+(\d+)\s+\S+\s+\S+\s*$")
    pts = [(int(m.group(1)), int(m.group(2))) for line in (run_dir / "log.liggghts").open(errors="replace")
           if (m := thermo.match(line))]
    pts.sort()
    return float(sum(0.5 * (a1 + a2) * (s2 - s1) for (s1, a1), (s2, a2) in zip(pts, pts[1:])))


def _information(y: np.ndarray, se: np.ndarray, c: np.ndarray) -> tuple[float, int, float, float]:
    ok = np.isfinite(y) & np.isfinite(se) & (se > 0)
    return float(np.sum(1.0 / se[ok] ** 2)), int(ok.sum()), float(np.min(c[ok])), float(np.max(c[ok]))


def _y_and_se(w: np.ndarray, w_se: np.ndarray, g: np.ndarray, g_se: np.ndarray, d_s: float) -> tuple[np.ndarray, np.ndarray]:
    y = w / (g * d_s)
    se = np.sqrt(w_se**2 + (y * d_s * g_se) ** 2) / np.abs(g * d_s)
    return y, se


def heap(run_dir: Path) -> dict[str, float]:
    from granmix.measure.deposit import analyse_run
    from granmix.runs.rundir import load_run

    scene, _ = load_run(run_dir)
    k = analyse_run(run_dir, kinematics=True, t_start=1.0).kinematics
    d_s = scene["species"]["d_s"]
    g, w = k.shear_rate.ravel(), k.w_l.ravel()
    use = (g >= 0.1 * np.nanmax(g)) & (k.n_frames.ravel() >= 10)
    y, se = _y_and_se(w, k.w_l_se.ravel(), g, k.shear_rate_se.ravel(), d_s)
    info, n, c_lo, c_hi = _information(np.where(use, y, np.nan), se, k.c_l.ravel())
    return _summary("heap", run_dir, info, n, c_lo, c_hi)


def chute(run_dir: Path, spacing: float = 0.1, t_start: float = 0.5) -> dict[str, float]:
    from granmix.measure.dumps import dump_files, read_frames
    from granmix.measure.kinematics import combine_kinematics, frame_kinematics
    from granmix.runs.rundir import load_run

    scene, d = load_run(run_dir)
    d_s, d_l = scene["species"]["d_s"], scene["species"]["R_d"] * scene["species"]["d_s"]
    every = max(1, round(spacing / d["dump_interval"]))
    edges = np.arange(0.0, d["geometry"]["box_hi"][2], d_l)
    along = np.array([0.0, d["geometry"]["length"]])
    vol = {int(t): math.pi / 6 * v["diameter"] ** 3 for t, v in d["types"].items()}
    frames = []
    for fr in read_frames(dump_files(run_dir), columns=["type", "x", "z", "vx", "vz"]):
        step = fr.timestep
        if step * d["dt"] < t_start - 1e-9 or (step // d["dump_every"]) % every:
            continue
        typ = fr["type"].astype(int)
        m = typ != d["wall_type"]
        v = np.array([vol[t] for t in typ[m]])
        frames.append(frame_kinematics(fr["x"][m], fr["z"][m], fr["vx"][m], fr["vz"][m], typ[m] == 2, v,
                                       (d["base"]["top"], 0.0), along, edges, timestep=step))
    k = combine_kinematics(frames, along, edges)
    vbin = d["geometry"]["length"] * d["geometry"]["gap"] * d_l
    phi = np.sum([f.v_all[0] for f in frames], axis=0) / (len(frames) * vbin)
    g = k.shear_rate[0]
    dense = phi >= 0.45
    use = dense & (g >= 0.1 * np.nanmax(np.where(dense, g, np.nan))) & (k.n_frames[0] >= 10)
    y, se = _y_and_se(k.w_l[0], k.w_l_se[0], g, k.shear_rate_se[0], d_s)
    info, n, c_lo, c_hi = _information(np.where(use, y, np.nan), se, k.c_l[0])
    return _summary("chute", run_dir, info, n, c_lo, c_hi)


def _summary(kind: str, run_dir: Path, info: float, n: int, c_lo: float, c_hi: float) -> dict[str, float]:
    from granmix.runs.rundir import read_run_record

    run = read_run_record(run_dir)
    ps = _particle_steps(run_dir)
    wall_h = run["wall_time_s"] / 3600.0
    return {"kind": kind, "run": run_dir.name, "bins": n, "c_l_lo": c_lo, "c_l_hi": c_hi, "info": info,
            "pooled_se": 1 / math.sqrt(info), "particle_steps": ps, "wall_h": wall_h,
            "info_per_1e9_particle_steps": info / ps * 1e9, "info_per_wall_h": info / wall_h}


def _run_defaults(work: Path) -> list[str]:
    from granmix.runs.rundir import render
    from granmix.runs.runner import run

    heap_dir = render("demo", work / "heap")
    chute_dir = render({"species": {"R_d": 1.5, "R_rho": 1.0}, "mixture": {"c_l": 0.25}}, work / "chute", scene_type="chute")
    for d in (heap_dir, chute_dir):
        run(d, progress=False)
    return [str(heap_dir), str(chute_dir)]


def main(argv: list[str]) -> int:
    if len(argv) == 1:
        print(__doc__)
        return 2
    if not argv:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            return main(_run_defaults(Path(tmp)))
    rows = [heap(Path(argv[0]))] + [chute(Path(p)) for p in argv[1:]]
    keys = list(rows[0])
    print("\t".join(keys))
    for r in rows:
        print("\t".join(f"{r[k]:.4g}" if isinstance(r[k], float) else str(r[k]) for k in keys))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
