"""Bad scene input through the command line: one line naming file and field, exit code 2, nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from granmix.cli import main
from granmix.core.errors import ConfigError
from granmix.scenes.chute import load_chute
from granmix.scenes.layering import load_scene

NAN_FIELDS = ["species.R_d", "geometry.width", "geometry.gap", "geometry.bottom_angle", "feed.q",
              "contacts.friction", "run.duration", "feed.c_l", "contacts.t_c", "species.R_rho"]


def scene_file(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def render(tmp_path: Path, capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, Path]:
    out = tmp_path / "out"
    code = main(["render", *args, "-o", str(out)])
    return code, capsys.readouterr().err, out


def refused(code: int, err: str, out: Path, *parts: str) -> None:
    assert code == 2, err
    assert err.startswith("granmix render: error:") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for part in parts:
        assert part in err, err
    assert not out.exists()


@pytest.mark.parametrize("field", NAN_FIELDS)
@pytest.mark.parametrize("spelling", [".nan", ".inf", "-.inf"])
def test_non_finite_values_are_refused_before_anything_is_written(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], field: str, spelling: str) -> None:
    section, key = field.split(".")
    path = scene_file(tmp_path, f"preset: tiny\n{section}:\n  {key}: {spelling}\n")
    code, err, out = render(tmp_path, capsys, str(path))
    value = {".nan": "nan", ".inf": "inf", "-.inf": "-inf"}[spelling]
    refused(code, err, out, f"{path}: {field} = {value}: must be a finite number")


@pytest.mark.parametrize("field", ["species.R_d", "run.duration", "feed.c_l"])
def test_non_finite_values_from_set_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str], field: str) -> None:
    code, err, out = render(tmp_path, capsys, "tiny", "--set", f"{field}=.nan")
    refused(code, err, out, f"{field} = nan: must be a finite number")


def test_an_integral_float_seed_is_an_integer(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = scene_file(tmp_path, "preset: tiny\nrun: {seed: 12.0, steps_per_collision: 20.0}\n")
    scene = load_scene(path)
    assert type(scene["run"]["seed"]) is int and scene["run"]["seed"] == 12
    assert type(scene["run"]["steps_per_collision"]) is int
    assert load_scene("tiny", {"run": {"seed": 12.0}}) == load_scene("tiny", {"run": {"seed": 12}})
    code, err, out = render(tmp_path, capsys, str(path))
    assert code == 0, err
    doc = json.loads((out / "scene.json").read_text())
    assert type(doc["scene"]["run"]["seed"]) is int


def test_an_integral_float_seed_from_set_is_an_integer(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, err, out = render(tmp_path, capsys, "tiny", "--set", "run.seed=12.0")
    assert code == 0, err
    assert json.loads((out / "scene.json").read_text())["scene"]["run"]["seed"] == 12


def test_a_fractional_seed_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = scene_file(tmp_path, "preset: tiny\nrun: {seed: 12.5}\n")
    code, err, out = render(tmp_path, capsys, str(path))
    refused(code, err, out, f"{path}: run.seed = 12.5: must be an integer")


@pytest.mark.parametrize("spelling", ["5e-4", "-5e-4", "5E-4", "+5.0e-4"])
def test_yaml_1_2_numbers_are_numbers_in_a_scene_file(tmp_path: Path, spelling: str) -> None:
    path = scene_file(tmp_path, f"preset: tiny\ncontacts: {{t_c: {spelling}}}\n")
    if spelling.startswith("-"):
        with pytest.raises(ConfigError, match=r"contacts.t_c = -0.0005: must be > 0"):
            load_scene(path)
    else:
        assert load_scene(path)["contacts"]["t_c"] == 5e-4


def test_yaml_1_2_numbers_are_numbers_in_set(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, err, out = render(tmp_path, capsys, "tiny", "--set", "contacts.t_c=4e-4")
    assert code == 0, err
    assert json.loads((out / "scene.json").read_text())["scene"]["contacts"]["t_c"] == 4e-4


def test_a_duplicate_key_is_refused_with_its_lines(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = scene_file(tmp_path, "preset: tiny\nspecies:\n  R_rho: 2\n  R_rho: 3\n")
    code, err, out = render(tmp_path, capsys, str(path))
    refused(code, err, out, f"{path}: line 4: duplicate key 'R_rho' (first at line 3)")


@pytest.mark.parametrize("text", ["", "# nothing here\n", "\n\n", "---\n", "{}\n"])
def test_an_empty_scene_file_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str) -> None:
    path = scene_file(tmp_path, text)
    code, err, out = render(tmp_path, capsys, str(path))
    refused(code, err, out, f"{path}: the scene file names no field; to render a preset say so: `granmix render paper`")


@pytest.mark.parametrize("text", ["", "# a chute\n"])
def test_an_empty_chute_file_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str) -> None:
    path = scene_file(tmp_path, text, "chute.yaml")
    with pytest.raises(ConfigError, match=r"chute.yaml: the scene file names no field"):
        load_chute(path)
    out = tmp_path / "case"
    assert main(["case", str(path), "--scene-type", "chute", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "the scene file names no field" in err and "Traceback" not in err and not out.exists()
    assert load_chute({})["name"] == "chute"  # a parsed, empty mapping (a calibration's scene:) is all defaults


def test_nan_in_a_chute_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"^<dict>: mixture.c_l = nan: must be a finite number$"):
        load_chute({"mixture": {"c_l": float("nan")}})


def test_nan_in_a_json_scene_of_granmix_case_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "case"
    assert main(["case", '{"preset": "tiny", "feed": {"q": NaN}}', "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "feed.q = nan: must be a finite number" in err and not out.exists()


def test_a_misspelt_preset_gets_a_suggestion(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, err, out = render(tmp_path, capsys, "papre")
    refused(code, err, out, "papre: no such file, and not a preset (paper, demo, tiny); did you mean 'paper'?")


def test_a_yaml_syntax_error_is_one_line_with_its_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = scene_file(tmp_path, "preset: tiny\nspecies:\n  R_d: [1.5\n")
    code, err, out = render(tmp_path, capsys, str(path))
    refused(code, err, out, f"{path}: line ", "not valid YAML")
