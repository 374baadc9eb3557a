"""Grids and cases: expansion, stable ids, early and precise refusal, case directories, cost, summary."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from granmix.core.ids import ID_LENGTH
from granmix.grids.cases import case_id, load_grid, read_case, write_case
from granmix.scenes.cost import estimate_cost
from granmix.cli import main
from granmix.scenes.layering import load_scene
from granmix.core.errors import ConfigError
from granmix.core.constants import MIXED_BAND
from granmix.grids.summary import RESULT_COLUMNS, collect, write_summary

REPO = Path(__file__).resolve().parents[2]
CONFIGS = REPO / "workflow" / "config"


def grid(**fields: object) -> dict:
    base: dict = {"grid": "g", "scene": "tiny",
                  "series": [{"name": "s", "product": {"species.R_rho": [1, 2], "species.R_d": [1.25, 1.5]}}]}
    base.update(fields)
    return base


def write(tmp_path: Path, data: dict, name: str = "grid.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


# ----------------------------------------------------------------------------- shipped grids


@pytest.mark.parametrize("name, n, series", [("test", 3, {"feed-0.1": 3}), ("demo", 8, {"feed-0.1": 8}),
                                              ("paper", 62, {"feed-0.1": 30, "feed-0.6": 32})])
def test_shipped_grids_load(name: str, n: int, series: dict) -> None:
    g = load_grid(CONFIGS / f"{name}.yaml")
    assert g.name == name and len(g.cases) == n
    assert {s.name: len(s.cases) for s in g.series} == series
    for s in g.series:
        assert s.feed() is not None and s.snapshots
        assert set(s.snapshots) <= set(s.ids)
    for c in g.cases.values():
        assert 1.0 <= c.get("species.R_d") and 0 < c.get("species.R_rho")


def test_paper_grid_spans_the_requested_plane() -> None:
    g = load_grid(CONFIGS / "paper.yaml")
    feeds = {s.name: s.feed() for s in g.series}
    assert feeds == {"feed-0.1": 0.1, "feed-0.6": 0.6}
    rd = [c.get("species.R_d") for c in g.cases.values()]
    rr = [c.get("species.R_rho") for c in g.cases.values()]
    assert min(rd) == 1.25 and max(rd) == 3
    assert min(rr) >= 1 and max(rr) <= 5
    assert all(c.get("geometry.width") == 0.4 for c in g.cases.values())


# ----------------------------------------------------------------------------- ids


def test_ids_are_short_hashes_of_the_resolved_scene() -> None:
    g = load_grid(grid())
    ids = [c.id for c in g.series[0].cases]
    assert len(set(ids)) == 4 and all(len(i) == ID_LENGTH and int(i, 16) >= 0 for i in ids)
    for c in g.series[0].cases:
        assert c.id == case_id(load_scene("tiny", {"species": {"R_rho": c.get("species.R_rho"), "R_d": c.get("species.R_d")}}))


def test_id_ignores_spelling_and_labels() -> None:
    a = load_scene("tiny", {"species": {"R_rho": 2}})
    b = load_scene("tiny", {"species": {"R_rho": 2.0}})
    c = dict(load_scene("tiny", {"species": {"R_rho": 2}}), name="another-label")
    assert case_id(a) == case_id(b) == case_id(c)
    assert case_id(a) != case_id(load_scene("tiny", {"species": {"R_rho": 2.01}}))


def test_growing_a_grid_keeps_the_old_ids() -> None:
    small = load_grid(grid())
    grown = grid(series=[{"name": "s", "product": {"species.R_rho": [1, 2, 3], "species.R_d": [1.25, 1.5]}},
                         {"name": "t", "points": [{"species.R_d": 1.5, "species.R_rho": 2}]}])
    big = load_grid(grown)
    assert set(small.cases) < set(big.cases)
    assert len(big.cases) == 6  # the point of series t is a case of series s: run once
    assert big.series[1].ids[0] in small.cases


def test_overrides_layer_grid_then_series_then_point() -> None:
    # A series has one feed (its offset map shows one, tests/grids/test_grid_refusals.py), so a
    # point's feed.c_l overrides the series' in a series of its own.
    g = load_grid(grid(overrides={"run": {"duration": 0.5}, "feed": {"c_l": 0.2}, "contacts": {"friction": 0.4}},
                       series=[{"name": "s", "overrides": {"feed": {"c_l": 0.3}, "contacts": {"friction": 0.3}},
                                "points": [{"species.R_rho": 2}, {"species.R_rho": 2, "contacts.friction": 0.6}]},
                               {"name": "t", "overrides": {"feed": {"c_l": 0.3}},
                                "points": [{"species.R_rho": 2, "feed.c_l": 0.4}]}]))
    a, b = g.series[0].cases
    (c,) = g.series[1].cases
    assert a.get("run.duration") == 0.5 and a.get("feed.c_l") == 0.3 and c.get("feed.c_l") == 0.4
    assert a.get("contacts.friction") == 0.3 and b.get("contacts.friction") == 0.6
    assert g.series[0].feed() == 0.3 and g.series[1].feed() == 0.4


# ----------------------------------------------------------------------------- refusal


BAD = [
    (grid(colour="red"), ["unknown key(s) 'colour' at top level", "grid.yaml"]),
    (grid(ranks=0), ["ranks = 0", ">= 1"]),
    (grid(mpi=""), ["mpi"]),
    (grid(series=[]), ["series"]),
    (grid(series=[{"name": "s"}]), ["series[0] (s)", "yields no case"]),
    (grid(series=[{"name": "s", "product": {"species.R_rho": [1]}, "colour": 1}]), ["unknown key(s) 'colour' at series[0]"]),
    (grid(series=[{"name": "s", "product": {"species.R_rh": [1]}}]),
     ["series[0] (s).product", "unknown field 'species.R_rh'; did you mean 'species.R_rho'?"]),
    (grid(series=[{"name": "s", "product": {"spices.R_rho": [1]}}]),
     ["series[0] (s).product", "unknown field 'spices.R_rho'; did you mean 'species.R_rho'?"]),
    (grid(series=[{"name": "s", "points": [{"species.R_rho": 1}, {"species.R_d": 0.8}]}]),
     ["series[0] (s) case 1 (species.R_d = 0.8)", "species.R_d = 0.8: must be >= 1"]),
    (grid(series=[{"name": "s", "product": {"species.R_rho": [1, -2]}}]), ["species.R_rho = -2", "must be >= 0.1"]),
    (grid(series=[{"name": "s", "product": {"species.R_d": [2.5]}}]), ["case 0 (species.R_d = 2.5)", "geometry.gap"]),
    (grid(overrides={"run": {"durations": 1}}), ["overrides", "unknown key(s) 'durations' at run"]),
    (grid(series=[{"name": "s", "points": [{"species.R_rho": 1}]}, {"name": "s", "points": [{"species.R_rho": 2}]}]),
     ["series[1] (s)", "used by an earlier series"]),
    (grid(series=[{"name": "s", "points": [{"species.R_rho": 1}], "snapshots": [{"species.R_rho": 3}]}]),
     ["snapshots[0] (species.R_rho = 3) matches 0 cases"]),
    (grid(coefficients="nowhere/set.yaml"), ["coefficients = 'nowhere/set.yaml': no such file"]),
    (grid(scene="no-such-scene.yaml"), ["no-such-scene.yaml: no such file"]),
]


@pytest.mark.parametrize("data, parts", BAD)
def test_bad_grids_are_refused_naming_file_and_field(tmp_path: Path, data: dict, parts: list[str]) -> None:
    path = write(tmp_path, data)
    with pytest.raises(ConfigError) as err:
        load_grid(path)
    text = str(err.value)
    assert text.startswith(str(path)), text
    for part in parts:
        assert part in text, text


def test_invalid_coefficient_file_is_refused(tmp_path: Path) -> None:
    bad = tmp_path / "set.yaml"
    bad.write_text("format: something-else\n")
    with pytest.raises(ConfigError, match=r"coefficients = '.*set.yaml'"):
        load_grid(grid(coefficients=str(bad)), label="grid.yaml")


def test_cases_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["cases", str(CONFIGS / "test.yaml"), "--ids"]) == 0
    ids = capsys.readouterr().out.split()
    assert ids == list(load_grid(CONFIGS / "test.yaml").cases)
    path = write(tmp_path, grid(series=[{"name": "s", "product": {"species.R_rho": [30]}}]))
    assert main(["cases", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "species.R_rho = 30: must be <=" in err


# ----------------------------------------------------------------------------- case directories


def test_write_case_records_the_scene_and_renders(tmp_path: Path) -> None:
    scene = load_scene("tiny", {"species": {"R_rho": 2}})
    out = write_case(scene, tmp_path / "c", expect_id=case_id(scene))
    record = read_case(out)
    assert record["id"] == case_id(scene) and record["scene"] == scene
    assert record["params"] == {"species.R_d": 1.5, "species.R_rho": 2, "feed.c_l": 0.1}
    for name in ("in.liggghts", "scene.json", "scene.yaml", "meshes/bottom.stl"):
        assert (out / name).is_file()
    with pytest.raises(ConfigError, match="resolves to case id"):
        write_case(scene, tmp_path / "d", expect_id="0123456789")
    assert not (tmp_path / "d" / "case.json").exists()


def test_case_command_takes_the_scene_as_json(tmp_path: Path) -> None:
    g = load_grid(CONFIGS / "test.yaml")
    c = next(iter(g.cases.values()))
    assert main(["case", c.scene_json(), "--id", c.id, "-o", str(tmp_path / c.id)]) == 0
    assert read_case(tmp_path / c.id)["id"] == c.id


# ----------------------------------------------------------------------------- cost


def test_cost_follows_the_formula() -> None:
    tiny = load_scene("tiny")
    c1 = estimate_cost(tiny, ranks=1)
    volume = 0.6 * 0.002 * 0.007 * 0.6  # phi q T duration, m^3
    v_s, v_l = 3.141592653589793 / 6 * 0.002**3, 3.141592653589793 / 6 * 0.003**3
    assert c1.particles == round(volume * (0.1 / v_l + 0.9 / v_s))
    assert c1.steps == 24000
    assert c1.core_seconds == pytest.approx(0.5 * c1.particles * c1.steps / 5e6)
    c4 = estimate_cost(tiny, ranks=4)
    assert c4.mem_mb > c1.mem_mb
    plain = load_scene("paper", {"run": {"retire": {"interval": None}}})
    paper = estimate_cost(plain, ranks=8)
    assert 1e5 < paper.particles < 3e5 and paper.steps == 1_600_000
    assert estimate_cost(plain, ranks=8, attempt=2).runtime_min > paper.runtime_min
    assert estimate_cost(plain, ranks=1).runtime_min > paper.runtime_min
    # the preset retires its buried deposit: it holds a fraction of the particles and costs less
    retiring = estimate_cost(load_scene("paper"), ranks=8)
    assert retiring.particles < 0.3 * paper.particles and retiring.core_seconds < 0.5 * paper.core_seconds


# ----------------------------------------------------------------------------- summary


def fake_case(root: Path, R_rho: float, offset: float, se: float = 0.01) -> Path:
    scene = load_scene("tiny", {"species": {"R_rho": R_rho}})
    d = root / case_id(scene)
    d.mkdir(parents=True)
    (d / "case.json").write_text(json.dumps({"id": case_id(scene), "scene": scene, "params": {}}))
    (d / "run.json").write_text(json.dumps({"wall_time_s": 12.5, "ranks": 2, "particles": 1100, "simulated_time_s": 0.6}))
    (d / "metrics.json").write_text(json.dumps({
        "xbar_l": 0.5 + offset, "offset": offset, "xbar_l_se": se, "deposit": {"n_particles": 500},
        "selection": {"t_start_s": 0.2, "t_end_s": 0.6}}))
    return d


def test_summary_has_one_row_per_case_with_class(tmp_path: Path) -> None:
    cases = ((1, 0.2, 0.01), (2, 0.0, 0.005), (3, -MIXED_BAND - 0.001, 0.01), (4, -0.2, 0.01))
    dirs = [fake_case(tmp_path, r, off, se) for r, off, se in cases]
    table = write_summary(dirs, tmp_path / "out" / "summary.csv")
    assert list(table.columns) == ["id", "R_d", "R_rho", "c_l", *RESULT_COLUMNS]
    # The class is claimed only where two standard errors allow it (granmix.core.classify).
    assert list(table["class"]) == ["rising", "mixed", "undecided (leans sinking)", "sinking"]
    assert list(table["R_rho"]) == [1, 2, 3, 4]
    assert table["particles"].tolist() == [1100] * 4 and table["wall_time_s"].tolist() == [12.5] * 4
    back = collect(dirs)
    assert back.equals(table)
    assert (tmp_path / "out" / "summary.csv").read_text().splitlines()[0].startswith("id,R_d,R_rho,c_l,xbar_l,offset,uncertainty,class")


def test_summary_names_a_missing_record(tmp_path: Path) -> None:
    d = fake_case(tmp_path, 1, 0.0)
    (d / "metrics.json").unlink()
    with pytest.raises(ConfigError, match="metrics.json: no such file"):
        collect([d])


def test_grid_file_names() -> None:
    g = load_grid(CONFIGS / "test.yaml")
    files = g.figure_files()
    assert "results/test/figures/equilibrium-map.png" in files
    assert "results/test/figures/offset-map-feed-0.1.pdf" in files
    assert f"results/test/figures/snapshot-{g.series[0].snapshots[0]}.png" in files
    assert len(files) == 2 * 4
    assert g.coefficient_files() == [] and g.coefficient_option() == ""


def test_shipped_coefficient_set_by_name() -> None:
    from granmix.grids.cases import SHIPPED_COEFFICIENTS

    shipped = sorted(SHIPPED_COEFFICIENTS.glob("*.yaml"))
    assert shipped, "granmix ships a coefficient set"
    g = load_grid(grid(coefficients=shipped[0].stem))
    assert g.coefficients == str(shipped[0])
    assert g.coefficient_files() == [str(shipped[0])]
    assert g.coefficient_option().startswith("--coefficients ")


def test_cases_plan_prints_core_hours_as_configured_plain_and_retiring(capsys: pytest.CaptureFixture[str]) -> None:
    from granmix.scenes.cost import estimate_cost

    assert main(["cases", str(CONFIGS / "paper.yaml"), "--plan", "--retire", "1", "4"]) == 0
    out = capsys.readouterr().out
    total = re.search(r"all 62 cases: as configured ([\d.]+) core-h, plain ([\d.]+) core-h, retiring ([\d.]+) core-h", out)
    assert total is not None
    configured, plain, retiring = map(float, total.groups())
    grid = load_grid(CONFIGS / "paper.yaml")
    expected = sum(estimate_cost(c.scene).core_seconds for c in grid.cases.values()) / 3600.0
    assert configured == pytest.approx(expected, abs=0.06)
    # the paper preset retires every 1 s at 4 large diameters: as configured is what --retire 1 4 prices
    assert configured == pytest.approx(retiring, abs=0.06) and 0 < retiring < plain


def test_the_heap_calibration_grid_covers_4x4_points_at_two_feeds_and_checks_its_width() -> None:
    """workflow/config/heap-calibration.yaml: the heap-model study's calibration runs, within its budget."""
    from granmix.grids.plan import plan_grid

    g = load_grid(CONFIGS / "heap-calibration.yaml")
    for name, feed in (("feed-0.1", 0.1), ("feed-0.5", 0.5)):
        s = g.series_named(name)
        assert s.feed() == feed
        assert sorted({c.get("species.R_d") for c in s.cases}) == [1.25, 1.5, 2, 2.5]
        assert sorted({c.get("species.R_rho") for c in s.cases}) == [1, 2, 3, 4]
        assert {c.get("geometry.width") for c in s.cases} == {0.2}
    check = g.series_named("check-40cm")
    assert {(c.get("geometry.width"), c.get("species.R_rho")) for c in check.cases} == {(0.4, 1)}
    # the other two full-width checks are the 40 cm map's own runs: same scene, same ids
    shared = g.series_named("check-40cm-map")
    assert {(c.get("geometry.width"), c.get("species.R_rho")) for c in shared.cases} == {(0.4, 2), (0.4, 3)}
    assert set(shared.ids) <= set(load_grid(CONFIGS / "map40.yaml").cases)
    assert all(c.get("run.retire") == {"interval": 1, "depth": 4, "skin": 2} for c in g.cases.values())
    _, totals = plan_grid(g, list(g.series))
    assert totals["as configured"] < 15 < totals["plain"]  # within the study's 30 core-hours, the map besides


def test_the_40cm_map_grid_is_the_paper_grids_two_rows_bracketing_the_measured_crossing() -> None:
    """workflow/config/map40.yaml: the paper grid's R_d = 1.5 and 2 rows at c_l = 0.1, a point
    added between the two that bracketed the 40 cm DEM crossing at R_d = 1.5 (which the
    committed crossings locate to +-0.2), every case retiring and stopping itself."""
    from granmix.grids.plan import plan_grid

    g = load_grid(CONFIGS / "map40.yaml")
    paper = load_grid(CONFIGS / "paper.yaml").series_named("feed-0.1")
    rows = {rd: sorted(c.get("species.R_rho") for c in paper.cases if c.get("species.R_d") == rd) for rd in (1.5, 2)}
    mine = {rd: sorted(c.get("species.R_rho") for c in g.cases.values() if c.get("species.R_d") == rd) for rd in (1.5, 2)}
    assert mine[2] == rows[2] and sorted(set(mine[1.5]) - set(rows[1.5])) == [2.6] and set(rows[1.5]) <= set(mine[1.5])
    crossings = (REPO / "docs" / "validation" / "crossings.csv").read_text().splitlines()
    dem = next(line.split(",") for line in crossings[1:] if line.startswith("1.5,0.1,0.4,"))
    at, lo, hi = float(dem[3]), float(dem[4]), float(dem[5])
    # the measured crossing lies between two neighbouring points of the map's row, and it is
    # located to +-0.2 in R_rho (the rule for adding no further point)
    assert any(a <= at <= b for a, b in zip(mine[1.5], mine[1.5][1:]))
    assert lo <= at <= hi and (hi - lo) / 2 <= 0.2
    assert all(c.get("geometry.width") == 0.4 and c.get("feed.c_l") == 0.1 for c in g.cases.values())
    assert all(c.get("run.retire") and c.get("run.stop_when") for c in g.cases.values())
    _, totals = plan_grid(g, list(g.series))
    assert totals["as configured"] < 12  # at most; a self-stopping case costs less
