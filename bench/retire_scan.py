"""How deep and how often to retire: a small scan of ``run.retire`` against the plain heap, on one window.

    python bench/retire_scan.py --settings 3,1,1 4,2,2 [--duration 10] [--R-rho 1] [--window 4 10]
                                [--reference plain=RUN_DIR --reference k4-s2-T1=RUN_DIR]
                                [--workdir runs/cost] [--csv docs/cost/scan.csv] [--cores 2]

Each setting ``DEPTH,SKIN,INTERVAL`` (large diameters, large diameters, s) is a retiring
run of the source study's heap (``paper``, 40 cm, ``R_d = 1.5``, feed ``c_l = 0.1``, same
seed) filled for ``--duration``; up to ``--cores`` of them run at the same time, one core
each. The references are finished runs of the same scene filled longer (the plain heap and
the retiring run of ``bench/retire.py``); a run's first seconds do not depend on how long
it will run (the feed rises with the heap, not with the duration), so every run is
measured on the same window of deposit, ``--window`` (s), with the same analysis of its
dumps up to the window's end:

- ``xbar_l`` with its jackknife error, the flowing layer's depth and surface speed;
- the places refilled: retired before the window's last dump and, in that dump, with a
  simulated particle's centre within half a small diameter of where they were;
- the particles held (mean over the window's last quarter) and the engine time to the
  window's end (from the thermo lines, ``bench/retire.py``'s curve), against the plain run.

A finished setting is not run again. Printed last: each setting's difference from the
plain run in combined standard errors and its engine-time ratio.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from retire import cost_curve, granmix  # noqa: E402

COLUMNS = ("label", "depth", "skin", "interval", "R_rho", "window_s", "xbar_l", "xbar_l_se", "delta_m",
           "surface_speed_m_s", "retired", "refilled", "held_mean", "engine_s", "z_vs_plain", "speedup_vs_plain")


def _setting(text: str) -> tuple[float, float, float]:
    try:
        depth, skin, interval = (float(v) for v in text.split(","))
    except ValueError:
        raise SystemExit(f"--settings {text!r}: expected DEPTH,SKIN,INTERVAL, e.g. 3,1,1") from None
    if not 0 <= skin < depth or interval <= 0:
        raise SystemExit(f"--settings {text!r}: allowed 0 <= SKIN < DEPTH and INTERVAL > 0")
    return depth, skin, interval


def _run_all(dirs: list[Path], cores: int) -> None:
    """Run the unfinished directories, ``cores`` at a time, one rank each."""
    todo = [d for d in dirs if not (d / "run.json").exists()]
    while todo:
        batch, todo = todo[:cores], todo[cores:]
        procs = []
        for d in batch:
            log = (d / "bench-run.out").open("w")
            procs.append((d, subprocess.Popen(granmix("run", str(d), "--ranks", "1", "--mpi", "mpiexec --bind-to none",
                                                      "--no-progress"), stdout=log, stderr=subprocess.STDOUT)))
        for d, proc in procs:
            _, status, usage = os.wait4(proc.pid, 0)
            if status != 0:
                raise SystemExit(f"{d}: granmix run failed; see {d / 'bench-run.out'}")
            (d / "bench-cpu.json").write_text(json.dumps({"cpu_s": usage.ru_utime + usage.ru_stime}))


def _refilled(d: Path, t_end: float) -> tuple[int, int]:
    """(retired before the last dump at or before t_end, of those whose place is taken in that dump)."""
    from scipy.spatial import cKDTree

    from granmix.measure.dumps import dump_files, read_frames
    from granmix.measure.retired import read_retired

    doc = json.loads((d / "scene.json").read_text())
    dt, d_s = doc["derived"]["dt"], doc["scene"]["species"]["d_s"]
    files = [f for f in dump_files(d) if int(f.name.split(".")[1]) * dt <= t_end + 1e-9]
    last = next(iter(read_frames(files[-1:])))
    retired = read_retired(d, up_to=last.timestep)
    gone = retired.step < last.timestep
    if not gone.any():
        return 0, 0
    tree = cKDTree(np.column_stack([last["x"], last["y"], last["z"]]))
    dist, _ = tree.query(np.column_stack([retired.x, retired.y, retired.z])[gone])
    return int(gone.sum()), int((dist < 0.5 * d_s).sum())


def measure(label: str, d: Path, window: tuple[float, float], setting: tuple[float, ...] | None) -> dict[str, object]:
    """One row of the scan: the run measured on the window."""
    from granmix.measure.deposit import analyse_run
    from granmix.measure.dumps import dump_files

    dt = json.loads((d / "scene.json").read_text())["derived"]["dt"]
    # only the dumps up to the window's end: the last frame, which decides what is deposit,
    # is then at the same time in a run filled longer as in one that stops there
    files = [f for f in dump_files(d) if int(f.name.split(".")[1]) * dt <= window[1] + 1e-9]
    res = analyse_run(d, t_start=window[0], t_end=window[1], dumps=files)
    assert res is not None
    m, layer = res.metrics, res.metrics["flowing_layer"]
    curve = cost_curve(d)
    t, held, cost = curve[:, 0], curve[:, 1], curve[:, 2]
    tail = (t >= window[1] - 0.25 * (window[1] - window[0])) & (t <= window[1] + 1e-9)
    retired, refilled = _refilled(d, window[1])
    sp = json.loads((d / "scene.json").read_text())["scene"]["species"]
    return {"label": label, "depth": setting[0] if setting else "", "skin": setting[1] if setting else "",
            "interval": setting[2] if setting else "", "R_rho": sp["R_rho"], "window_s": f"{window[0]:g}-{window[1]:g}",
            "xbar_l": round(m["xbar_l"], 5), "xbar_l_se": round(m["xbar_l_se"], 5),
            "delta_m": round(layer["delta_m"], 5), "surface_speed_m_s": round(layer["surface_speed_m_s"], 4),
            "retired": retired, "refilled": refilled, "held_mean": int(np.mean(held[tail])),
            "engine_s": round(float(np.interp(window[1], t, cost)), 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--settings", nargs="+", type=_setting, required=True, metavar="DEPTH,SKIN,INTERVAL")
    ap.add_argument("--reference", action="append", default=[], metavar="LABEL=RUN_DIR",
                    help="a finished run of the same scene measured on the same window; one labelled 'plain' is "
                         "the baseline of the comparison")
    ap.add_argument("--R-rho", type=float, default=1.0)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--window", type=float, nargs=2, default=(4.0, 10.0), metavar=("T0", "T1"))
    ap.add_argument("--workdir", type=Path, default=Path("runs/cost"))
    ap.add_argument("--csv", type=Path, default=Path("docs/cost/scan.csv"))
    ap.add_argument("--cores", type=int, default=2)
    args = ap.parse_args()
    if args.window[1] > args.duration + 1e-9:
        raise SystemExit(f"--window ends at {args.window[1]:g} s, after the runs' --duration {args.duration:g} s")
    refs = []
    for spec in args.reference:
        label, _, path = spec.partition("=")
        if not (Path(path) / "run.json").exists():
            raise SystemExit(f"--reference {spec!r}: {path} is not a finished run directory")
        refs.append((label, Path(path)))
    dirs = []
    for depth, skin, interval in args.settings:
        d = args.workdir / (f"scan-k{depth:g}-s{skin:g}-T{interval:g}-Rd1.5-Rrho{args.R_rho:g}-c0.1-W0.4-"
                            f"{args.duration:g}s")
        if not (d / "scene.json").exists():
            sets = [f"run.duration={args.duration:g}", f"species.R_rho={args.R_rho:g}", "species.R_d=1.5",
                    "feed.c_l=0.1", "geometry.width=0.4", f"run.retire.interval={interval:g}",
                    f"run.retire.depth={depth:g}", f"run.retire.skin={skin:g}"]
            cmd = granmix("render", "paper", "-o", str(d))
            for s in sets:
                cmd += ["--set", s]
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        dirs.append(d)
    _run_all(dirs, args.cores)
    window = (args.window[0], args.window[1])
    rows = [measure(label, d, window, None) for label, d in refs]
    rows += [measure(f"k{s[0]:g}-s{s[1]:g}-T{s[2]:g}", d, window, s) for s, d in zip(args.settings, dirs)]
    plain = next((r for r in rows if r["label"] == "plain"), None)
    for r in rows:
        if plain is not None:
            z = (float(r["xbar_l"]) - float(plain["xbar_l"])) / np.hypot(float(r["xbar_l_se"]), float(plain["xbar_l_se"]))
            r["z_vs_plain"] = round(float(z), 2)
            r["speedup_vs_plain"] = round(float(plain["engine_s"]) / float(r["engine_s"]), 2)
    args.csv.parent.mkdir(parents=True, exist_ok=True)
    with args.csv.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    for r in rows:
        print("  ".join(f"{k}={r.get(k, '')}" for k in COLUMNS))
    for r in rows:
        if plain is not None and r is not plain:
            print(f"{r['label']}: xbar_l {r['xbar_l']} +- {r['xbar_l_se']} against the plain run's "
                  f"{plain['xbar_l']} +- {plain['xbar_l_se']} ({r['z_vs_plain']} combined errors), "
                  f"{r['refilled']} of {r['retired']} retired places refilled, "
                  f"{r['speedup_vs_plain']}x less engine time to {window[1]:g} s")


if __name__ == "__main__":
    main()
