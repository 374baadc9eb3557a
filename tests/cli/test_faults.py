"""Storage faults end in one paragraph and exit code 3, never in a traceback.

A read-only directory (a bind mount remounted ``ro``: as root, chmod stops nothing) and
a full disk (a small tmpfs, filled) for ``render``, ``run``, ``analyse``, ``case``,
``summarise`` and ``figure``: the message names the path, the operation and what is
left on disk, and nothing that looks finished (scene.json of a render, run.json,
metrics.json) is left behind. Skipped, with the reason, where the test may not mount.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from granmix.cli import main
from granmix.core.errors import StorageError

from tests.faultfs import fill, read_only, small_disk
from tests.synthetic import rising_heap_run


def refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Run ``granmix argv`` in-process; assert exit code 3 and no traceback; return standard error."""
    capsys.readouterr()  # what earlier commands of the test printed (a render says what its contacts deliver)
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 3, err
    assert "Traceback" not in err and err.count("\n") == 1, err
    command = " ".join(argv[:2]) if argv[0] in ("figure", "calibrate", "accuracy") else argv[0]
    assert err.startswith(f"granmix {command}: error: "), err
    return err


# ----------------------------------------------------------------------------- render


def test_render_into_a_read_only_directory(tmp_path: Path, capsys) -> None:
    (tmp_path / "src").mkdir()
    with read_only(tmp_path / "src", tmp_path / "ro") as ro:
        err = refused(["render", "tiny", "-o", str(ro / "run")], capsys)
        assert f"{ro / 'run'}: Read-only file system [EROFS]" in err and "create the directory" in err
        assert f"Left on disk: nothing, the run directory {ro / 'run'} was not created" in err
        assert not (ro / "run").exists()


@pytest.mark.parametrize("leave", [0, 8192], ids=["full", "nearly-full"])
def test_render_onto_a_full_disk_leaves_no_run_directory(tmp_path: Path, capsys, leave: int) -> None:
    with small_disk(tmp_path / "disk", "256k") as disk:
        fill(disk, leave=leave)
        err = refused(["render", "tiny", "-o", str(disk / "run")], capsys)
        assert "No space left on device [ENOSPC]" in err and "cannot write" in err
        assert f"Left on disk: nothing, the run directory {disk / 'run'} is removed" in err
        assert not (disk / "run").exists()


def test_render_again_onto_a_full_disk_keeps_the_old_record(tmp_path: Path, capsys) -> None:
    with small_disk(tmp_path / "disk", "256k") as disk:
        assert main(["render", "tiny", "-o", str(disk / "run")]) == 0
        assert "contacts at N = t_c/dt" in capsys.readouterr().err  # what the contacts deliver, on stderr
        before = (disk / "run" / "scene.json").read_text()
        fill(disk)
        err = refused(["render", "tiny", "-o", str(disk / "run")], capsys)
        assert "scene.json, written last, is not replaced" in err
        assert (disk / "run" / "scene.json").read_text() == before
        assert not list((disk / "run").rglob("*.in_progress"))


# ----------------------------------------------------------------------------- analyse


def test_analyse_a_read_only_run_directory_keeps_its_old_outputs(tmp_path: Path, capsys) -> None:
    h = rising_heap_run(tmp_path / "src", n_particles=600, n_frames=8, seed=3)
    assert main(["analyse", str(h.run_dir)]) == 0
    old = {n: (h.run_dir / n).read_text() for n in ("metrics.json", "profile.csv")}
    with read_only(h.run_dir, tmp_path / "ro") as ro:
        err = refused(["analyse", str(ro), "--bins", "10"], capsys)
        assert f"cannot write {ro / 'profile.csv'}: Read-only file system" in err
        assert "Left on disk: the old profile.csv, metrics.json unchanged, no partial file is left" in err
    assert {n: (h.run_dir / n).read_text() for n in old} == old


def test_analyse_onto_a_full_disk_writes_no_metrics(tmp_path: Path, capsys) -> None:
    with small_disk(tmp_path / "disk", "4m") as disk:
        h = rising_heap_run(disk / "run", n_particles=600, n_frames=8, seed=3)
        fill(disk)
        err = refused(["analyse", str(h.run_dir)], capsys)
        assert "No space left on device [ENOSPC]" in err and str(h.run_dir / "profile.csv") in err
        assert not (h.run_dir / "metrics.json").exists() and not (h.run_dir / "profile.csv").exists()
        assert not list(h.run_dir.glob("*.in_progress"))


# ----------------------------------------------------------------------------- case, summarise, figure


def _case_with_results(where: Path) -> Path:
    from granmix.runs.rundir import write_metrics, write_run_record

    assert main(["case", "tiny", "-o", str(where)]) == 0
    write_run_record(where, {"wall_time_s": 1.0, "ranks": 1, "particles": 10, "simulated_time_s": 0.6})
    write_metrics(where, {"xbar_l": 0.5, "offset": 0.0, "xbar_l_se": 0.01})
    return where


def test_case_summarise_and_figure_into_a_read_only_directory(tmp_path: Path, capsys) -> None:
    case = _case_with_results(tmp_path / "case")
    (tmp_path / "src").mkdir()
    with read_only(tmp_path / "src", tmp_path / "ro") as ro:
        err = refused(["case", "tiny", "-o", str(ro / "c")], capsys)
        assert "Read-only file system" in err and str(ro / "c") in err
        err = refused(["summarise", str(case), "-o", str(ro / "summary.csv")], capsys)
        assert f"cannot write {ro / 'summary.csv'}: Read-only file system" in err
        assert "Left on disk: no file was written, no partial file is left" in err
        err = refused(["figure", "equilibrium-map", "-o", str(ro / "map.png")], capsys)
        assert f"cannot write {ro / 'map.png'}: Read-only file system" in err
        assert not list(ro.iterdir())


def test_summarise_onto_a_full_disk_keeps_the_old_table(tmp_path: Path, capsys) -> None:
    case = _case_with_results(tmp_path / "case")
    with small_disk(tmp_path / "disk", "64k") as disk:
        assert main(["summarise", str(case), "-o", str(disk / "summary.csv")]) == 0
        old = (disk / "summary.csv").read_text()
        fill(disk)
        err = refused(["summarise", str(case), str(case), "-o", str(disk / "summary.csv")], capsys)
        assert "No space left on device" in err and "the old file is unchanged, no partial file is left" in err
        assert (disk / "summary.csv").read_text() == old


# ----------------------------------------------------------------------------- run (real LIGGGHTS)


@pytest.mark.liggghts
def test_run_in_a_read_only_directory(tmp_path: Path, capsys, liggghts_exe: str) -> None:
    assert main(["render", "tiny", "-o", str(tmp_path / "run")]) == 0
    with read_only(tmp_path / "run", tmp_path / "ro") as ro:
        err = refused(["run", str(ro), "--no-progress"], capsys)
        assert "Read-only file system" in err and str(ro) in err
    assert not (tmp_path / "run" / "run.json").exists()


def _run_onto_a_full_disk(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[Path, str]:
    """Render the tiny heap onto a 400 kB disk (it needs about 1.2 MB) and run it there."""
    with small_disk(tmp_path / "disk", "400k") as disk:
        assert main(["render", "tiny", "-o", str(disk / "run")]) == 0
        err = refused(["run", str(disk / "run"), "--no-progress"], capsys)
        assert "No space left on device [ENOSPC]" in err
        assert not (disk / "run" / "run.json").exists() and not (disk / "run" / "metrics.json").exists()
        # what is left does not look finished to the next step either
        assert main(["analyse", str(disk / "run")]) == 2
        assert "no run.json, so the run has not finished" in capsys.readouterr().err
        return disk / "run", err


@pytest.mark.liggghts
def test_run_onto_a_disk_that_fills(tmp_path: Path, capsys, liggghts_exe: str) -> None:
    _run_onto_a_full_disk(tmp_path, capsys)


@pytest.mark.liggghts
def test_run_onto_a_disk_that_fills_says_which_file_and_what_is_left(tmp_path: Path, capsys, liggghts_exe: str) -> None:
    out, err = _run_onto_a_full_disk(tmp_path, capsys)
    assert str(out) in err and "Left on disk: the run directory without run.json" in err


@pytest.mark.liggghts
def test_engine_outputs_left_by_a_full_disk_are_found(tmp_path: Path, liggghts_exe: str) -> None:
    """LIGGGHTS itself ignores a full disk: it exits 0 leaving empty dumps and short restart files.

    :func:`granmix.runs.rundir.check_engine_outputs` (for the runner, before run.json) finds
    them, sets the untrusted restart files aside and says what happened.
    """
    from granmix.runs.rundir import RESTART_NAME, check_engine_outputs, dump_paths

    with small_disk(tmp_path / "disk", "400k") as disk:
        assert main(["render", "tiny", "-o", str(disk / "run")]) == 0
        out = disk / "run"
        with (tmp_path / "screen.txt").open("w") as screen:  # the engine's screen output off the full disk
            proc = subprocess.run([liggghts_exe, "-in", "in.liggghts", "-log", "none", "-echo", "none"],
                                  cwd=out, stdout=screen, stderr=subprocess.STDOUT, check=False)
        assert proc.returncode == 0  # the engine did not notice
        empty = [p.name for _, p in dump_paths(out) if p.stat().st_size == 0]
        assert empty, "the disk did not fill: make the tmpfs smaller"
        with pytest.raises(StorageError) as info:
            check_engine_outputs(out, 24000)
        message = str(info.value)
        assert f"post/{empty[0]} (empty)" in message and "without run.json" in message
        assert "the restart files it cannot trust are renamed *.incomplete" in message and "granmix run" in message
        first_fault = int(empty[0].split(".")[1])
        complete_before = max(s for s, p in dump_paths(out) if s < first_fault and p.stat().st_size > 0)
        kept = [int(m.group(2)) for p in (out / "restart").iterdir() if (m := RESTART_NAME.match(p.name))]
        assert all(step < complete_before for step in kept), (kept, complete_before)
        assert list((out / "restart").glob("*.bin.incomplete"))
        assert not (out / "run.json").exists()
        assert json.loads((out / "scene.json").read_text())["derived"]["dump_every"] == 4000
