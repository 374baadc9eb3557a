"""Engine benchmark: the generated demo script against a hand-written one, same run.

    python bench/engine.py [--duration S] [--ranks 1 2] [--tune]

Runs the ``demo`` scene rendered by granmix and ``bench/plain_demo.liggghts`` (the
same physics written by hand) one after the other on each rank count, and prints
particle-steps per second per rank, the generated/plain ratio, the two-rank parallel
efficiency and LIGGGHTS' Pair/Neigh/Comm/Other split. ``--tune`` also runs variants
of the generated script (neighbour skin, processor grid) so the chosen settings can
be compared against their alternatives in the same run.

Machines are noisy: compare the columns of one run, not absolute times across runs.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from granmix.runs.runner import LogMonitor, _mpi_env, launcher_command
from granmix.runs.rundir import load_run, render

HERE = Path(__file__).resolve().parent


def particle_steps(thermo: list[tuple[int, int]]) -> float:
    """Sum of particles over steps, from (step, atoms) thermo samples (trapezoid rule)."""
    total = 0.0
    for (s0, a0), (s1, a1) in zip(thermo, thermo[1:]):
        total += 0.5 * (a0 + a1) * (s1 - s0)
    return total


def run_script(workdir: Path, script: str, ranks: int, nsteps: int) -> dict[str, float]:
    """Run one LIGGGHTS input; return loop time (s), particle-steps and the split (s)."""
    cmd = launcher_command(ranks, "mpirun" if ranks > 1 else None, "liggghts", script)
    cmd += ["-var", "nsteps", str(nsteps)]
    for old in (workdir / "post").glob("*"):
        old.unlink()
    proc = subprocess.run(cmd, cwd=workdir, capture_output=True, text=True, env=_mpi_env(), check=False)
    mon = LogMonitor(nsteps)
    for line in proc.stdout.splitlines():
        mon.feed(line + "\n")
    if proc.returncode != 0 or mon.failure or not mon.loop:
        raise RuntimeError(f"{script} on {ranks} rank(s) failed: {mon.failure}\n" + "\n".join(list(mon.tail)[-15:]))
    return {"loop": mon.loop["loop_time_s"], "ps": particle_steps(mon.thermo), "atoms": mon.atoms, **{k: v for k, v in mon.split.items()}}


def variant(text: str, *, skin: float | None = None, processors: str | None = None) -> str:
    """The generated script with a different neighbour skin (m) or processor grid."""
    if skin is not None:
        text = re.sub(r"^neighbor\s+\S+ bin", f"neighbor        {skin:g} bin", text, flags=re.M)
    if processors is not None:
        text = re.sub(r"^processors\s+.*$", f"processors      {processors}", text, flags=re.M)
    return text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None, help="simulated time, s (default: the demo scene's)")
    parser.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--tune", action="store_true", help="also run skin and processor-grid variants")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="granmix-bench-") as tmp:
        overrides = {"run": {"duration": args.duration}} if args.duration else None
        work = render("demo", Path(tmp) / "gen", overrides=overrides)
        derived = load_run(work)[1]
        nsteps = derived["steps_total"]
        generated = (work / "in.liggghts").read_text()
        generated = re.sub(r"^run\s+\d+ upto", "run             ${nsteps}", generated, flags=re.M)
        generated = re.sub(r"^restart .*$", "", generated, flags=re.M)  # the plain script writes none either
        scripts = {"generated": generated, "plain": (HERE / "plain_demo.liggghts").read_text()}
        if args.tune:
            d_s = derived["d_min"]
            for factor in (0.25, 1.0):
                scripts[f"skin {factor:g} d_s"] = variant(generated, skin=factor * d_s)
            for grid in ("* 1 1", "1 1 *"):
                scripts[f"processors {grid}"] = variant(generated, processors=grid)
        for name, text in scripts.items():
            (work / f"in.{re.sub(r'[^A-Za-z0-9]+', '_', name)}").write_text(text)
        print(f"demo scene, {nsteps} steps of {derived['dt']:.3g} s ({nsteps * derived['dt']:.2f} s simulated)")
        print(f"{'script':<22}{'ranks':>6}{'loop s':>9}{'particles':>10}{'Mps/s/rank':>12}{'Pair':>8}{'Neigh':>8}{'Comm':>8}{'Other':>8}")
        results: dict[tuple[str, int], dict[str, float]] = {}
        for ranks in args.ranks:
            for name in scripts:
                if ranks == 1 and name.startswith("processors"):
                    continue
                r = run_script(work, f"in.{re.sub(r'[^A-Za-z0-9]+', '_', name)}", ranks, nsteps)
                results[(name, ranks)] = r
                rate = r["ps"] / r["loop"] / ranks / 1e6
                print(f"{name:<22}{ranks:>6}{r['loop']:>9.1f}{r['atoms']:>10.0f}{rate:>12.2f}"
                      f"{r.get('Pair', 0):>8.1f}{r.get('Neigh', 0):>8.1f}{r.get('Comm', 0):>8.1f}{r.get('Other', 0):>8.1f}")
        print()
        for ranks in args.ranks:
            g, p = results[("generated", ranks)], results[("plain", ranks)]
            print(f"{ranks} rank(s): generated/plain speed ratio {p['loop'] / g['loop']:.2f} (>= 1 means the generated script is at least as fast)")
        if 1 in args.ranks and 2 in args.ranks:
            for name in ("generated", "plain"):
                eff = results[(name, 1)]["loop"] / (2 * results[(name, 2)]["loop"])
                print(f"two-rank parallel efficiency, {name}: {eff:.0%}")
        shutil.rmtree(work / "post", ignore_errors=True)


if __name__ == "__main__":
    main()
