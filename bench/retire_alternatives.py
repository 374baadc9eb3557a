"""Retiring the buried deposit against freezing it: what each costs the engine, from one state.

    python bench/retire_alternatives.py RUN_DIR [--step S] [--steps 4000] [--depth 4] [--skin 2]
                                        [--workdir /tmp/granmix-alternatives]

From a restart of a finished plain heap run (``--step``, default its last restart), the
buried deposit is found as ``run.retire`` finds it (``granmix.measure.control.buried``:
deposited, more than ``--skin`` / ``--depth`` large diameters below the flowing layer's
bottom) and the engine runs ``--steps`` steps three ways, one after the other on one core:

- ``plain``: nothing changed;
- ``freeze``: every buried particle (deeper than the skin) held with ``fix freeze`` and the
  pairs between two of them left out of the neighbour lists (``neigh_modify exclude group``),
  so the engine neither integrates them nor computes their mutual contacts;
- ``retire``: what ``run.retire`` does (those deeper than ``--depth`` deleted, the skin
  between held with ``fix freeze``).

Printed: the particles in the simulation and the engine's seconds per 1,000 steps of
each, and last the two ratios against ``plain``.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np

_THERMO = re.compile(r"^\s*(\d+)\s+(\d+)\s+(\S+)\s+(\S+)\s*$")


def _buried(run: Path, step: int, depth: float, skin: float) -> tuple[np.ndarray, np.ndarray]:
    """Ids to retire and to hold at ``step`` (depths in large diameters)."""
    from granmix.core.constants import GRAVITY
    from granmix.measure.control import BINS, buried
    from granmix.measure.deposit import THRESHOLD_FACTOR
    from granmix.measure.dumps import dump_files
    from granmix.measure.heap_input import FramePlan, load_scene, track_frames
    from granmix.measure.parallel import Communicator
    from granmix.measure.surface import bin_edges

    scene = load_scene(run)
    files = [f for f in dump_files(run) if int(f.name.split(".")[1]) <= step]
    plan = FramePlan.build(scene, bin_edges(scene.heap_length, BINS), THRESHOLD_FACTOR * (GRAVITY * scene.d_small) ** 0.5)
    tracks = track_frames(run, files, plan, scene.dt, Communicator(None))
    assert tracks is not None and int(tracks.steps[-1]) == step, f"{run}: no dump at step {step}"
    retire, hold = buried(tracks, plan, depth=depth * scene.d_large, skin=skin * scene.d_large)
    return tracks.final.ids[retire], tracks.final.ids[hold]


def _variant_dir(run: Path, work: Path, name: str, step: int) -> Path:
    """A scratch copy of the run directory that resumes from ``step`` and writes nothing back."""
    d = work / name
    if d.exists():
        shutil.rmtree(d)
    (d / "restart").mkdir(parents=True)
    (d / "post").mkdir()
    (d / "restart" / f"restart.{step}.bin").symlink_to((run / "restart" / f"restart.{step}.bin").resolve())
    (d / "meshes").symlink_to((run / "meshes").resolve())
    return d


def _run(d: Path, run: Path, step: int, steps: int, commands: list[str], liggghts: str) -> tuple[int, float]:
    """Run one variant; (particles after the setup, engine seconds per 1,000 steps)."""
    from granmix.runs.rundir import load_run
    from granmix.scenes.engine import render_input

    scene, derived = load_run(run)
    (d / "commands.liggghts").write_text("\n".join(commands) + "\n")
    text = render_input(scene, derived, resume_from=f"restart/restart.{step}.bin",
                        segment={"end_step": step + steps, "include": "commands.liggghts"}, start_step=step)
    (d / "in.liggghts").write_text(text)
    # not `-screen none`: LIGGGHTS 3.8 then writes a restarted region's seed to a null screen and crashes
    with (d / "screen.out").open("w") as screen:
        subprocess.run([liggghts, "-in", "in.liggghts", "-log", "log.liggghts"], cwd=d, check=True, stdout=screen)
    rows = [(int(st), int(n), float(c)) for st, n, _, c in
            (m.groups() for m in map(_THERMO.match, (d / "log.liggghts").read_text().splitlines()) if m)]
    start = max(k for k, r in enumerate(rows) if r[0] == step)  # the setup line of the timed run
    spent, last = 0.0, rows[start][2]
    for _, _, cpu in rows[start + 1:]:
        spent += cpu - last if cpu >= last else cpu  # a feed stage's run command restarts the clock
        last = cpu
    return rows[start][1], spent / (rows[-1][0] - step) * 1000.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--step", type=int, default=None)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--depth", type=float, default=4.0)
    ap.add_argument("--skin", type=float, default=2.0)
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/granmix-alternatives"))
    ap.add_argument("--liggghts", default="liggghts")
    args = ap.parse_args()
    from granmix.measure.control import group_commands

    run = args.run_dir
    steps_avail = sorted(int(p.name.split(".")[1]) for p in (run / "restart").glob("restart.*.bin"))
    step = args.step if args.step is not None else steps_avail[-1]
    if step not in steps_avail:
        raise SystemExit(f"{run}: no restart/restart.{step}.bin; restarts at steps {steps_avail}")
    retire_ids, hold_ids = _buried(run, step, args.depth, args.skin)
    frozen = np.concatenate([retire_ids, hold_ids])
    variants = {
        "plain": [],
        "freeze": group_commands("frozen", frozen) + [
            "set             group frozen vx 0.0 vy 0.0 vz 0.0 omegax 0.0 omegay 0.0 omegaz 0.0",
            "fix             hold frozen freeze", "neigh_modify    exclude group frozen frozen"],
        "retire": group_commands("retired", retire_ids) + [
            "delete_atoms    group retired compress no", "group           retired delete"]
        + group_commands("held", hold_ids) + [
            "set             group held vx 0.0 vy 0.0 vz 0.0 omegax 0.0 omegay 0.0 omegaz 0.0",
            "fix             hold held freeze"],
    }
    out = {}
    for name, commands in variants.items():
        d = _variant_dir(run, args.workdir, name, step)
        out[name] = _run(d, run, step, args.steps, commands, args.liggghts)
        print(f"{name:7s}: {out[name][0]} particles in the simulation, {out[name][1]:.3f} engine s per 1,000 steps")
    print(json.dumps({"step": step, "retired": int(retire_ids.size), "held": int(hold_ids.size),
                      **{k: {"particles": v[0], "s_per_1000_steps": round(v[1], 4)} for k, v in out.items()}}))
    base = out["plain"][1]
    print(f"ratio plain / freeze: {base / out['freeze'][1]:.2f}x; plain / retire: {base / out['retire'][1]:.2f}x "
          f"({retire_ids.size} retired, {hold_ids.size} held of {out['plain'][0]} particles, {args.steps} steps "
          f"from step {step})")


if __name__ == "__main__":
    main()
