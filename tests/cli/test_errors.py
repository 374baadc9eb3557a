"""How ``granmix`` reports errors: one paragraph, an exit code per class, tracebacks only on request.

docs/errors.md lists the classes and codes; these tests hold the command line to it.
"""

from __future__ import annotations

import errno
import subprocess
import sys
from pathlib import Path

import pytest

from granmix.cli import main
from granmix.core import errors
from granmix.core.io import storage_error, write_json_atomic, write_text_atomic


def _boom(exc: BaseException):
    def func(args):  # stands for a command's entry point
        raise exc
    return func


@pytest.fixture
def failing(monkeypatch: pytest.MonkeyPatch):
    """Make ``granmix cases`` raise the exception given."""
    import granmix.cli.workflow as wf

    def use(exc: BaseException) -> list[str]:
        monkeypatch.setattr(wf, "_cases", _boom(exc))
        return ["cases", "any.yaml"]
    return use


@pytest.mark.parametrize("exc, code", [
    (errors.ConfigError("f.yaml: x = 1: must be > 2"), 2),
    (errors.DumpFormatError("post/dump.0.liggghts: line 3: ..."), 2),
    (errors.DumpSequenceError("run: the dump sequence is not whole"), 2),
    (errors.AnalysisError("run: no dump frame"), 2),
    (errors.ModelError("outside"), 2),
    (errors.SimulationError("run: LIGGGHTS exited with code 1", "tail"), 1),
    (errors.GranmixError("rank 1 failed: ..."), 1),
    (errors.StorageError("cannot write x: ..."), 3),
    (OSError(errno.ENOSPC, "No space left on device", "/d/x.csv"), 3),
    (ZeroDivisionError("division by zero"), 4),
], ids=lambda v: type(v).__name__ if isinstance(v, BaseException) else str(v))
def test_every_class_has_its_exit_code_and_no_traceback(failing, capsys, exc: BaseException, code: int) -> None:
    assert main(failing(exc)) == code
    err = capsys.readouterr().err
    assert err.startswith("granmix cases: ") and "Traceback" not in err
    assert errors.exit_code(exc) == code


def test_a_bug_prints_one_line_and_asks_for_debug(failing, capsys) -> None:
    """Before: the exception escaped main() with its traceback."""
    assert main(failing(KeyError("species"))) == 4
    err = capsys.readouterr().err
    assert err == ("granmix cases: internal error (a bug in granmix, please report it): "
                   "KeyError: 'species'; run with --debug for the traceback\n")


def test_debug_flag_and_environment_print_the_traceback(failing, capsys, monkeypatch) -> None:
    argv = failing(ZeroDivisionError("x"))
    assert main(["--debug", *argv]) == 4
    err = capsys.readouterr().err
    assert err.startswith("Traceback (most recent call last):") and "ZeroDivisionError: x" in err
    assert "run with --debug" not in err
    monkeypatch.setenv("GRANMIX_DEBUG", "1")
    assert main(failing(errors.ConfigError("bad"))) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.rstrip().endswith("granmix cases: error: bad")
    monkeypatch.setenv("GRANMIX_DEBUG", "0")
    assert main(failing(errors.ConfigError("bad"))) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_an_unguarded_os_error_is_still_one_paragraph(failing, capsys) -> None:
    assert main(failing(PermissionError(errno.EACCES, "Permission denied", "/etc/x"))) == 3
    err = capsys.readouterr().err
    assert err.startswith("granmix cases: error: cannot access /etc/x: Permission denied [EACCES]; permission denied")
    assert main(failing(OSError(errno.ENOSPC, "No space left on device"))) == 3
    err = capsys.readouterr().err
    assert "cannot write or read a file: No space left on device [ENOSPC]" in err and "bytes free" not in err


def test_interrupt_is_one_line(failing, capsys) -> None:
    assert main(failing(KeyboardInterrupt())) == 130
    assert capsys.readouterr().err == "granmix cases: interrupted\n"


def test_the_console_script_prints_no_traceback(tmp_path: Path) -> None:
    exe = Path(sys.executable).with_name("granmix")
    proc = subprocess.run([str(exe), "analyse", str(tmp_path)], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "scene.json" in proc.stderr
    proc = subprocess.run([str(exe), "--debug", "analyse", str(tmp_path)], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" in proc.stderr


# ----------------------------------------------------------------------------- the storage layer


def test_a_refused_write_names_the_path_and_what_is_left(tmp_path: Path, monkeypatch) -> None:
    import os

    target = tmp_path / "metrics.json"
    write_json_atomic(target, {"x": 1})

    def full(src, dst):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(errors.StorageError) as info:
        write_json_atomic(target, {"x": 2})
    err = info.value
    assert isinstance(err, OSError) and err.errno == errno.ENOSPC and err.filename == str(target)
    assert str(err).startswith(f"cannot write {target}: No space left on device [ENOSPC]; the file system")
    assert str(err).endswith("Left on disk: the old file is unchanged, no partial file is left.")
    monkeypatch.undo()
    assert target.read_text() == '{\n "x": 1\n}\n' and not list(tmp_path.glob("*.in_progress"))


def test_a_missing_directory_is_still_a_file_not_found_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError) as info:
        write_text_atomic(tmp_path / "nope" / "a.txt", "x")
    assert isinstance(info.value, errors.StorageError)
    assert "its directory does not exist. Left on disk: no file was written, no partial file is left." in str(info.value)


def test_storage_error_keeps_a_given_storage_error() -> None:
    e = errors.StorageError("m", path="/p", errno=errno.EROFS)
    assert storage_error(e, "/q", "write", "x") is e and e.strerror == "Read-only file system"
