"""``granmix analyse`` under ``mpirun -n 2`` gives exactly the serial result."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

from tests.synthetic import rising_heap_run

pytestmark = pytest.mark.mpi

#: Fields that legitimately differ between a serial and a parallel analysis.
VOLATILE = ("analysis_wall_time_s", "analysis_ranks")


def mpirun_command(n: int) -> list[str]:
    mpirun = shutil.which("mpirun") or shutil.which("mpiexec")
    if mpirun is None:
        pytest.fail("mpirun is not on PATH; install openmpi-bin (make setup does)")
    cmd = [mpirun, "-n", str(n)]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd += ["--allow-run-as-root"]
    return cmd + ["--oversubscribe"]


def analyse(run_dir, ranks: int, *extra: str) -> tuple[dict, str, str]:
    base = [sys.executable, "-m", "granmix.cli", "analyse", str(run_dir), "--kinematics", *extra]
    cmd = mpirun_command(ranks) + base if ranks > 1 else base + ["--serial"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((run_dir / "metrics.json").read_text())
    profile = (run_dir / "profile.csv").read_text()
    kin = (run_dir / "kinematics.csv").read_text()
    assert metrics["analysis_ranks"] == ranks
    for k in VOLATILE:
        metrics.pop(k)
    return metrics, profile, kin


@pytest.mark.parametrize("layout", ["files", "one_file"])
def test_two_ranks_identical_to_serial(tmp_path, layout):
    h = rising_heap_run(tmp_path / "run", n_particles=2000, n_frames=9, seed=8,
                        one_file=layout == "one_file", gz=layout == "one_file")
    serial = analyse(h.run_dir, 1)
    parallel = analyse(h.run_dir, 2)
    assert parallel[0] == serial[0]          # metrics.json, bit for bit
    assert parallel[1] == serial[1]          # profile.csv
    assert parallel[2] == serial[2]          # kinematics.csv


def test_a_failing_rank_fails_the_whole_run(tmp_path):
    h = rising_heap_run(tmp_path / "run", n_particles=500, n_frames=4, seed=1)
    # corrupt the second dump: it is read by rank 1 only
    files = sorted((h.run_dir / "post").iterdir(), key=lambda p: int(p.name.split(".")[1]))
    files[1].write_text(files[1].read_text()[:-40])
    cmd = mpirun_command(2) + [sys.executable, "-m", "granmix.cli", "analyse", str(h.run_dir)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert files[1].name in proc.stderr and "truncated" in proc.stderr
    assert not (h.run_dir / "metrics.json").exists()
