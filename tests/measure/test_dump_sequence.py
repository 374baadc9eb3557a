"""The dump sequence is checked, not trusted.

A frame that the run must have dumped (every ``dump_every`` steps up to run.json's
``steps``) and that is missing or empty, or frames out of order, are refused naming
the file, unless ``--allow-missing-frames`` accepts missing/empty ones; metrics.json
then lists them under ``frames.missing``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from granmix.cli import main
from granmix.core.errors import DumpFormatError, DumpSequenceError
from granmix.measure.deposit import analyse_run
from granmix.measure.dumps import check_dump_sequence, dump_files, read_frames

from tests.synthetic import rising_heap_run

STEP = 2500  # the synthetic run's frame interval (16 frames over 4 s at dt = 1e-4 s)


@pytest.fixture
def run(tmp_path: Path):
    return rising_heap_run(tmp_path / "run", n_particles=1500, seed=2, engine_layout=True)


def dump(run_dir: Path, step: int) -> Path:
    return run_dir / "post" / f"dump.{step}.liggghts"


def analyse_cli(run_dir: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> tuple[int, str]:
    code = main(["analyse", str(run_dir), *extra])
    return code, capsys.readouterr().err


def test_a_real_sequence_is_whole(run) -> None:
    seq = check_dump_sequence(dump_files(run.run_dir), STEP, 40000, first_step=0)
    assert seq.ok and seq.expected == tuple(range(0, 40001, STEP)) and len(seq.files) == 17
    assert analyse_run(run.run_dir).metrics["frames"]["missing"] == []


@pytest.mark.parametrize("damage", ["empty", "missing"])
def test_a_damaged_frame_in_the_middle_is_refused_naming_the_file(run, capsys, damage: str) -> None:
    """Before: exit 0 and another class; the frame was skipped without a word."""
    baseline = analyse_run(run.run_dir).metrics
    target = dump(run.run_dir, 20000)
    if damage == "empty":
        target.write_bytes(b"")
    else:
        target.unlink()
    code, err = analyse_cli(run.run_dir, capsys)
    assert code == 2, err
    assert "post/dump.20000.liggghts" in err and f"is {damage}" in err and "Traceback" not in err
    assert "--allow-missing-frames" in err
    assert not (run.run_dir / "metrics.json").exists()
    # accepted explicitly: the frame is recorded, the rest of metrics.json has its usual form
    code, err = analyse_cli(run.run_dir, capsys, "--allow-missing-frames")
    assert code == 0, err
    m = json.loads((run.run_dir / "metrics.json").read_text())
    assert m["frames"]["missing"] == [{"step": 20000, "file": "post/dump.20000.liggghts", "problem": damage}]
    assert set(m) == set(baseline) and set(m["frames"]) == set(baseline["frames"])
    assert m["frames"]["n"] == baseline["frames"]["n"] - 1


def test_a_missing_last_frame_of_a_finished_run_is_refused(run) -> None:
    dump(run.run_dir, 40000).unlink()
    with pytest.raises(DumpSequenceError, match=r"post/dump.40000.liggghts is missing .*up to step 40000 \(run.json\)"):
        analyse_run(run.run_dir)


def test_missing_first_frames_are_refused(run) -> None:
    """The engine dumps from step 0: the deposition times need the early frames."""
    dump(run.run_dir, 0).unlink()
    dump(run.run_dir, STEP).unlink()
    with pytest.raises(DumpSequenceError, match=r"post/dump.0.liggghts is missing .*post/dump.2500.liggghts is missing"):
        analyse_run(run.run_dir)


def test_frames_out_of_order_are_refused(run, capsys) -> None:
    """Two files with their contents swapped: before, the frames were sorted and measured."""
    a, b = dump(run.run_dir, 10000), dump(run.run_dir, 12500)
    ta, tb = a.read_bytes(), b.read_bytes()
    a.write_bytes(tb)
    b.write_bytes(ta)
    code, err = analyse_cli(run.run_dir, capsys)
    assert code == 2 and "post/dump.12500.liggghts: line 2" in err and "out of order" in err
    # not something --allow-missing-frames accepts
    code, err = analyse_cli(run.run_dir, capsys, "--allow-missing-frames")
    assert code == 2 and "out of order" in err and not (run.run_dir / "metrics.json").exists()


def test_frames_out_of_order_inside_one_file_are_refused(tmp_path: Path) -> None:
    h = rising_heap_run(tmp_path / "run", n_particles=300, n_frames=4, seed=1, one_file=True)
    (f,) = dump_files(h.run_dir)
    text = f.read_text()
    frames = text.split("ITEM: TIMESTEP\n")[1:]
    f.write_text("".join("ITEM: TIMESTEP\n" + fr for fr in (frames[0], frames[2], frames[1], frames[3])))
    line = 1 + sum(fr.count("\n") + 1 for fr in (frames[0], frames[2])) + 1
    with pytest.raises(DumpFormatError, match=rf"line {line}: the frame of step 20000 follows the frame of step 30000"):
        list(read_frames(f))


def test_a_multi_frame_file_is_whole(tmp_path: Path) -> None:
    h = rising_heap_run(tmp_path / "run", n_particles=300, n_frames=4, seed=1, one_file=True, gz=True,
                        engine_layout=True)
    assert analyse_run(h.run_dir, t_start=0.0).metrics["frames"]["missing"] == []


@pytest.mark.parametrize("bad", ["nan", "-nan", "inf", "abc"])
def test_a_bad_value_names_the_line_and_the_column(run, capsys, bad: str) -> None:
    """Before: nan gave 'lines 10-1123 could not be parsed', inf was measured as a position."""
    f = dump(run.run_dir, 20000)
    lines = f.read_text().split("\n")
    fields = lines[40].split(" ")
    fields[5] = bad  # the vx column of line 41
    lines[40] = " ".join(fields)
    f.write_text("\n".join(lines))
    code, err = analyse_cli(run.run_dir, capsys)
    assert code == 2, err
    assert "post/dump.20000.liggghts: line 41: column 'vx' (field 6) is not a" in err and repr(bad) in err
    assert not (run.run_dir / "metrics.json").exists()


def test_unfinished_run_accepts_the_frame_being_written(run, capsys) -> None:
    """As before: without run.json (--allow-unfinished) an empty last file is the frame the engine is writing."""
    (run.run_dir / "run.json").unlink()
    dump(run.run_dir, 40000).write_bytes(b"")
    code, err = analyse_cli(run.run_dir, capsys, "--allow-unfinished")
    assert code == 0, err
    m = json.loads((run.run_dir / "metrics.json").read_text())
    assert m["frames"]["last_step"] == 37500 and m["frames"]["missing"] == []
    # ... but not an empty file before it
    dump(run.run_dir, 20000).write_bytes(b"")
    code, err = analyse_cli(run.run_dir, capsys, "--allow-unfinished")
    assert code == 2 and "post/dump.20000.liggghts is empty" in err


def test_unfinished_run_with_a_half_written_last_frame_is_refused_as_before(run, capsys) -> None:
    """A last frame cut mid-row is refused (file and line), with --allow-unfinished too, as before."""
    (run.run_dir / "run.json").unlink()
    f = dump(run.run_dir, 40000)
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    code, err = analyse_cli(run.run_dir, capsys, "--allow-unfinished")
    assert code == 2 and "post/dump.40000.liggghts: line" in err and "truncated frame" in err


def test_explicit_dumps_are_checked_between_the_first_and_the_last_given(run) -> None:
    files = dump_files(run.run_dir)
    assert analyse_run(run.run_dir, dumps=files[:8]).metrics["frames"]["missing"] == []
    with pytest.raises(DumpSequenceError, match=r"dump.5000.liggghts is missing"):
        analyse_run(run.run_dir, dumps=files[:2] + files[3:8])
    with pytest.raises(DumpSequenceError, match=r"nothere.liggghts: no such file"):
        analyse_run(run.run_dir, dumps=[*files[:4], run.run_dir / "nothere.liggghts"])


def test_a_gz_file_that_holds_nothing_is_empty(tmp_path: Path) -> None:
    import gzip

    h = rising_heap_run(tmp_path / "run", n_particles=300, n_frames=4, seed=1, gz=True, engine_layout=True)
    f = h.run_dir / "post" / "dump.20000.liggghts.gz"
    f.write_bytes(gzip.compress(b""))
    seq = check_dump_sequence(dump_files(h.run_dir), 10000, 40000)
    assert [(p["step"], p["problem"]) for p in seq.problems] == [(20000, "empty")]


def test_a_file_holding_another_step_is_reported(run) -> None:
    f = dump(run.run_dir, 20000)
    f.write_text(f.read_text().replace("ITEM: TIMESTEP\n20000\n", "ITEM: TIMESTEP\n21000\n", 1))
    with pytest.raises(DumpSequenceError, match=r"post/dump.20000.liggghts: holds no frame of step 20000"):
        analyse_run(run.run_dir)
