"""The ``granmix`` entry points: every command's help, the version, errors without tracebacks."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from granmix import __version__
from granmix.cli import COMMAND_MODULES, build_parser, main


def _commands() -> list[list[str]]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    out = []
    for name, p in sub.choices.items():  # type: ignore[union-attr]
        out.append([name])
        for action in p._actions:
            if getattr(action, "choices", None) and isinstance(action.choices, dict):
                out += [[name, child] for child in action.choices]
    return out


def test_every_command_module_registers() -> None:
    assert len(COMMAND_MODULES) == len(set(COMMAND_MODULES))
    assert {"render", "run", "analyse", "case", "cases", "summarise", "design", "predict", "figure"} <= {c[0] for c in _commands()}


@pytest.mark.parametrize("argv", _commands(), ids=lambda a: " ".join(a))
def test_help_of_every_command(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--help"])
    assert exc.value.code == 0
    assert "usage: granmix" in capsys.readouterr().out


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == f"granmix {__version__}"


def test_a_refused_input_is_one_line_and_exit_code_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["render", "tiny", "-o", str(tmp_path / "r"), "--set", "species.R_d=0.5"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("granmix render: error:") and "species.R_d = 0.5: must be >= 1" in err
    assert "Traceback" not in err and not (tmp_path / "r").exists()


def test_console_script_and_module_run() -> None:
    exe = Path(sys.executable).with_name("granmix")
    assert exe.exists(), "the granmix console script is installed beside the interpreter"
    done = subprocess.run([str(exe), "--version"], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == f"granmix {__version__}"
    done = subprocess.run([sys.executable, "-m", "granmix.cli", "cases", "workflow/config/test.yaml", "--ids"],
                          capture_output=True, text=True, cwd=Path(__file__).resolve().parents[2])
    assert done.returncode == 0 and all(len(line) == 10 for line in done.stdout.split())
