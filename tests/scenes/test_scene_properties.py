"""Property-based: generated bad scene files (heap and chute) are refused clearly and write nothing.

Every generated file holds one bad entry (tests/bad_input.py): a non-finite number, a
value of the wrong type, a fractional value for an integer, a value out of range, an
unknown key or a duplicate key. Each must give exit code 2 from the command line, one
line naming the file and the field (or the lines of the duplicate), no traceback, and no
output directory.
"""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from granmix.cli import main
from tests.bad_input import Bad, bad_value, duplicate_key, scene_yaml, unknown_key

PROPERTY = settings(max_examples=400, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])


def run_cli(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return code, err.getvalue()


def assert_refused(code: int, err: str, command: str, path: Path, expect: tuple[str, ...], out: Path) -> None:
    assert code == 2, err
    assert err.startswith(f"granmix {command}: error: {path}: "), err
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for part in expect:
        assert part in err, (part, err)
    assert not out.exists(), err


def _check_scene(bad: Bad, schema: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scene.yaml"
        text, expect = scene_yaml(bad, head="preset: tiny\n" if schema == "scene" else "name: c\n")
        path.write_text(text)
        out = Path(tmp) / "out"
        if schema == "scene":
            code, err = run_cli(["render", str(path), "-o", str(out)])
            assert_refused(code, err, "render", path, expect, out)
        else:
            code, err = run_cli(["case", str(path), "--scene-type", "chute", "-o", str(out)])
            assert_refused(code, err, "case", path, expect, out)


@PROPERTY
@given(bad=st.one_of(bad_value("scene"), unknown_key("scene"), duplicate_key("scene")))
def test_bad_heap_scene_files_are_refused(bad: Bad) -> None:
    _check_scene(bad, "scene")


@settings(PROPERTY, max_examples=200)
@given(bad=st.one_of(bad_value("chute"), unknown_key("chute"), duplicate_key("chute")))
def test_bad_chute_scene_files_are_refused(bad: Bad) -> None:
    _check_scene(bad, "chute")


@settings(PROPERTY, max_examples=200)
@given(bad=bad_value("scene"))
def test_bad_set_values_are_refused(bad: Bad) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        code, err = run_cli(["render", "tiny", "-o", str(out), "--set", f"{bad.dotted}={bad.text}"])
        assert code == 2, err
        assert err.startswith("granmix render: error: ") and err.count("\n") == 1, err
        assert "Traceback" not in err and not out.exists()
        for part in bad.expect:
            assert part in err, (part, err)


def test_the_console_script_refuses_nan_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("preset: tiny\ngeometry:\n  width: .nan\n")
    exe = Path(sys.executable).with_name("granmix")
    done = subprocess.run([str(exe), "render", str(path), "-o", str(tmp_path / "out")],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 2
    assert done.stderr == f"granmix render: error: {path}: geometry.width = nan: must be a finite number\n"
    assert not (tmp_path / "out").exists()
