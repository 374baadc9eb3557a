"""Retiring the buried deposit against the plain heap: cost and answer, side by side.

    python bench/retire.py [--R-rho 1 3] [--duration 16] [--width 0.4] [--workdir runs/cost]
                           [--interval 1] [--depth 6] [--skin 3] [--csv docs/cost/retire.csv]
                           [--modes plain retire]

For each density ratio the plain and the retiring run of the same scene (the ``paper``
heap by default, ``R_d = 1.5``, feed ``c_l = 0.1``, same seed) run at the same time, one
core each, so both see the same machine. Each run's CPU time is measured from the
operating system (``os.wait4``: LIGGGHTS, MPI and, for the retiring run, the Python
decisions between its segments); its cost per simulated second against time comes from
the thermo lines (wall-clock time per step of the engine, by segment) and is drawn, with
the particles held, in ``--figure``. Printed: both
runs' CPU seconds, particles at the end, ``xbar_l`` with its standard error, the flowing
layer's depth and surface speed, the CPU time granmix's cost model expected, and last the CPU ratio at the run's duration and the
ratio projected to 40 s from the measured curves (the plain run's cost rate grows with
the particles it holds, extrapolated linearly in time from its last half; the retiring
run's levels off, extrapolated by the mean of its last quarter).

A pair whose run directories already hold finished runs is not run again (the study
resumes); rows are written to ``--csv`` as each pair finishes.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

_THERMO = re.compile(r"^\s*(\d+)\s+(\d+)\s+(\S+)\s+(\S+)\s*$")
_SEGMENT = re.compile(r"^# granmix run: .* \(from step (\d+)\)")
CSV_COLUMNS = ("R_d", "R_rho", "c_l", "mode", "duration_s", "cpu_s", "particles_end", "xbar_l", "xbar_l_se",
               "delta_m", "surface_speed_m_s", "retired", "particle_steps", "engine_s", "cpu_source", "cpu_s_estimate")


def granmix(*args: str) -> list[str]:
    """The granmix command beside this Python."""
    return [str(Path(sys.executable).with_name("granmix")), *args]


def render(out: Path, R_rho: float, args: argparse.Namespace, retire: bool) -> None:
    """Render one run directory unless it exists."""
    if (out / "scene.json").exists():
        return
    sets = [f"run.duration={args.duration:g}", f"species.R_rho={R_rho:g}", f"species.R_d={args.R_d:g}",
            f"feed.c_l={args.c_l:g}", f"geometry.width={args.width:g}"]
    if retire:
        sets += [f"run.retire.interval={args.interval:g}", f"run.retire.depth={args.depth:g}",
                 f"run.retire.skin={args.skin:g}"]
    else:  # the paper preset retires by default: the plain side must turn it off
        sets += ["run.retire.interval=null"]
    cmd = granmix("render", args.scene, "-o", str(out))
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def run_side_by_side(dirs: list[Path]) -> dict[Path, float]:
    """Run the unfinished directories at the same time (one rank each); CPU seconds of each."""
    procs = {}
    for d in dirs:
        if (d / "run.json").exists() or (d / "bench-run.out").exists() and _running(d):
            continue
        log = (d / "bench-run.out").open("w")
        procs[d] = subprocess.Popen(granmix("run", str(d), "--ranks", "1", "--mpi", "mpiexec --bind-to none",
                                            "--no-progress"), stdout=log, stderr=subprocess.STDOUT)
    cpu = {}
    for d, proc in procs.items():
        _, status, usage = os.wait4(proc.pid, 0)
        if status != 0:
            raise SystemExit(f"{d}: granmix run failed; see {d / 'bench-run.out'} and {d / 'log.liggghts'}")
        cpu[d] = usage.ru_utime + usage.ru_stime
        (d / "bench-cpu.json").write_text(json.dumps({"cpu_s": cpu[d], "measured": time.time()}))
    return cpu


def _running(d: Path) -> bool:
    """Whether another bench process is running this directory now (its engine log still grows)."""
    log = d / "log.liggghts"
    return log.exists() and time.time() - log.stat().st_mtime < 120


def cpu_of(d: Path) -> tuple[float, str]:
    """CPU seconds of a finished run: measured by this bench, else the engine's wall time on one rank."""
    rec = d / "bench-cpu.json"
    if rec.exists():
        return float(json.loads(rec.read_text())["cpu_s"]), "os.wait4"
    curve = cost_curve(d)
    return float(curve[-1, 2]), "engine wall time, 1 rank (run outside the bench)"


def cost_curve(d: Path) -> np.ndarray:
    """(simulated time s, particles in the simulation, cumulative engine wall time s) per thermo line.

    Each engine process restarts its clock, and so does every ``run`` command within a
    process (a rising feed switches its insertion between runs); a process that resumes
    from step ``S`` is charged from the time the run had spent to reach ``S``, so work
    repeated after a kill is not counted twice.
    """
    dt = json.loads((d / "scene.json").read_text())["derived"]["dt"]
    rows: list[tuple[float, int, float]] = []
    offset, last_cpu = 0.0, 0.0
    for line in (d / "log.liggghts").read_text(errors="replace").splitlines():
        seg = _SEGMENT.match(line)
        if seg:
            start = int(seg.group(1)) * dt
            rows = [r for r in rows if r[0] <= start + 1e-12]
            offset = rows[-1][2] if rows else 0.0
            last_cpu = 0.0
            continue
        m = _THERMO.match(line)
        if m:
            t = int(m.group(1)) * dt
            cpu = float(m.group(4))
            if cpu < last_cpu:  # a new run command within the process: its clock starts again
                offset += last_cpu
            last_cpu = cpu
            if rows and t <= rows[-1][0]:  # the setup thermo line of a resumed process repeats its start
                continue
            rows.append((t, int(m.group(2)), offset + cpu))
    return np.array(rows, dtype=float)


def particle_steps(curve: np.ndarray, dt: float) -> float:
    """Particle-steps of a run: the particles in the simulation summed over its steps (trapezoid rule)."""
    t, n = curve[:, 0], curve[:, 1]
    return float(np.sum(0.5 * (n[1:] + n[:-1]) * np.diff(t)) / dt)


def _work_curve(curve: np.ndarray) -> np.ndarray:
    """The curve with its third column replaced by the particle-seconds done so far."""
    t, n = curve[:, 0], curve[:, 1]
    done = np.concatenate([[0.0], np.cumsum(0.5 * (n[1:] + n[:-1]) * np.diff(t))])
    return np.column_stack([t, n, done])


def projected(curve: np.ndarray, until: float, *, levels_off: bool) -> float:
    """Engine time to ``until`` s from the measured curve, extrapolating its cost rate."""
    t, cost = curve[:, 0], curve[:, 2]
    if until <= t[-1]:
        return float(np.interp(until, t, cost))
    rate_t = 0.5 * (t[1:] + t[:-1])
    rate = np.diff(cost) / np.maximum(np.diff(t), 1e-12)
    if levels_off:
        tail = rate_t >= 0.75 * t[-1]
        r = float(np.mean(rate[tail]))
        return float(cost[-1] + r * (until - t[-1]))
    tail = rate_t >= 0.5 * t[-1]
    slope, icpt = np.polyfit(rate_t[tail], rate[tail], 1)
    t_end = t[-1]
    return float(cost[-1] + icpt * (until - t_end) + 0.5 * slope * (until**2 - t_end**2))


def measure(d: Path) -> dict[str, float]:
    """Analyse a finished run (once) and return its figures."""
    if not (d / "metrics.json").exists():
        subprocess.run(granmix("analyse", str(d), "--serial"), check=True, stdout=subprocess.DEVNULL)
    m = json.loads((d / "metrics.json").read_text())
    r = json.loads((d / "run.json").read_text())
    layer = m.get("flowing_layer") or {}
    retired = sum(c.get("retired", 0) for c in r.get("control", []))
    return {"xbar_l": m["xbar_l"], "xbar_l_se": m["xbar_l_se"], "delta_m": layer.get("delta_m"),
            "surface_speed_m_s": layer.get("surface_speed_m_s"), "particles_end": r["particles"], "retired": retired,
            "inserted": r["inserted_particles"]}


def estimated_cpu_s(d: Path) -> float:
    """What granmix's cost model (``granmix.scenes.cost.estimate_cost``) expects the run to cost, CPU s on one rank."""
    from granmix.scenes.cost import estimate_cost

    return float(estimate_cost(json.loads((d / "scene.json").read_text())["scene"], 1).core_seconds)


def write_rows(path: Path, rows: list[dict[str, object]]) -> None:
    """Merge rows into the CSV (one row per R_d, R_rho, c_l, mode, duration)."""
    key = ("R_d", "R_rho", "c_l", "mode", "duration_s")
    old = []
    if path.exists():
        with path.open() as fh:
            old = list(csv.DictReader(fh))
    new_keys = {tuple(str(r[k]) for k in key) for r in rows}
    kept = [r for r in old if tuple(r[k] for k in key) not in new_keys]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".in_progress")
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in kept + rows:
            w.writerow(r)
    os.replace(tmp, path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--R-rho", type=float, nargs="+", default=[1.0, 3.0])
    ap.add_argument("--R-d", type=float, default=1.5)
    ap.add_argument("--c-l", type=float, default=0.1)
    ap.add_argument("--duration", type=float, default=16.0)
    ap.add_argument("--width", type=float, default=0.4)
    ap.add_argument("--scene", default="paper")
    ap.add_argument("--interval", type=float, default=1.0)
    ap.add_argument("--depth", type=float, default=6.0)
    ap.add_argument("--skin", type=float, default=3.0)
    ap.add_argument("--workdir", type=Path, default=Path("runs/cost"))
    ap.add_argument("--csv", type=Path, default=Path("docs/cost/retire.csv"))
    ap.add_argument("--curves", type=Path, default=Path("docs/cost/curves.csv"))
    ap.add_argument("--figure", type=Path, default=Path("docs/cost/cost-vs-time.png"),
                    help="the figure of cost and particles held against simulated time, from --curves")
    ap.add_argument("--project", type=float, default=40.0, help="duration to project the ratio to, s")
    ap.add_argument("--modes", nargs="+", choices=("plain", "retire"), default=["plain", "retire"],
                    help="which runs of each pair this process starts (split a study over cores: "
                         "one process per mode); a pair is reported once both runs are finished")
    args = ap.parse_args()
    tag = f"k{args.depth:g}-s{args.skin:g}-T{args.interval:g}"
    ratios = []
    for R_rho in args.R_rho:
        base = f"Rd{args.R_d:g}-Rrho{R_rho:g}-c{args.c_l:g}-W{args.width:g}-{args.duration:g}s"
        plain, retire = args.workdir / f"plain-{base}", args.workdir / f"retire-{tag}-{base}"
        render(plain, R_rho, args, retire=False)
        render(retire, R_rho, args, retire=True)
        run_side_by_side([d for mode, d in (("plain", plain), ("retire", retire)) if mode in args.modes])
        if not all((d / "run.json").exists() for d in (plain, retire)):
            print(f"R_rho = {R_rho:g}: the pair is not finished yet; reported once both runs are")
            continue
        rows, curves = [], []
        for mode, d in (("plain", plain), ("retire", retire)):
            cpu, source = cpu_of(d)
            fig = measure(d)
            rows.append({"R_d": args.R_d, "R_rho": R_rho, "c_l": args.c_l, "mode": mode, "duration_s": args.duration,
                         "cpu_s": round(cpu, 1), "cpu_source": source, **fig})
            curve = cost_curve(d)
            curves.append(curve)
            dt = json.loads((d / "scene.json").read_text())["derived"]["dt"]
            rows[-1].update(particle_steps=f"{particle_steps(curve, dt):.4g}", engine_s=round(float(curve[-1, 2]), 1),
                            cpu_s_estimate=round(estimated_cpu_s(d)))
            print(f"R_rho = {R_rho:g} {mode:6s}: {cpu:8.0f} CPU s ({source}); {fig['particles_end']} particles at the end"
                  f" ({fig['retired']} retired); xbar_l = {fig['xbar_l']:.4f} +- {fig['xbar_l_se']:.4f}; "
                  f"delta = {fig['delta_m']}, surface speed = {fig['surface_speed_m_s']}")
        write_rows(args.csv, rows)
        _write_curves(args.curves, R_rho, args.R_d, args.c_l, curves)
        at_end = rows[0]["cpu_s"] / rows[1]["cpu_s"]  # type: ignore[operator]
        work = float(rows[0]["particle_steps"]) / float(rows[1]["particle_steps"])  # type: ignore[arg-type]
        proj = projected(curves[0], args.project, levels_off=False) / projected(curves[1], args.project, levels_off=True)
        work_curves = [_work_curve(c) for c in curves]
        proj_work = (projected(work_curves[0], args.project, levels_off=False)
                     / projected(work_curves[1], args.project, levels_off=True))
        ratios.append((R_rho, at_end, proj, work, proj_work))
        z = abs(rows[0]["xbar_l"] - rows[1]["xbar_l"]) / np.hypot(rows[0]["xbar_l_se"], rows[1]["xbar_l_se"])  # type: ignore[operator]
        print(f"R_rho = {R_rho:g}: xbar_l plain - retire = {z:.2f} combined standard errors")
    if args.curves.exists():
        write_figure(args.curves, args.figure)
    for R_rho, at_end, proj, work, proj_work in ratios:
        print(f"ratio plain / retire at R_rho = {R_rho:g}: {at_end:.2f}x CPU and {work:.2f}x particle-steps at "
              f"{args.duration:g} s; projected to {args.project:g} s: {proj:.2f}x engine time, "
              f"{proj_work:.2f}x particle-steps")


def write_figure(curves_csv: Path, out: Path) -> None:
    """``out`` (PNG): engine time per simulated second and particles held against simulated time, every run."""
    import matplotlib

    matplotlib.use("Agg")
    from granmix.figures.style import colour, figure_style, legend_below, new_figure

    with curves_csv.open() as fh:
        rows = list(csv.DictReader(fh))
    fig, (a, b) = new_figure(1, 2, figsize=(10.0, 4.4))
    with figure_style():
        keys = sorted({(float(r["R_rho"]), r["mode"]) for r in rows})
        for k, (R_rho, mode) in enumerate(keys):
            part = [r for r in rows if float(r["R_rho"]) == R_rho and r["mode"] == mode]
            t = np.array([float(r["t_s"]) for r in part])
            cost = np.array([float(r["engine_s"]) for r in part])
            held = np.array([float(r["particles"]) for r in part])
            mid, rate = 0.5 * (t[1:] + t[:-1]), np.diff(cost) / np.maximum(np.diff(t), 1e-12)
            style = {"color": colour(k // 2), "linestyle": "-" if mode == "plain" else "--",
                     "label": f"$R_\\rho$ = {R_rho:g}, {mode}"}
            a.plot(mid, rate, **style)
            b.plot(t, held, **style)
        a.set_xlabel("simulated time $t$ (s)")
        a.set_ylabel("engine time per simulated second (s/s)")
        b.set_xlabel("simulated time $t$ (s)")
        b.set_ylabel("particles in the simulation")
        a.set_ylim(bottom=0)
        b.set_ylim(bottom=0)
        legend_below(a)
        fig.savefig(out)


def _write_curves(path: Path, R_rho: float, R_d: float, c_l: float, curves: list[np.ndarray]) -> None:
    old = []
    if path.exists():
        with path.open() as fh:
            old = [r for r in csv.DictReader(fh) if not (float(r["R_rho"]) == R_rho and float(r["R_d"]) == R_d)]
    tmp = path.with_name(path.name + ".in_progress")
    path.parent.mkdir(parents=True, exist_ok=True)
    with tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["R_d", "R_rho", "c_l", "mode", "t_s", "particles", "engine_s"])
        for r in old:
            w.writerow([r["R_d"], r["R_rho"], r["c_l"], r["mode"], r["t_s"], r["particles"], r["engine_s"]])
        for mode, curve in zip(("plain", "retire"), curves):
            step = max(1, len(curve) // 200)
            for t, n, c in curve[::step]:
                w.writerow([R_d, R_rho, c_l, mode, f"{t:.4g}", int(n), f"{c:.4g}"])
    os.replace(tmp, path)


if __name__ == "__main__":
    main()
