"""Benchmark of the dump reader, and of ``granmix analyse`` on 1 and 2 ranks.

Writes a synthetic multi-frame dump in the templates' format (``id type x y z vx vz``,
``%g`` values with a trailing space, as LIGGGHTS writes them), then times on the same
file:

- ``numpy.loadtxt`` (per frame: seek to the frame, skip its 9 header lines, read its rows),
- ``pandas.read_csv`` with default options except those needed to read the file at
  all (``sep=r"\\s+"``, ``header=None``, ``skiprows=9``, ``nrows=N``), per frame the same way,
- granmix's reader, all columns and the six columns the analysis reads.

Each reader runs in its own subprocess so that its peak memory (``VmHWM``, the peak
resident set, minus the resident set after imports) is its own.  Each is timed twice,
alternating, and the run with less CPU time is kept; MB/s and ratios are computed from
CPU time, which a shared machine disturbs far less than wall time (printed beside it).  Prints MB/s, the ratios to loadtxt
and to pandas, and peak memory in frames' worth.  Then times the analysis
(``granmix.measure.deposit.analyse_run``, as ``granmix analyse`` runs it) on a multi-frame
dump serially and under ``mpirun -n 2``: wall time of the analysis on each rank and
each rank's CPU time, so that the split of the work shows even on a busy machine.

Usage::

    python bench/dumps.py [--rows 1000000] [--frames 3] [--analyse-rows 250000]
                          [--analyse-frames 8] [--no-mpi]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HEADER = ("ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS ff ff ff\n"
          "0 0.4\n0 0.015\n0 0.25\nITEM: ATOMS {names} \n")


def frame_body(n: int, seed: int, radius: bool = False, slow_fraction: float = 0.8) -> str:
    """n rows of a heap-like frame in LIGGGHTS' ``%g`` layout."""
    rng = np.random.default_rng(seed)
    ids = rng.permutation(n) + 1
    types = rng.integers(1, 3, n)
    x = rng.uniform(0, 0.4, n)
    y = rng.uniform(0.001, 0.014, n)
    z = rng.uniform(0, 0.2, n) + 0.1 * (1 - x / 0.4)
    slow = rng.random(n) < slow_fraction
    vx = np.where(slow, rng.normal(0, 1e-4, n), rng.normal(0.2, 0.1, n))
    vz = np.where(slow, rng.normal(0, 1e-4, n), rng.normal(-0.1, 0.05, n))
    if radius:
        r = np.where(types == 2, 0.0015, 0.001)
        return "".join(f"{a} {b} {c:g} {d:g} {e:g} {f:g} {g:g} {h:g} \n"
                       for a, b, c, d, e, f, g, h in zip(ids, types, x, y, z, vx, vz, r))
    return "".join(f"{a} {b} {c:g} {d:g} {e:g} {f:g} {g:g} \n"
                   for a, b, c, d, e, f, g in zip(ids, types, x, y, z, vx, vz))


def write_dump(path: Path, n: int, frames: int, radius: bool = False, distinct: bool = False) -> list[int]:
    """Write the dump; return the byte offset of each frame."""
    names = "id type x y z vx vz" + (" radius" if radius else "")
    offsets = []
    body = frame_body(n, 0, radius)
    with open(path, "w") as fh:
        for k in range(frames):
            offsets.append(fh.tell())
            if distinct and k:
                body = frame_body(n, k, radius, slow_fraction=min(0.95, 0.5 + 0.05 * k))
            fh.write(HEADER.format(step=1000 * k, n=n, names=names))
            fh.write(body)
    return offsets


CHILD = r"""
import json, sys, time
import numpy as np, pandas as pd
from granmix.measure.dumps import read_frames

def status_kb(key):
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1])

path, which, n, offsets = sys.argv[1], sys.argv[2], int(sys.argv[3]), json.loads(sys.argv[4])
# warm-up: both parsers load further code on first use; keep it out of the peak
import io
np.loadtxt(io.StringIO("1 2\n"))
pd.read_csv(io.BytesIO(b"1 2\n"), sep=" ", header=None)
pd.read_csv(io.BytesIO(b"1 2\n"), sep=r"\s+", header=None)
base = status_kb("VmRSS")
t0, c0 = time.perf_counter(), time.process_time()
rows = 0
if which == "loadtxt":
    with open(path) as fh:
        for off in offsets:
            fh.seek(off)
            a = np.loadtxt(fh, skiprows=9, max_rows=n)
            rows += a.shape[0]
            del a
elif which == "pandas":
    with open(path, "rb") as fh:
        for off in offsets:
            fh.seek(off)
            d = pd.read_csv(fh, sep=r"\s+", header=None, skiprows=9, nrows=n)
            rows += d.shape[0]
            del d
elif which == "granmix":
    for f in read_frames(path):
        rows += len(f)
elif which == "granmix-analysis-columns":
    for f in read_frames(path, columns=["id", "type", "x", "z", "vx", "vz"]):
        rows += len(f)
seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
# VmHWM: this process's own peak resident set (ru_maxrss would carry the parent's over exec)
peak = status_kb("VmHWM")
print(json.dumps({"seconds": seconds, "cpu": cpu, "rows": rows, "peak_kb": peak - base}))
"""


def time_reader(path: Path, which: str, n: int, offsets: list[int]) -> dict:
    proc = subprocess.run([sys.executable, "-c", CHILD, str(path), which, str(n), json.dumps(offsets)],
                          capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def mpirun_prefix(n: int) -> list[str] | None:
    mpirun = shutil.which("mpirun")
    if mpirun is None:
        return None
    cmd = [mpirun, "-n", str(n)]
    if os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    return cmd + ["--oversubscribe"]


def bench_analyse(tmp: Path, rows: int, frames: int, use_mpi: bool) -> None:
    run = tmp / "run"
    (run / "post").mkdir(parents=True)
    derived = {
        "types": {"1": {"species": "small", "diameter": 0.002, "density": 1000.0},
                  "2": {"species": "large", "diameter": 0.003, "density": 1000.0}},
        "dt": 1e-4, "heap_length": 0.4, "feed_mass_fraction_large": 0.5,
    }
    (run / "scene.json").write_text(json.dumps({"derived": derived}))
    (run / "run.json").write_text(json.dumps({"wall_time_s": 0.0}))
    t = time.perf_counter()
    write_dump(run / "post" / "dump.0.liggghts", rows, frames, radius=True, distinct=True)
    size = (run / "post" / "dump.0.liggghts").stat().st_size
    print(f"\ngranmix analyse on one multi-frame dump: {frames} frames x {rows} rows, "
          f"{size / 1e6:.0f} MB (written in {time.perf_counter() - t:.1f} s)")
    results = {}
    for ranks in (1, 2):
        if ranks == 2:
            prefix = mpirun_prefix(2) if use_mpi else None
            if prefix is None:
                print("  2 ranks: skipped (no mpirun or --no-mpi)")
                break
        else:
            prefix = []
        best: dict | None = None
        for _ in range(2):
            t = time.perf_counter()
            proc = subprocess.run(prefix + [sys.executable, "-c", DRIVER, str(run)], check=True,
                                  capture_output=True, text=True)
            whole = time.perf_counter() - t
            per_rank = json.loads(proc.stdout.strip().splitlines()[-1])
            wall = max(r["wall_s"] for r in per_rank)
            if best is None or wall < best["wall"]:
                best = {"wall": wall, "whole": whole, "per_rank": per_rank}
        assert best is not None
        results[ranks] = best
        cpu = ", ".join(f"rank {r['rank']} {r['cpu_s']:.2f} s" for r in best["per_rank"])
        print(f"  {ranks} rank(s): analysis {best['wall']:6.2f} s wall (best of 2; whole process "
              f"{best['whole']:.2f} s with imports and MPI start-up), CPU {cpu}; "
              f"xbar_l = {best['per_rank'][0]['xbar_l']:.6f}")
    if 2 in results:
        same = results[1]["per_rank"][0]["metrics"] == results[2]["per_rank"][0]["metrics"]
        cpu1 = results[1]["per_rank"][0]["cpu_s"]
        cpu2 = max(r["cpu_s"] for r in results[2]["per_rank"])
        print(f"  speed-up on 2 ranks: {results[1]['wall'] / results[2]['wall']:.2f}x in wall time, "
              f"{cpu1 / cpu2:.2f}x in the busiest rank's CPU time; metrics identical to serial: {same}")
    print(f"  load average during the benchmark: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores "
          f"(wall-time figures are only meaningful on an otherwise idle machine)")


DRIVER = r"""
import json, sys, time
import pandas  # imported before the clock starts, as MPI start-up is
from granmix.measure.deposit import analyse_run
from granmix.measure.parallel import world
comm = world()
comm.bcast(None)
t0, c0 = time.perf_counter(), time.process_time()
res = analyse_run(sys.argv[1], comm=comm)
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
mine = {"rank": comm.rank, "wall_s": wall, "cpu_s": cpu}
if res is not None:
    m = dict(res.metrics)
    for k in ("analysis_wall_time_s", "analysis_ranks"):
        m.pop(k)
    mine["xbar_l"] = m["xbar_l"]
    mine["metrics"] = json.dumps(m, sort_keys=True, default=str)
every = comm.gather(mine)
if comm.is_root:
    print(json.dumps(every))
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=1_000_000, help="particle rows per frame (default 1e6)")
    ap.add_argument("--frames", type=int, default=3, help="frames in the file (default 3)")
    ap.add_argument("--analyse-rows", type=int, default=250_000)
    ap.add_argument("--analyse-frames", type=int, default=8)
    ap.add_argument("--no-mpi", action="store_true")
    ap.add_argument("--keep", action="store_true", help="keep the temporary directory")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="granmix-bench-"))
    try:
        path = tmp / "dump.0.liggghts"
        t = time.perf_counter()
        offsets = write_dump(path, args.rows, args.frames)
        size = path.stat().st_size
        n = args.rows
        frame_text = size / args.frames
        frame_array = n * 7 * 8
        print(f"dump: {args.frames} frames x {n} rows (id type x y z vx vz, %g), {size / 1e6:.1f} MB "
              f"(written in {time.perf_counter() - t:.1f} s); one frame = {frame_text / 1e6:.1f} MB of text, "
              f"{frame_array / 1e6:.1f} MB as float64")
        res: dict[str, dict] = {}
        for _ in range(2):
            for which in ("loadtxt", "pandas", "granmix", "granmix-analysis-columns"):
                r = time_reader(path, which, n, offsets)
                assert r["rows"] == n * args.frames, r
                if which not in res or r["cpu"] < res[which]["cpu"]:
                    res[which] = r
        print("MB/s and ratios from CPU time (robust on a shared machine); wall time beside it")
        print(f"{'reader':28s} {'CPU s':>7s} {'wall s':>7s} {'MB/s':>7s} {'x loadtxt':>10s} {'x pandas':>9s} "
              f"{'peak MB':>8s} {'peak/frame(text)':>17s} {'peak/frame(array)':>18s}")
        for which, r in res.items():
            mbps = size / r["cpu"] / 1e6
            peak = r["peak_kb"] * 1024
            print(f"{which:28s} {r['cpu']:7.2f} {r['seconds']:7.2f} {mbps:7.1f} "
                  f"{res['loadtxt']['cpu'] / r['cpu']:10.2f} {res['pandas']['cpu'] / r['cpu']:9.2f} "
                  f"{peak / 1e6:8.1f} {peak / frame_text:17.2f} {peak / frame_array:18.2f}")
        bench_analyse(tmp, args.analyse_rows, args.analyse_frames, not args.no_mpi)
    finally:
        if args.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
