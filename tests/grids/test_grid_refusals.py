"""Grids refuse at load what would fail later: empty series, unknown point fields, mixed feeds, bad numbers."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from granmix.cli import main
from granmix.core.errors import ConfigError
from granmix.grids.cases import load_grid


def grid(*series: dict, **fields: object) -> dict:
    data: dict = {"grid": "g", "scene": "tiny",
                  "series": list(series) or [{"name": "s", "product": {"species.R_rho": [1, 2]}}]}
    data.update(fields)
    return data


def write(tmp_path: Path, data: dict | str, name: str = "grid.yaml") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return path


def refusal(tmp_path: Path, data: dict | str) -> str:
    path = write(tmp_path, data)
    with pytest.raises(ConfigError) as err:
        load_grid(path)
    text = str(err.value)
    assert text.startswith(f"{path}: "), text
    return text


# ----------------------------------------------------------------------------- empty series


@pytest.mark.parametrize("entry", [
    {"name": "empty", "points": []},
    {"name": "empty", "product": {}},
    {"name": "empty", "points": [], "product": {}},
])
def test_a_series_without_cases_is_refused_naming_it(tmp_path: Path, entry: dict) -> None:
    text = refusal(tmp_path, grid({"name": "ok", "points": [{"species.R_rho": 2}]}, entry))
    assert "series[1] (empty)" in text and "yields no case" in text, text


def test_a_series_naming_neither_points_nor_product_is_refused_naming_it(tmp_path: Path) -> None:
    text = refusal(tmp_path, grid({"name": "bare"}))
    assert "series[0] (bare)" in text and "yields no case" in text, text


# ----------------------------------------------------------------------------- unknown fields


@pytest.mark.parametrize("field, suggestion", [
    ("species.R_density", "species.R_rho"), ("speciess.R_d", "species.R_d"), ("feed.cl", "feed.c_l"),
    ("species.R_rh", "species.R_rho"), ("run.seeds", "run.seed"),
])
@pytest.mark.parametrize("where", ["points", "product", "snapshots"])
def test_an_unknown_point_field_gets_a_suggestion(tmp_path: Path, field: str, suggestion: str, where: str) -> None:
    entry: dict = {"name": "s", "points": [{"species.R_rho": 2}]}
    if where == "points":
        entry["points"].append({field: 1.5})
        at = "series[0] (s).points[1]"
    elif where == "product":
        entry["product"] = {field: [1.5]}
        at = "series[0] (s).product"
    else:
        entry["snapshots"] = [{field: 1.5}]
        at = "series[0] (s).snapshots[0]"
    text = refusal(tmp_path, grid(entry))
    assert f"{at}: unknown field '{field}'; did you mean '{suggestion}'?" in text, text
    assert "does not match" not in text


def test_an_unknown_field_without_a_close_match_lists_the_sections(tmp_path: Path) -> None:
    text = refusal(tmp_path, grid({"name": "s", "points": [{"zzz.qqq": 1}]}))
    assert "unknown field 'zzz.qqq'" in text and "did you mean" not in text and "species.R_rho" in text


def test_chute_grids_check_against_the_chute_fields(tmp_path: Path) -> None:
    chute = write(tmp_path, "mixture: {c_l: 0.5}\n", "chute.yaml")
    text = refusal(tmp_path, grid({"name": "s", "points": [{"mixture.cl": 0.3}]}, scene_type="chute", scene=str(chute)))
    assert "unknown field 'mixture.cl'; did you mean 'mixture.c_l'?" in text


# ----------------------------------------------------------------------------- one feed per series


def test_a_series_with_several_feeds_is_refused_with_the_remedy(tmp_path: Path) -> None:
    text = refusal(tmp_path, grid({"name": "mixed", "product": {"feed.c_l": [0.1, 0.3], "species.R_rho": [1, 2]}}))
    assert "series[0] (mixed)" in text and "feed.c_l = 0.1, 0.3" in text, text
    assert "one offset map per series" in text and "one series per feed" in text, text


def test_feeds_from_overrides_and_points_count(tmp_path: Path) -> None:
    text = refusal(tmp_path, grid({"name": "m", "overrides": {"feed": {"c_l": 0.2}},
                                   "points": [{"species.R_rho": 2}, {"species.R_rho": 3, "feed.c_l": 0.4}]}))
    assert "feed.c_l = 0.2, 0.4" in text
    g = load_grid(grid({"name": "a", "overrides": {"feed": {"c_l": 0.2}}, "points": [{"species.R_rho": 2}]},
                       {"name": "b", "points": [{"species.R_rho": 2, "feed.c_l": 0.4}]}))
    assert [s.feed() for s in g.series] == [0.2, 0.4]


def test_the_offset_map_figure_keeps_its_own_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from granmix.grids.cases import case_id
    from granmix.scenes.layering import load_scene
    import json

    dirs = []
    for c_l in (0.1, 0.3):
        scene = load_scene("tiny", {"feed": {"c_l": c_l}})
        d = tmp_path / case_id(scene)
        d.mkdir()
        (d / "case.json").write_text(json.dumps({"id": case_id(scene), "scene": scene, "params": {}}))
        (d / "run.json").write_text(json.dumps({"wall_time_s": 1, "ranks": 1, "particles": 1, "simulated_time_s": 1}))
        (d / "metrics.json").write_text(json.dumps({"xbar_l": 0.5, "offset": 0.0, "xbar_l_se": 0.01,
                                                    "deposit": {"n_particles": 1}, "selection": {}}))
        dirs.append(str(d))
    assert main(["figure", "offset-map", *dirs, "-o", str(tmp_path / "m.png")]) == 2
    assert "an offset map shows one feed" in capsys.readouterr().err


# ----------------------------------------------------------------------------- numbers in grids


@pytest.mark.parametrize("spelling, shown", [(".nan", "nan"), (".inf", "inf"), ("-.inf", "-inf")])
@pytest.mark.parametrize("field", ["species.R_d", "feed.c_l", "run.duration"])
def test_non_finite_values_in_points_are_refused(tmp_path: Path, spelling: str, shown: str, field: str) -> None:
    text = refusal(tmp_path, f"grid: g\nscene: tiny\nseries:\n  - name: s\n    points:\n      - {{{field}: {spelling}}}\n")
    assert f"series[0].points[0].{field} = {shown}: must be a finite number" in text, text


def test_non_finite_values_in_product_and_overrides_are_refused(tmp_path: Path) -> None:
    text = refusal(tmp_path, "grid: g\nscene: tiny\nseries:\n  - name: s\n    product: {species.R_rho: [1, .nan]}\n")
    assert "series[0].product.species.R_rho[1] = nan: must be a finite number" in text
    text = refusal(tmp_path, "grid: g\nscene: tiny\noverrides: {feed: {q: .inf}}\nseries:\n"
                             "  - name: s\n    points: [{species.R_rho: 2}]\n")
    assert "overrides.feed.q = inf: must be a finite number" in text


def test_non_finite_values_in_a_mapping_are_refused() -> None:
    with pytest.raises(ConfigError, match=r"series\[0\].points\[0\].species.R_d = nan: must be a finite number"):
        load_grid(grid({"name": "s", "points": [{"species.R_d": math.nan}]}), label="g.yaml")


@pytest.mark.parametrize("where", ["points", "product", "overrides"])
def test_an_integral_float_seed_in_a_grid_is_an_integer(tmp_path: Path, where: str) -> None:
    entry: dict = {"name": "s"}
    if where == "points":
        entry["points"] = [{"run.seed": 12.0}]
    elif where == "product":
        entry["product"] = {"run.seed": [12.0]}
    else:
        entry.update(overrides={"run": {"seed": 12.0}}, points=[{"species.R_rho": 1}])
    g = load_grid(write(tmp_path, grid(entry)))
    (case,) = g.series[0].cases
    assert type(case.get("run.seed")) is int and case.get("run.seed") == 12
    assert all(not isinstance(v, float) for k, v in case.params.items() if k == "run.seed")
    same = load_grid(grid({"name": "s", "points": [{"run.seed": 12}]}) if where != "overrides"
                     else grid({"name": "s", "overrides": {"run": {"seed": 12}}, "points": [{"species.R_rho": 1}]}))
    assert same.series[0].ids == g.series[0].ids
    out = tmp_path / "c"
    assert main(["case", case.scene_json(), "--id", case.id, "-o", str(out)]) == 0


def test_a_fractional_seed_in_a_grid_is_refused(tmp_path: Path) -> None:
    text = refusal(tmp_path, grid({"name": "s", "points": [{"run.seed": 12.5}]}))
    assert "run.seed = 12.5: must be an integer" in text


def test_an_integral_float_rank_count_is_an_integer(tmp_path: Path) -> None:
    g = load_grid(write(tmp_path, grid(ranks=2.0)))
    assert type(g.ranks) is int and g.ranks == 2
    assert "ranks = 2.5: must be an integer" in refusal(tmp_path, grid(ranks=2.5))


def test_yaml_1_2_numbers_in_a_grid_are_numbers(tmp_path: Path) -> None:
    path = write(tmp_path, "grid: g\nscene: tiny\noverrides: {contacts: {t_c: 4e-4}}\nseries:\n"
                           "  - name: s\n    points: [{species.R_rho: 2, contacts.restitution: 2.5e-1}]\n")
    (case,) = load_grid(path).series[0].cases
    assert case.get("contacts.t_c") == 4e-4 and case.get("contacts.restitution") == 0.25


def test_a_duplicate_key_in_a_grid_is_refused(tmp_path: Path) -> None:
    text = refusal(tmp_path, "grid: g\nscene: tiny\nseries:\n  - name: s\n    points:\n      - {species.R_rho: 2}\n"
                             "    points:\n      - {species.R_rho: 3}\n")
    assert "line 7: duplicate key 'points' (first at line 5)" in text


def test_an_inverted_equilibrium_map_range_is_refused(tmp_path: Path) -> None:
    text = refusal(tmp_path, grid(equilibrium_map={"R_rho_range": [5, 2]}))
    assert "equilibrium_map.R_rho_range = [5, 2]: must be [min, max] with min < max" in text


def test_the_cases_command_refuses_an_empty_series(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, grid({"name": "none", "points": []}))
    assert main(["cases", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "series[0] (none)" in err and "Traceback" not in err
