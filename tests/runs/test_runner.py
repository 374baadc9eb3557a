"""Real LIGGGHTS runs of heap scenes: heap formation, feed, resume and failure."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from granmix.core.errors import SimulationError
from granmix.runs.runner import LogMonitor, launcher_command, newest_complete_restart, run
from granmix.runs.rundir import load_run, render

pytestmark = pytest.mark.liggghts


def last_frame(rundir: Path) -> tuple[np.ndarray, list[str]]:
    """Columns and rows of the newest dump of a run directory (plain parsing, independent of granmix.measure.dumps)."""
    dumps = sorted((rundir / "post").glob("dump.*.liggghts"), key=lambda p: int(p.name.split(".")[1]))
    lines = dumps[-1].read_text().splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("ITEM: ATOMS"))
    columns = lines[header].split()[2:]
    data = np.array([[float(v) for v in line.split()] for line in lines[header + 1 :]])
    return data, columns


@pytest.mark.mpi
@pytest.mark.parametrize("ranks", [1, 2])
def test_tiny_heap_forms_without_losing_particles(tmp_path: Path, liggghts_exe: str, ranks: int) -> None:
    out = render("tiny", tmp_path / f"heap{ranks}")
    result = run(out, ranks=ranks, liggghts=liggghts_exe, progress=False)
    assert (out / "run.json").is_file()
    assert result["steps"] == load_run(out)[1]["steps_total"]
    data, cols = last_frame(out)
    c = {name: data[:, k] for k, name in enumerate(cols)}
    assert len(data) == result["inserted_particles"] == result["particles"] > 500
    assert len(np.unique(c["id"])) == len(data)
    width, gap = 0.06, 0.007
    assert c["x"].min() > 0 and c["x"].max() < width
    assert c["y"].min() > 0 and c["y"].max() < gap
    # A heap: resting particles at both ends, lying on the bottom or on each other.
    speed = np.hypot(c["vx"], c["vz"])
    resting = speed < 0.05
    assert resting[c["x"] < 0.1 * width].sum() > 20
    assert resting[c["x"] > 0.9 * width].sum() > 20
    bottom = (width - c["x"]) * np.tan(np.radians(28))
    assert np.all(c["z"] > bottom - 1e-4)


@pytest.mark.parametrize("R_rho", [1.0, 3.0])
def test_feed_matches_request(tmp_path: Path, liggghts_exe: str, R_rho: float) -> None:
    out = render("tiny", tmp_path / "feed", overrides={"species": {"R_rho": R_rho}, "feed": {"c_l": 0.5}, "run": {"duration": 1.0, "dump_interval": 0.5}})
    result = run(out, liggghts=liggghts_exe, progress=False)
    scene, derived = load_run(out)
    data, cols = last_frame(out)
    types = data[:, cols.index("type")].astype(int)
    volume = {int(t): np.pi / 6 * v["diameter"] ** 3 for t, v in derived["types"].items()}
    large = next(int(t) for t, v in derived["types"].items() if v["species"] == "large")
    v = np.array([volume[t] for t in types])
    c_l = v[types == large].sum() / v.sum()
    assert (types == large).sum() > 250
    assert c_l == pytest.approx(0.5, rel=0.03)
    # Every insertion event up to the last carries massrate * insert_every * dt.
    k, dt = derived["insert_every"], derived["dt"]
    events = (result["steps"] - 1) // k + 1
    requested_rate = scene["feed"]["packing_fraction"] * scene["feed"]["q"] * scene["geometry"]["gap"]
    assert v.sum() / (events * k * dt) == pytest.approx(requested_rate, rel=0.03)


def test_killed_run_resumes_to_the_same_end(tmp_path: Path, liggghts_exe: str) -> None:
    overrides = {"run": {"duration": 0.5, "restart_interval": 0.1}}
    reference = render("tiny", tmp_path / "whole", overrides=overrides)
    whole = run(reference, liggghts=liggghts_exe, progress=False)
    out = render("tiny", tmp_path / "killed", overrides=overrides)
    derived = load_run(out)[1]
    proc = subprocess.Popen(
        [sys.executable, "-m", "granmix.cli", "run", str(out), "--no-progress"],
        start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    target = 2 * derived["restart_every"] + derived["thermo_every"]
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        log = out / "log.liggghts"
        steps = [int(m.group(1)) for m in re.finditer(r"^\s*(\d+)\s+\d+\s+\S+\s+\S+\s*$", log.read_text(), re.M)] if log.exists() else []
        if steps and max(steps) >= target:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / "run.json").exists(), "a killed run must not look finished"
    restart = newest_complete_restart(out)
    assert restart is not None and 0 < restart[0] < derived["steps_total"]
    resumed = run(out, liggghts=liggghts_exe, progress=False)
    assert resumed["steps"] == whole["steps"]
    assert len(resumed["segments"]) == 2 and resumed["segments"][1]["start_step"] == restart[0]
    per_event = derived["feed_mass_rate"] * derived["insert_every"] * derived["dt"]
    assert abs(resumed["inserted_mass_kg"] - whole["inserted_mass_kg"]) <= per_event * 1.01
    data, cols = last_frame(out)
    ids = data[:, cols.index("id")]
    assert len(np.unique(ids)) == len(ids) == resumed["particles"] == resumed["inserted_particles"]
    assert abs(resumed["particles"] - whole["particles"]) <= per_event / min(derived["masses"]) + 1
    assert "read_restart" in (out / "in.resume.liggghts").read_text()


def test_missing_wall_fails_with_log_tail(tmp_path: Path, liggghts_exe: str) -> None:
    out = render("tiny", tmp_path / "leaky", overrides={"run": {"duration": 0.4}})
    script = out / "in.liggghts"
    script.write_text("\n".join(line for line in script.read_text().splitlines() if not line.startswith("fix             wall_end")) + "\n")
    with pytest.raises(SimulationError) as info:
        run(out, liggghts=liggghts_exe, progress=False)
    message = str(info.value)
    assert "Lost atoms" in message
    assert "last lines of the LIGGGHTS log" in message and "Step" in info.value.log_tail or "ERROR" in info.value.log_tail
    assert not (out / "run.json").exists()


def test_blocked_feed_fails(tmp_path: Path, liggghts_exe: str) -> None:
    out = render("tiny", tmp_path / "blocked", overrides={"run": {"duration": 0.2}})
    script = out / "in.liggghts"
    # Squeeze the feed region to a slit just taller than a large particle: one event cannot fit.
    text = re.sub(r"^(region\s+feedreg block \S+ \S+ \S+ \S+ (\S+)) \S+", lambda m: f"{m.group(1)} {float(m.group(2)) + 3.4e-3:.6g}", script.read_text(), flags=re.M)
    script.write_text(text)
    with pytest.raises(SimulationError, match="fewer particles than requested|feed fell short"):
        run(out, liggghts=liggghts_exe, progress=False)
    assert not (out / "run.json").exists()


def test_non_finite_thermo_is_a_failure() -> None:
    seg = LogMonitor(100)
    seg.feed("      40      120      nan      0.5\n")
    assert seg.failure is not None and "not finite" in seg.failure
    seg = LogMonitor(100)
    seg.feed("      40      120      1.5e-3      0.5\n")
    assert seg.failure is None and seg.step == 40 and seg.atoms == 120


def test_launcher_command() -> None:
    assert launcher_command(1, None, "liggghts", "in.x")[0] == "liggghts"
    assert launcher_command(2, "srun --mpi=pmix", "liggghts", "in.x")[:4] == ["srun", "--mpi=pmix", "-n", "2"]


def test_finished_run_is_not_rerun(tmp_path: Path, liggghts_exe: str) -> None:
    out = render("tiny", tmp_path / "once", overrides={"run": {"duration": 0.1, "dump_interval": 0.05}})
    first = run(out, liggghts=liggghts_exe, progress=False)
    log_size = (out / "log.liggghts").stat().st_size
    again = run(out, liggghts=liggghts_exe, progress=False)
    assert again == json.loads((out / "run.json").read_text()) == first
    assert (out / "log.liggghts").stat().st_size == log_size


def test_compressed_dumps_after_the_run(tmp_path: Path, liggghts_exe: str) -> None:
    import gzip

    out = render("tiny", tmp_path / "gz", overrides={"run": {"duration": 0.1, "dump_interval": 0.05}, "outputs": {"compress_dumps": True}})
    run(out, liggghts=liggghts_exe, progress=False)
    names = sorted(p.name for p in (out / "post").iterdir())
    assert names and all(n.endswith(".liggghts.gz") for n in names)
    with gzip.open(out / "post" / names[-1], "rt") as fh:
        assert fh.readline().startswith("ITEM: TIMESTEP")


@pytest.mark.liggghts
def test_a_run_in_segments_feeds_what_one_piece_feeds(tmp_path: Path) -> None:
    """Across a restart LIGGGHTS continues the feed's random sequence (the insertion state
    is in the restart file): the species of every particle fed, in id order, is that of
    the uninterrupted run, so a resumed run does not repeat its first segment's feed."""
    from granmix.measure.dumps import dump_files, read_frames
    from granmix.runs.segments import every_steps

    whole = render("tiny", tmp_path / "whole", {"run": {"duration": 0.5}})
    parts = render("tiny", tmp_path / "parts", {"run": {"duration": 0.5}})
    run(whole, progress=False)
    record = run(parts, progress=False, controller=every_steps(8000))
    assert len(record["segments"]) == 3
    last = [next(iter(read_frames(dump_files(d)[-1:]))) for d in (whole, parts)]
    types = [dict(zip(f["id"].astype(int).tolist(), f["type"].astype(int).tolist())) for f in last]
    assert types[0] == types[1] and len(types[0]) == record["inserted_particles"]
    assert record["inserted_particles"] == run(whole, progress=False)["inserted_particles"]


@pytest.mark.liggghts
def test_the_feed_rises_with_the_heap_and_keeps_its_rate(tmp_path: Path) -> None:
    """The engine inserts each stage's particles in that stage's region (the highest
    particle of every dump lies in the stage it was taken in, and rises from stage to
    stage), and switching the insertion fix between stages neither loses nor repeats
    an insertion: every stage inserts on the cadence of one uninterrupted feed."""
    from granmix.measure.dumps import dump_files, read_frames

    out = render("tiny", tmp_path / "rise", {"run": {"duration": 0.4}})
    derived = json.loads((out / "scene.json").read_text())["derived"]
    stages = derived["feed_stages"]
    assert len(stages) > 3
    record = run(out, progress=False)
    tops = []
    for frame in read_frames(dump_files(out)):
        if frame.timestep == 0:
            continue
        stage = max((s for s in stages if s["start_step"] < frame.timestep), key=lambda s: s["start_step"])
        top = float(frame["z"].max())
        assert stage["z_lo"] - (stage["z_hi"] - stage["z_lo"]) < top <= stage["z_hi"] + 1e-9
        tops.append(top)
    assert tops == sorted(tops) and len(tops) >= 3
    steps = [int(m.group(1)) for m in re.finditer(r"inserted \d+ particle templates \(mass \S+\) at step (\d+)",
                                                   (out / "log.liggghts").read_text())]
    every = derived["insert_every"]
    assert steps == list(range(1, derived["steps_total"], every))
    assert record["inserted_particles"] == record["particles"]
