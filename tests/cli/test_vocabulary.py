"""One command-line vocabulary: names, defaults and messages that agree across commands.

The renames (old -> new, old names kept as deprecated aliases): ``summarize`` ->
``summarise``, ``plot`` -> ``figure`` (one figure command group), ``accuracy --root`` ->
``-w/--workdir``; ``rundir``/``CASE_DIR`` -> ``RUN_DIR``. Shared defaults:
``--coefficients granmix-chute-v2``, ``--liggghts`` / ``$GRANMIX_LIGGGHTS``, ``--mpi``
``$GRANMIX_MPI`` else ``mpiexec`` (the schemas' default). Errors name the command once;
a missing optional extra is one line. None of these tests starts LIGGGHTS.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

import granmix
from granmix.cli import build_parser, main
from granmix.cli import common

ROOT = Path(__file__).resolve().parents[2]


def _parsers(parser: argparse.ArgumentParser | None = None) -> list[argparse.ArgumentParser]:
    """Every parser of the command line, each once."""
    parser = parser or build_parser()
    out = [parser]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in {id(p): p for p in action.choices.values()}.values():
                out += _parsers(sub)
    return out


def _case_with_results(where: Path) -> Path:
    from granmix.runs.rundir import write_metrics, write_run_record

    assert main(["case", "tiny", "-o", str(where)]) == 0
    write_run_record(where, {"wall_time_s": 1.0, "ranks": 1, "particles": 10, "simulated_time_s": 0.6})
    write_metrics(where, {"xbar_l": 0.5, "offset": 0.0, "xbar_l_se": 0.01})
    return where


# ----------------------------------------------------------------------------- names


def test_one_name_for_a_run_directory() -> None:
    texts = [p.format_help() for p in _parsers()]
    for old in ("CASE_DIR", "rundir", "case directory"):
        assert not [t for t in texts if old in t], old
    assert sum("RUN_DIR" in t for t in texts) >= 6


def test_summarise_and_its_deprecated_spelling(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    case = _case_with_results(tmp_path / "case")
    capsys.readouterr()
    assert main(["summarise", str(case), "-o", str(tmp_path / "a.csv")]) == 0
    new = capsys.readouterr()
    assert new.err == ""
    assert main(["summarize", str(case), "-o", str(tmp_path / "b.csv")]) == 0
    old = capsys.readouterr()
    assert old.err == "granmix summarize: deprecated name, use `granmix summarise`\n"
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()


def test_one_figure_command_and_plot_as_its_deprecated_alias(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["figure", "equilibrium-map", "--coefficients", "granmix-chute-v1", "-o", str(tmp_path / "a.png")]) == 0
    assert capsys.readouterr().err == ""
    assert main(["plot", "equilibrium-map", "--coefficients", "granmix-chute-v1", "-o", str(tmp_path / "b.png")]) == 0
    assert capsys.readouterr().err == "granmix plot: deprecated name, use `granmix figure`\n"
    assert (tmp_path / "a.png").stat().st_size > 10_000 and (tmp_path / "b.png").exists()
    top = build_parser()._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    assert top["plot"] is top["figure"]
    figures = next(a for a in top["figure"]._actions if isinstance(a, argparse._SubParsersAction)).choices
    assert set(figures) == {"equilibrium-map", "offset-map", "profiles", "snapshot"}


def test_offset_map_is_measured_from_points_or_predicted(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pts = tmp_path / "points.csv"
    pts.write_text("R_rho,R_d,offset,class\n1,1.5,0.1,rising\n2,1.5,0.0,mixed\n3,2.0,-0.1,sinking\n")
    assert main(["figure", "offset-map", "--points", str(pts), "--c-l", "0.1", "-o", str(tmp_path / "m.png")]) == 0
    assert main(["figure", "offset-map", "--c-l", "0.3", "--L", "0.4", "--d-s", "0.002", "--n-R-rho", "3",
                 "--n-R-d", "2", "-o", str(tmp_path / "p.png")]) == 0
    assert "(6 continuum solutions)" in capsys.readouterr().out
    assert main(["figure", "offset-map", "--coefficients", "none", "--c-l", "0.3", "-o", str(tmp_path / "n.png")]) == 2
    assert "a predicted map needs a coefficient set" in capsys.readouterr().err


def test_one_work_directory_option(capsys: pytest.CaptureFixture[str]) -> None:
    parser = build_parser()
    for argv in (["calibrate", "run", "c.yaml", "-w", "W"], ["calibrate", "measure", "c.yaml", "--workdir", "W", "-o", "b"],
                 ["accuracy", "plan", "s.yaml", "-w", "W"], ["accuracy", "report", "s.yaml", "--workdir", "W"],
                 ["check-stability", "-o", "out", "-w", "W"]):
        assert parser.parse_args(argv).workdir == "W", argv
    assert capsys.readouterr().err == ""
    assert parser.parse_args(["accuracy", "plan", "s.yaml"]).workdir == "results"
    assert parser.parse_args(["accuracy", "measure", "s.yaml", "r1", "--root", "R"]).workdir == "R"
    assert capsys.readouterr().err == "granmix accuracy measure: --root is deprecated, use -w/--workdir\n"
    assert "--root" not in parser.parse_args(["accuracy", "plan", "s.yaml"]).__dict__


# ----------------------------------------------------------------------------- defaults


def test_the_default_is_the_shipped_set_that_predicts_the_committed_heap_validation_best() -> None:
    """The rule behind the default (docs/validation.md): the lowest RMS of (model - DEM)
    ``xbar_l`` over every heap case of ``docs/validation/rms.csv``, by both speed profiles,
    among the shipped sets; every grid of ``workflow/config`` that draws a model names it."""
    import pandas as pd
    import yaml

    from granmix.model.coefficients import DEFAULT_COEFFICIENTS, SHIPPED_DIR

    rms = pd.read_csv(ROOT / "docs" / "validation" / "rms.csv")
    shipped = {p.stem for p in SHIPPED_DIR.glob("*.yaml")}
    every = rms[(rms["min_width_m"] == 0) & rms["coefficients"].isin(shipped)]
    assert set(every["coefficients"]) == shipped  # every shipped set is validated
    for _, g in every.groupby("profile"):
        assert g.loc[g["rms"].idxmin(), "coefficients"] == DEFAULT_COEFFICIENTS
    named = {f.name: yaml.safe_load(f.read_text()).get("coefficients") for f in (ROOT / "workflow" / "config").glob("*.yaml")}
    assert {n: c for n, c in named.items() if c and str(c).startswith("granmix-")} == \
        {n: DEFAULT_COEFFICIENTS for n, c in named.items() if c and str(c).startswith("granmix-")}


def test_the_default_coefficient_set_is_shipped(capsys: pytest.CaptureFixture[str]) -> None:
    from granmix.model.coefficients import DEFAULT_COEFFICIENTS, SHIPPED_DIR, load_coefficients

    assert DEFAULT_COEFFICIENTS == "granmix-deposit-v2" and (SHIPPED_DIR / f"{DEFAULT_COEFFICIENTS}.yaml").is_file()
    assert load_coefficients(DEFAULT_COEFFICIENTS).name == DEFAULT_COEFFICIENTS
    assert main(["design", "--R-d", "1.5", "--R-rho", "2"]) == 0
    assert capsys.readouterr().out.startswith("coefficients: granmix-deposit-v2 (")
    for p in _parsers():
        for action in p._actions:
            if "--coefficients" in action.option_strings:
                if action.nargs is None and type(action).__name__ == "_AppendAction":  # `validate`: several sets
                    assert action.default is None and "every shipped set" in (action.help or ""), p.prog
                    assert "granmix-chute-v1, granmix-chute-v2" in (action.help or ""), p.prog
                    continue
                assert action.default == DEFAULT_COEFFICIENTS, p.prog
                assert "granmix-chute-v1, granmix-chute-v2" in (action.help or ""), p.prog
    texts = " ".join(p.format_help() for p in _parsers()) + (ROOT / "granmix/model/coefficients.py").read_text()
    assert "ships no" not in texts and "ships none" not in texts


def test_one_mpi_default_the_schemas_default() -> None:
    for name in ("grid", "accuracy"):
        schema = yaml.safe_load((ROOT / "workflow" / "schemas" / f"{name}.schema.yaml").read_text())
        assert schema["properties"]["mpi"]["default"] == common.DEFAULT_MPI == "mpiexec"
    calibration = yaml.safe_load((ROOT / "workflow/schemas/calibration.schema.yaml").read_text())
    assert calibration["properties"]["mpi"]["default"].split()[0] == common.DEFAULT_MPI
    texts = " ".join(p.format_help() for p in _parsers())
    assert "mpirun" not in texts


def test_mpi_launcher(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(common.MPI_ENV, raising=False)
    assert common.mpi_launcher(None, 1) is None
    assert common.mpi_launcher(None, 2) == "mpiexec"
    assert common.mpi_launcher("srun --mpi=pmix", 1) == "srun --mpi=pmix"
    monkeypatch.setenv(common.MPI_ENV, "mpirun --oversubscribe")
    assert common.mpi_launcher(None, 4) == "mpirun --oversubscribe" and common.mpi_launcher(None, 1) is None


@pytest.mark.parametrize("argv", [["run", "d"], ["check-stability", "-o", "o"], ["calibrate", "run", "c.yaml", "-w", "w"],
                                  ["accuracy", "simulate", "s.yaml", "r"], ["accuracy", "run", "s.yaml"]],
                         ids=lambda a: " ".join(a[:2]))
def test_every_command_that_starts_the_engine_takes_liggghts(argv: list[str]) -> None:
    parser = build_parser()
    assert parser.parse_args(argv).liggghts is None
    assert parser.parse_args([*argv, "--liggghts", "/opt/lig/bin/lmp"]).liggghts == "/opt/lig/bin/lmp"


def test_liggghts_from_option_environment_or_default(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(common.LIGGGHTS_ENV, raising=False)
    assert common.liggghts_executable(None) == "liggghts"
    monkeypatch.setenv(common.LIGGGHTS_ENV, "/site/liggghts-3.8/bin/lmp_auto")
    assert common.liggghts_executable(None) == "/site/liggghts-3.8/bin/lmp_auto"
    assert common.liggghts_executable("./lmp") == "./lmp"


def test_granmix_run_starts_the_engine_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """The real runner tries the executable named (here one that does not exist) and says so."""
    run_dir = tmp_path / "r"
    assert main(["render", "tiny", "-o", str(run_dir)]) == 0
    monkeypatch.setenv(common.LIGGGHTS_ENV, str(tmp_path / "from-env" / "liggghts"))
    assert main(["run", str(run_dir), "--no-progress"]) == 1
    assert f"cannot start '{tmp_path / 'from-env' / 'liggghts'}'" in capsys.readouterr().err
    assert main(["run", str(run_dir), "--no-progress", "--liggghts", str(tmp_path / "opt" / "lmp")]) == 1
    assert f"cannot start '{tmp_path / 'opt' / 'lmp'}'" in capsys.readouterr().err


def test_calibrate_and_accuracy_pass_the_engine_on(monkeypatch: pytest.MonkeyPatch) -> None:
    import granmix.studies.accuracy.runs as acc_runs
    import granmix.studies.calibration.runs as cal_runs

    seen: dict[str, Any] = {}

    def fake_run_cases(cfg: Any, workdir: Any, **kw: Any) -> list[dict[str, Any]]:
        seen["calibrate"] = kw
        return []

    def fake_simulate(study: Any, run: str, **kw: Any) -> dict[str, Any]:
        seen["accuracy"] = kw
        return {"simulated_time_s": 1.0, "wall_time_s": 1.0, "ranks": 1, "particles": 1}

    monkeypatch.setattr(cal_runs, "run_cases", fake_run_cases)
    monkeypatch.setattr(acc_runs, "simulate", fake_simulate)
    monkeypatch.setenv(common.LIGGGHTS_ENV, "lmp_env")
    monkeypatch.delenv(common.MPI_ENV, raising=False)
    assert main(["calibrate", "run", str(ROOT / "workflow/config/calibration.yaml"), "-w", "w"]) == 0
    assert seen["calibrate"]["liggghts"] == "lmp_env"
    study = str(ROOT / "workflow/config/accuracy.yaml")
    from granmix.studies.accuracy.study import load_study

    first = load_study(study).runs[0].id
    assert main(["accuracy", "simulate", study, first, "--liggghts", "lmp_opt"]) == 0
    assert seen["accuracy"]["liggghts"] == "lmp_opt" and seen["accuracy"]["root"] == "results"


# ----------------------------------------------------------------------------- messages


def test_an_error_names_its_command_once(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["design", "--R-d", "0.5", "--R-rho", "2"]) == 2
    assert capsys.readouterr().err == "granmix design: error: R_d = d_l/d_s must be >= 1; got 0.5\n"
    assert main(["design", "--R-d", "1.5"]) == 2
    assert capsys.readouterr().err == ("granmix design: error: give exactly two of --R-d, --R-rho, --c-l "
                                       "(got --R-d)\n")
    assert main(["predict", "--R-d", "1.5", "--R-rho", "2", "--c-l", "0.1", "--scene", "", "--L", "0.4"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("granmix predict: error: give --scene NAME") and err.count("predict") == 1
    assert main(["figure", "offset-map", "a", "--points", "p.csv", "-o", "x.png"]) == 2
    assert capsys.readouterr().err == "granmix figure offset-map: error: give run directories or --points, not both\n"


def test_a_missing_extra_is_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now fails as if not installed
    line = ("error: this command needs matplotlib, which is not installed: install granmix[plots] "
            "(pip install 'granmix[plots]')\n")
    for argv in (["figure", "equilibrium-map"], ["figure", "offset-map", "--c-l", "0.3"], ["plot", "equilibrium-map"]):
        assert main([*argv, "-o", str(tmp_path / "f.png")]) == 2
        err = capsys.readouterr().err
        assert err.endswith(f"granmix figure {argv[1]}: {line}") and "Traceback" not in err, err
        assert err.count("\n") == (2 if argv[0] == "plot" else 1)
    assert not (tmp_path / "f.png").exists()


def test_a_missing_extra_anywhere_is_one_line(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import granmix.cli.workflow as wf

    def needs_pyvista(args: argparse.Namespace) -> int:
        raise ModuleNotFoundError("No module named 'pyvista'", name="pyvista")

    monkeypatch.setattr(wf, "_cases", needs_pyvista)
    assert main(["cases", "any.yaml"]) == 2
    assert capsys.readouterr().err == ("granmix cases: error: this command needs pyvista, which is not installed: "
                                       "install granmix[render] (pip install 'granmix[render]')\n")

    def needs_other(args: argparse.Namespace) -> int:
        raise ModuleNotFoundError("No module named 'nothing_granmix_knows'", name="nothing_granmix_knows")

    monkeypatch.setattr(wf, "_cases", needs_other)
    assert main(["cases", "any.yaml"]) == 4  # not an extra: a bug


def test_one_version_source() -> None:
    from importlib.metadata import version

    text = (ROOT / "pyproject.toml").read_text()
    assert 'dynamic = ["version"]' in text and "\nversion =" not in text
    assert '[tool.hatch.version]\npath = "granmix/__init__.py"' in text
    assert version("granmix") == granmix.__version__
