"""The schema door: YAML reading (1.2 numbers, duplicate keys) and number validation (finite, integer, range)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from granmix.core.errors import ConfigError
from granmix.core.schema import Loader, check_finite, dotted_fields, parse_value, read_yaml, validate


def _yaml(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ----------------------------------------------------------------------------- YAML numbers


@pytest.mark.parametrize("text, value", [
    ("5e-4", 5e-4), ("-5e-4", -5e-4), ("1E3", 1000.0), (".5", 0.5), ("+1.5e+2", 150.0), ("-.5", -0.5),
    ("1.5e3", 1500.0), ("5.", 5.0), ("0.0005", 5e-4), ("1_000.5", 1000.5), ("2.5e-3", 2.5e-3),
])
def test_yaml_1_2_float_spellings_are_numbers(tmp_path: Path, text: str, value: float) -> None:
    data = read_yaml(_yaml(tmp_path, f"x: {text}\n"))
    assert isinstance(data["x"], float) and data["x"] == value
    assert parse_value(text, source="--set x") == value


@pytest.mark.parametrize("text, value", [("12", 12), ("-3", -3), ("0", 0), ("true", True), ("null", None),
                                         ("paper", "paper"), ("1e", "1e"), ("e5", "e5"), ("2002-12-14", None)])
def test_other_scalars_keep_their_yaml_meaning(tmp_path: Path, text: str, value: object) -> None:
    got = read_yaml(_yaml(tmp_path, f"x: {text}\n"))["x"]
    if text == "2002-12-14":
        assert not isinstance(got, (float, str))  # a date, as YAML says
    else:
        assert got == value and type(got) is type(value)


def test_nan_and_inf_parse_as_yaml_says(tmp_path: Path) -> None:
    data = read_yaml(_yaml(tmp_path, "a: .nan\nb: .inf\nc: -.inf\nd: .NaN\n"))
    assert math.isnan(data["a"]) and data["b"] == math.inf and data["c"] == -math.inf and math.isnan(data["d"])


def test_the_loader_is_a_safe_loader() -> None:
    import yaml

    assert issubclass(Loader, yaml.SafeLoader)
    assert yaml.load("t_c: 5e-4", Loader=Loader) == {"t_c": 5e-4}
    assert yaml.safe_load("t_c: 5e-4") == {"t_c": "5e-4"}  # PyYAML's own resolver is left alone
    with pytest.raises(yaml.YAMLError):
        yaml.load("!!python/object:os.system {}", Loader=Loader)


# ----------------------------------------------------------------------------- duplicate keys


def test_duplicate_keys_are_refused_with_both_lines(tmp_path: Path) -> None:
    path = _yaml(tmp_path, "species:\n  R_d: 1.5\n\n  R_d: 2\n")
    with pytest.raises(ConfigError) as err:
        read_yaml(path)
    assert str(err.value) == f"{path}: line 4: duplicate key 'R_d' (first at line 2)"


def test_duplicate_top_level_and_flow_keys_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"line 3: duplicate key 'run' \(first at line 1\)"):
        read_yaml(_yaml(tmp_path, "run: {seed: 1}\nfeed: {}\nrun: {seed: 2}\n"))
    with pytest.raises(ConfigError, match=r"line 1: duplicate key 'a' \(first at line 1\)"):
        read_yaml(_yaml(tmp_path, "x: {a: 1, a: 2}\n"))


def test_merge_keys_may_be_overridden(tmp_path: Path) -> None:
    data = read_yaml(_yaml(tmp_path, "base: &b {seed: 1, duration: 2}\nrun:\n  <<: *b\n  seed: 3\n"))
    assert data["run"] == {"seed": 3, "duration": 2}


def test_parse_value_refuses_a_duplicate_inside_a_flow_mapping() -> None:
    with pytest.raises(ConfigError, match=r"--set species: line 1: duplicate key 'R_d'"):
        parse_value("{R_d: 1, R_d: 2}", source="--set species")


# ----------------------------------------------------------------------------- numbers


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_refused(value: float) -> None:
    with pytest.raises(ConfigError) as err:
        validate({"species": {"R_d": value}}, "scene", source="s.yaml")
    assert str(err.value) == f"s.yaml: species.R_d = {value!r}: must be a finite number"


def test_non_finite_in_lists_names_the_index() -> None:
    with pytest.raises(ConfigError, match=r"^c.yaml: fit.R_d\[1\] = nan: must be a finite number$"):
        check_finite({"fit": {"R_d": [1.0, math.nan]}}, source="c.yaml")


def test_an_integral_float_is_an_integer_in_the_result() -> None:
    data = {"run": {"seed": 12.0, "steps_per_collision": 20.0, "duration": 2.0}}
    out = validate(data, "scene", source="s.yaml")
    assert out == {"run": {"seed": 12, "steps_per_collision": 20, "duration": 2.0}}
    assert type(out["run"]["seed"]) is int and type(out["run"]["steps_per_collision"]) is int
    assert type(out["run"]["duration"]) is float  # a number field keeps what was written
    assert type(data["run"]["seed"]) is float  # the input is not modified


def test_integers_inside_arrays_are_converted() -> None:
    config = read_yaml(Path(__file__).resolve().parents[2] / "workflow" / "config" / "calibration-quick.yaml")
    config["seeds"] = [float(s) for s in config["seeds"]]
    out = validate(config, "calibration", source="c.yaml")
    assert out["seeds"] == [int(s) for s in config["seeds"]] and all(type(s) is int for s in out["seeds"])


def test_a_non_integral_float_is_refused_saying_an_integer_is_wanted() -> None:
    with pytest.raises(ConfigError) as err:
        validate({"run": {"seed": 12.5}}, "scene", source="s.yaml")
    assert str(err.value) == "s.yaml: run.seed = 12.5: must be an integer (type integer: a whole number such as 12)"


def test_range_is_checked_after_the_conversion() -> None:
    with pytest.raises(ConfigError, match=r"^s.yaml: run.steps_per_collision = 2000: must be <= 1000$"):
        validate({"run": {"steps_per_collision": 2000.0}}, "scene", source="s.yaml")


def test_a_string_in_yaml_1_1_float_spelling_is_explained() -> None:
    with pytest.raises(ConfigError) as err:
        validate({"contacts": {"t_c": "5e-4"}}, "scene", source="grid.yaml")
    msg = str(err.value)
    assert msg.startswith("grid.yaml: contacts.t_c = '5e-4': must be of type number, not str")
    assert "YAML 1.1" in msg and "5.0e-4" in msg


def test_unknown_keys_get_a_suggestion() -> None:
    with pytest.raises(ConfigError) as err:
        validate({"species": {"R_density": 2}}, "scene", source="s.yaml")
    assert "unknown key(s) 'R_density' at species (did you mean 'R_rho'?); allowed keys are: " in str(err.value)


def test_dotted_fields_of_a_schema() -> None:
    fields = dotted_fields("scene")
    assert "species.R_rho" in fields and "run.seed" in fields and "feed.c_l" in fields
    assert "species" not in fields and "name" in fields
    assert "mixture.c_l" in dotted_fields("chute")


# ----------------------------------------------------------------------------- coefficient files


SHIPPED = Path(__file__).resolve().parents[2] / "granmix" / "data" / "coefficients" / "granmix-chute-v2.yaml"


@pytest.mark.parametrize("old, new, message", [
    ("  mass_ratio: 62.5\n", "  mass_ratio: .nan\n", "validity.mass_ratio = nan: must be a finite number"),
    ("  - 1.25\n", "  - .nan\n", r"validity.R_d\[0\] = nan: must be a finite number"),
    ("  - 3.0\n", "  - .inf\n", None),  # no upper bound of R_d: allowed
])
def test_coefficient_files_go_through_the_finite_check(tmp_path: Path, old: str, new: str, message: str | None) -> None:
    from granmix.model.coefficients import load_coefficients

    text = SHIPPED.read_text()
    assert old in text
    path = _yaml(tmp_path, text.replace(old, new, 1), "set.yaml")
    if message is None:
        assert load_coefficients(path).validity.R_d[1] == math.inf
    else:
        with pytest.raises(ConfigError, match=f"^{path}: {message}"):
            load_coefficients(path)


def test_coefficient_files_read_yaml_1_2_numbers_and_refuse_duplicates(tmp_path: Path) -> None:
    from granmix.model.coefficients import load_coefficients

    text = SHIPPED.read_text().replace("  mass_ratio: 62.5\n", "  mass_ratio: 6.25e1\n", 1)
    assert load_coefficients(_yaml(tmp_path, text, "a.yaml")).validity.mass_ratio == 62.5
    text = SHIPPED.read_text().replace("  mass_ratio: 62.5\n", "  mass_ratio: 62.5\n  mass_ratio: 70\n", 1)
    with pytest.raises(ConfigError, match=r"b.yaml: line \d+: duplicate key 'mass_ratio' \(first at line \d+\)"):
        load_coefficients(_yaml(tmp_path, text, "b.yaml"))
