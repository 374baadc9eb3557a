"""How well the workflow keeps the cores busy on a grid of small cases.

Runs a generated grid of N cases through ``snakemake --cores C`` (the grid table
``results/bench/summary.csv`` as target, so every case is rendered, run and analysed)
in a fresh temporary directory, and compares its wall time with ideal scheduling: the
sum of the cases' own run times (LIGGGHTS run from run.json plus analysis from
metrics.json) divided by the cores. A ratio of 1 means no time was lost to scheduling,
rendering, start-up of the command line or Snakemake itself; the goal is at most 1.1.

    .venv/bin/python bench/grid.py                 # 6 demo cases, 1 s of filling, 2 cores
    .venv/bin/python bench/grid.py --n 8 --scene tiny --duration 2

The run times are those measured inside the workflow, with the cases running side by
side, so contention for memory bandwidth between simultaneous runs is not counted
against the workflow. Other load on the machine makes every number larger; the printed
load average says how quiet the machine was.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
SNAKEMAKE = Path(sys.executable).with_name("snakemake")


def grid_config(n: int, scene: str, duration: float, ranks: int) -> dict:
    """A grid of n cases of one scene, differing in the density ratio only."""
    values = [round(1.0 + 2.0 * k / max(1, n - 1), 4) for k in range(n)]
    return {
        "grid": "bench",
        "description": "benchmark grid (bench/grid.py)",
        "scene": scene,
        "ranks": ranks,
        # Open MPI binds each launch's ranks to the first cores; side-by-side launches
        # would share one core without --bind-to none.
        "mpi": "mpiexec --bind-to none",
        "overrides": {"run": {"duration": duration, "restart_interval": duration / 2}},
        "series": [{"name": "bench", "overrides": {"feed": {"c_l": 0.1}}, "product": {"species.R_rho": values}}],
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=6, help="number of cases (default 6)")
    p.add_argument("--scene", default="demo", help="scene preset or YAML (default demo)")
    p.add_argument("--duration", type=float, default=1.0, help="simulated time per case, s (default 1)")
    p.add_argument("--cores", type=int, default=2, help="cores given to snakemake (default 2)")
    p.add_argument("--ranks", type=int, default=1, help="MPI ranks per case (default 1)")
    p.add_argument("--keep", action="store_true", help="keep the working directory and print it")
    args = p.parse_args(argv)

    work = Path(tempfile.mkdtemp(prefix="granmix-bench-grid-"))
    config = work / "bench.yaml"
    config.write_text(yaml.safe_dump(grid_config(args.n, args.scene, args.duration, args.ranks), sort_keys=False))
    env = dict(os.environ)
    if os.geteuid() == 0:
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    cmd = [str(SNAKEMAKE), "--snakefile", str(REPO / "Snakefile"), "--configfile", str(config),
           "--directory", str(work), "--cores", str(args.cores), "results/bench/summary.csv"]
    load_before = os.getloadavg()[0]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, check=False)
    wall = time.monotonic() - t0
    load_after = os.getloadavg()[0]
    if proc.returncode != 0:
        print(proc.stdout[-6000:], file=sys.stderr)
        print(f"bench/grid.py: snakemake failed (exit {proc.returncode}); working directory {work}", file=sys.stderr)
        return 1
    runs, analyses = [], []
    for d in sorted((work / "results" / "bench" / "cases").iterdir()):
        runs.append(float(json.loads((d / "run.json").read_text())["wall_time_s"]))
        analyses.append(float(json.loads((d / "metrics.json").read_text())["analysis_wall_time_s"]))
    busy = sum(runs) + sum(analyses)
    ideal = busy / args.cores
    ratio = wall / ideal
    print(f"grid of {len(runs)} {args.scene} cases, {args.duration:g} s simulated each, {args.ranks} rank(s), "
          f"snakemake --cores {args.cores}")
    print(f"  LIGGGHTS runs: {sum(runs):.1f} s in total (each {min(runs):.1f} to {max(runs):.1f} s); "
          f"analyses {sum(analyses):.1f} s")
    print(f"  ideal schedule (sum / cores): {ideal:.1f} s; workflow wall time: {wall:.1f} s")
    print(f"  ratio wall / ideal = {ratio:.3f} (goal <= 1.1); load average {load_before:.2f} before, {load_after:.2f} after")
    if args.keep:
        print(f"  working directory: {work}")
    else:
        import shutil

        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
