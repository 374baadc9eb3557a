"""The sensitivity screen: its design against closed forms, its refusals, its effect
estimates against a known truth, and one real screen through the engine."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from granmix.core.errors import ConfigError
from granmix.studies.sensitivity.design import cases, load_screen, two_level_design
from granmix.studies.sensitivity.effects import RESPONSE, main_effects

#: A chute small and short enough for CI (as tests/scenes/test_chute.py's).
SCENE = {"geometry": {"length": 10}, "run": {"duration": 1.2, "dump_interval": 0.02, "restart_interval": 0.6}}


def screen(**over: object) -> dict:
    base = {"name": "t", "scene": SCENE, "points": [[1.5, 1.0]], "c_l": 0.3, "repeats": 1, "runs": 4,
            "factors": {"kt": {"field": "contacts.kt_over_kn", "low": 0.2857142857142857, "high": 1.0},
                        "lf": {"field": "contacts.limit_force", "low": False, "high": True}},
            "analysis": {"t_start": 0.3, "window": 0.9, "c_l_range": [0.0, 1.0]}}
    base.update(over)
    return {"screen": base}


@pytest.mark.parametrize("runs", [4, 8, 16, 32])
def test_the_design_is_balanced_and_orthogonal(runs: int) -> None:
    d = two_level_design(runs, runs - 1)
    assert set(np.unique(d)) == {-1, 1}
    assert np.all(d.sum(axis=0) == 0)
    assert np.array_equal(d.T @ d, runs * np.eye(runs - 1, dtype=int))


def test_the_cases_cover_rows_points_and_repeats_with_their_levels() -> None:
    cfg = load_screen(screen(points=[[1.5, 1.0], [1.5, 2.0]], repeats=2))
    got = cases(cfg)
    assert len(got) == 4 * 2 * 2 and len({c.id for c in got}) == len(got)
    for c in got:
        assert c.scene["contacts"]["kt_over_kn"] == (1.0 if c.levels["kt"] > 0 else 0.2857142857142857)
        assert c.scene["contacts"].get("limit_force", False) == (c.levels["lf"] > 0)
        assert c.scene["run"]["seed"] == c.repeat + 1 and c.scene["mixture"]["c_l"] == 0.3
    assert cases(cfg)[0].id == got[0].id  # stable


@pytest.mark.parametrize(("change", "message"), [
    ({"factors": {"x": {"field": "contacts.kt_over_k", "low": 0.2, "high": 1.0}}}, "did you mean 'contacts.kt_over_kn'"),
    ({"factors": {"x": {"field": "species.R_rho", "low": 1.0, "high": 2.0}}}, "a factor cannot vary it"),
    ({"factors": {"x": {"field": "contacts.friction", "low": 0.5, "high": 0.5}}}, "a factor needs two levels"),
    ({"factors": {f"f{k}": {"field": "contacts.friction", "low": 0.4, "high": 0.5} for k in range(4)}},
     "4 factors need screen.runs > 4"),
    ({"factors": {"x": {"field": "geometry.gap", "low": 4, "high": 1}}}, "screen.factors.x.high = 1"),
    ({"runs": 6}, "screen.runs"),
])
def test_bad_screens_are_refused_naming_the_field(change: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(".", r"\.")):
        load_screen(screen(**change))


def test_main_effects_recover_a_known_truth_within_their_errors() -> None:
    """Synthetic responses on the real 16-row design: y = 0.05 + sum_j b_j x_j + noise, so the
    high - low effect of factor j is 2 b_j; the errors come from the repeats' scatter."""
    rng = np.random.default_rng(7)
    d = two_level_design(16, 9)
    truth = np.array([0.01, -0.004, 0.0, 0.002, 0.0, -0.008, 0.0, 0.0, 0.003])
    sigma = 0.002
    rows = []
    for r, x in enumerate(d):
        for k in range(3):
            rows.append({"R_d": 1.5, "R_rho": 2.0, "row": r, "repeat": k, RESPONSE: 0.05 + truth @ x + rng.normal(0, sigma),
                         "se": sigma, **{f"f{j}_level": int(v) for j, v in enumerate(x)}})
    eff = main_effects(pd.DataFrame(rows), [f"f{j}" for j in range(9)])
    assert list(eff["error_from"].unique()) == ["repeats"]
    se = float(eff["se"].iloc[0])
    assert se == pytest.approx(2 * sigma / np.sqrt(48), rel=0.35)
    assert np.all(np.abs(eff["effect"].to_numpy() - 2 * truth) < 3.5 * se)
    resolved = set(eff.loc[eff["z"].abs() > 4, "factor"])
    assert {"f0", "f1", "f5"} <= resolved and not resolved & {"f2", "f4", "f6", "f7"}


@pytest.mark.liggghts
def test_a_screen_runs_in_the_engine_and_reports(tmp_path: Path, liggghts_exe: str) -> None:
    """Two factors, four chute runs through `granmix sensitivity run` and `report`: the table
    has one row per run with its levels, the effects one row per factor, and a second run
    call runs nothing again."""
    from granmix.cli import main

    cfg_path = tmp_path / "screen.yaml"
    cfg_path.write_text(json.dumps(screen()))  # JSON is YAML
    work = tmp_path / "runs"
    assert main(["sensitivity", "run", str(cfg_path), "-w", str(work), "--liggghts", liggghts_exe]) == 0
    stamps = {p: p.stat().st_mtime for p in work.glob("*/run.json")}
    assert len(stamps) == 4
    assert main(["sensitivity", "run", str(cfg_path), "-w", str(work), "--liggghts", liggghts_exe]) == 0
    assert {p: p.stat().st_mtime for p in work.glob("*/run.json")} == stamps
    assert main(["sensitivity", "report", str(cfg_path), "-w", str(work), "-o", str(tmp_path / "report")]) == 0
    table = pd.read_csv(tmp_path / "report" / "chute.csv")
    assert len(table) == 4 and set(table["kt_level"]) == {-1, 1} and np.all(np.isfinite(table[RESPONSE]))
    assert np.all(table["se"] > 0) and np.all(table["cpu_s"] > 0)
    eff = pd.read_csv(tmp_path / "report" / "effects.csv")
    assert list(eff["factor"]) == ["kt", "lf"] and set(eff["error_from"]) == {"measurement errors"}
    assert "| kt |" in (tmp_path / "report" / "report.md").read_text()
    case = json.loads(next(work.glob("*/case.json")).read_text())
    assert set(case["levels"]) == {"kt", "lf"}
    # a later session whose run directory of one case is gone takes that row from the table
    import shutil

    gone = str(table["case"].iloc[1])
    shutil.rmtree(work / gone)
    assert main(["sensitivity", "report", str(cfg_path), "-w", str(work), "-o", str(tmp_path / "again"),
                 "--previous", str(tmp_path / "report" / "chute.csv")]) == 0
    again = pd.read_csv(tmp_path / "again" / "chute.csv")
    pd.testing.assert_frame_equal(again, table)


def test_the_conventions_study_refuses_what_is_not_a_heap_run(tmp_path):
    from granmix.core.errors import AnalysisError
    from granmix.runs.rundir import render
    from granmix.studies.sensitivity.conventions import measure_conventions

    with pytest.raises(AnalysisError, match="no such file.*measured on finished heap run directories"):
        measure_conventions([tmp_path])
    case = cases(load_screen("workflow/config/sensitivity.yaml"))[0]
    chute = render(case.scene, tmp_path / "chute", scene_type="chute")
    with pytest.raises(AnalysisError, match="scene_type is 'chute'; allowed: 'heap'"):
        measure_conventions([chute])


def _finished_heap(tmp_path: Path, name: str, xbar: float, wall: float, ranks: int = 1, layer: dict | None = None,
                   **feed: float) -> Path:
    from granmix.runs.rundir import render, write_metrics, write_run_record

    out = render("tiny", tmp_path / name, {"run": {"duration": 2}, "feed": feed} if feed else {"run": {"duration": 2}})
    write_run_record(out, {"wall_time_s": wall, "ranks": ranks, "steps": 1, "particles": 10})
    write_metrics(out, {"xbar_l": xbar, "xbar_l_se": 0.01, "simulated_time_s": 2.0, "flowing_layer": layer or {}})
    return out


def test_the_heap_table_names_each_rows_factor_levels_and_its_cpu_time(tmp_path):
    from granmix.studies.sensitivity.heap import COLUMNS, KINEMATICS, heap_table

    layer = {"surface_angle_deg": 30.8, "delta_m": 0.0156, "surface_speed_m_s": 0.11, "threshold_m_s": 0.014}
    base = _finished_heap(tmp_path, "base", 0.6, wall=100.0, ranks=2, layer=layer)
    high = _finished_heap(tmp_path, "high", 0.55, wall=50.0, drop_height=0.1)
    (high / "bench-cpu.json").write_text(json.dumps({"cpu_s": 61.5}))
    t = heap_table([("baseline", base), ("drop-0.1", high)])
    assert list(t.columns) == list(COLUMNS) + list(KINEMATICS) + ["feed.drop_height"]
    assert list(t["feed.drop_height"]) == [0.03, 0.1]
    assert list(t["cpu_s"]) == [200.0, 61.5]  # wall time x ranks, or what the bench measured
    assert list(t["xbar_l"]) == [0.6, 0.55] and list(t["duration_s"]) == [2.0, 2.0]
    # the analysis' flowing layer where it measured one, blank where not
    assert t.loc[0, ["surface_angle_deg", "delta_m", "surface_speed_m_s"]].tolist() == [30.8, 0.0156, 0.11]
    assert t.loc[1, list(KINEMATICS)].isna().all()
    # a run alone varies nothing, yet keeps the columns of the earlier table it joins
    alone = heap_table([("baseline", base)], ["feed.drop_height"])
    assert list(alone.columns) == list(COLUMNS) + list(KINEMATICS) + ["feed.drop_height"]
    assert list(alone["feed.drop_height"]) == [0.03]


def test_an_earlier_heap_table_without_the_kinematics_keeps_its_rows(tmp_path):
    from granmix.studies.sensitivity.heap import COLUMNS, KINEMATICS, heap_table, keep_previous

    old = tmp_path / "heap40.csv"
    old.write_text(",".join(COLUMNS + ("feed.drop_height",)) + "\nbaseline,1.5,3,0.1,16,0.42,0.01,3000,0.03\n")
    new = heap_table([("wall", _finished_heap(tmp_path, "w", 0.53, wall=10.0, layer={"surface_angle_deg": 28.7}))])
    merged = keep_previous(new, old)
    assert list(merged.columns[:len(COLUMNS) + len(KINEMATICS)]) == list(COLUMNS) + list(KINEMATICS)
    assert merged["label"].tolist() == ["baseline", "wall"]
    assert np.isnan(merged.loc[0, "surface_angle_deg"]) and merged.loc[1, "surface_angle_deg"] == 28.7


def test_the_heap_table_refuses_runs_it_cannot_tabulate(tmp_path):
    from granmix.core.errors import AnalysisError, ConfigError
    from granmix.runs.rundir import render
    from granmix.studies.sensitivity.heap import heap_table

    with pytest.raises(AnalysisError, match="no analysed heap run"):
        heap_table([])
    bare = render("tiny", tmp_path / "bare", {"run": {"duration": 2}})
    with pytest.raises(ConfigError, match="no such file; the run has not finished"):
        heap_table([("x", bare)])
    case = cases(load_screen("workflow/config/sensitivity.yaml"))[0]
    chute = render(case.scene, tmp_path / "chute", scene_type="chute")
    with pytest.raises(ConfigError, match="scene_type is 'chute'; allowed: 'heap'"):
        heap_table([("x", chute)])


def test_the_confirmation_grid_is_the_anchors_in_the_40_cm_heap_one_series_per_level():
    from granmix.grids.cases import load_grid

    grid = load_grid("workflow/config/fidelity-heap.yaml")
    assert [s.name for s in grid.series] == ["baseline", "drop-0.15", "rolling-0.02", "wall-0.25",
                                             "no-tangential-damping", "kt-1"]
    for s in grid.series:
        assert sorted(c.get("species.R_rho") for c in s.cases) == [1, 2, 3]
        for c in s.cases:
            assert (c.get("geometry.width"), c.get("species.R_d"), c.get("feed.c_l"), c.get("run.duration")) == \
                (0.4, 1.5, 0.1, 16)
            assert c.get("run.retire") == {"interval": 1, "depth": 4, "skin": 2}
    assert {c.get("feed.drop_height") for c in grid.series_named("drop-0.15").cases} == {0.15}
    assert {c.get("contacts.rolling_friction") for c in grid.series_named("rolling-0.02").cases} == {0.02}
    assert {c.get("contacts.friction_wall") for c in grid.series_named("wall-0.25").cases} == {0.25}
    # every series but its own factor is the baseline: the same scene fields elsewhere
    base = {c.get("species.R_rho"): c.scene for c in grid.series_named("baseline").cases}
    assert {c.get("contacts.tangential_damping") for c in grid.series_named("no-tangential-damping").cases} == {0.0}
    assert {c.get("contacts.kt_over_kn") for c in grid.series_named("kt-1").cases} == {1.0}
    for name, (part, key) in {"drop-0.15": ("feed", "drop_height"), "rolling-0.02": ("contacts", "rolling_friction"),
                              "wall-0.25": ("contacts", "friction_wall"),
                              "no-tangential-damping": ("contacts", "tangential_damping"),
                              "kt-1": ("contacts", "kt_over_kn")}.items():
        for c in grid.series_named(name).cases:
            other = {k: dict(v) if isinstance(v, dict) else v for k, v in c.scene.items()}
            other[part] = {**other[part], key: base[c.get("species.R_rho")][part][key]}
            assert other == base[c.get("species.R_rho")], name


def test_a_point_whose_design_is_incomplete_is_reported_without_effects(tmp_path):
    """Half the rows of the second point have run: its effects would mix the factors, so only the
    complete point's effects are written, and the report says what the other lacks."""
    from granmix.studies.sensitivity.effects import incomplete_points, write_report

    cfg = load_screen("workflow/config/sensitivity.yaml")
    d = two_level_design(16, 9)
    names = list(cfg["factors"])
    rows = []
    for R_rho, used in ((2.0, range(16)), (3.0, range(8))):
        for r in used:
            rows.append({"R_d": 1.5, "R_rho": R_rho, "row": r, "repeat": 0, RESPONSE: 0.05 + 0.01 * d[r, 0],
                         "se": 0.001, "cpu_s": 1.0, **{f"{n}_level": int(v) for n, v in zip(names, d[r])}})
    table = pd.DataFrame(rows)
    assert incomplete_points(table, 16) == {(1.5, 3.0): 8}
    paths = write_report(cfg, table, tmp_path)
    eff = pd.read_csv(paths["effects"])
    assert set(eff["R_rho"]) == {2.0} and len(eff) == 9
    assert eff.set_index("factor").loc[names[0], "effect"] == pytest.approx(0.02)
    assert "8 of 16 design rows finished" in paths["report"].read_text()


def _design_rows(cfg: dict) -> list[dict]:
    """One chute.csv row per case of the shipped screen, with a response of its own."""
    rows = []
    for k, c in enumerate(cases(cfg)):
        row = {"label": cfg["name"], "case": c.id, "R_d": c.R_d, "R_rho": c.R_rho, "c_l": c.c_l, "row": c.row,
               "repeat": c.repeat, RESPONSE: 0.01 * k, "se": 0.001, "bins": 30, "cpu_s": 100.0 + k}
        for n in cfg["factors"]:
            row[n] = c.values[n]
            row[f"{n}_level"] = c.levels[n]
        rows.append(row)
    return rows


def test_an_earlier_screen_table_stands_for_the_runs_a_past_session_made(tmp_path):
    """The committed chute.csv carries a screen across sessions: with no run directory left, every
    case takes its row from it; a row of another screen is ignored, one whose levels are not the
    design's is refused, naming the file, the case and the field."""
    from granmix.studies.sensitivity.runs import collect

    cfg = load_screen("workflow/config/sensitivity.yaml")
    rows = _design_rows(cfg)
    earlier = tmp_path / "chute.csv"
    pd.DataFrame(rows + [{**rows[0], "label": "other", "case": "0000000000"}]).to_csv(earlier, index=False)
    (tmp_path / "runs").mkdir()
    table = collect(cfg, tmp_path / "runs", previous=earlier)
    assert list(table["case"]) == [r["case"] for r in rows]
    assert np.allclose(table[RESPONSE], [r[RESPONSE] for r in rows])
    bad = [dict(r) for r in rows]
    bad[3]["gap_level"] = -bad[3]["gap_level"]
    pd.DataFrame(bad).to_csv(earlier, index=False)
    with pytest.raises(ConfigError, match=rf"chute.csv: case {rows[3]['case']}: gap_level is .*the design's value"):
        collect(cfg, tmp_path / "runs", previous=earlier)
    pd.DataFrame(rows).drop(columns=["se"]).to_csv(earlier, index=False)
    with pytest.raises(ConfigError, match=r"column\(s\) \['se'\] missing"):
        collect(cfg, tmp_path / "runs", previous=earlier)


def test_an_earlier_heap_table_keeps_the_rows_not_measured_again(tmp_path):
    from granmix.studies.sensitivity.heap import COLUMNS, KINEMATICS, heap_table, keep_previous

    earlier = tmp_path / "heap40.csv"
    pd.DataFrame([
        {"label": "fixed-inlet", "R_d": 1.5, "R_rho": 1, "c_l": 0.1, "duration_s": 16, "xbar_l": 0.81,
         "xbar_l_se": 0.01, "cpu_s": 7000.0},
        {"label": "baseline", "R_d": 1.5, "R_rho": 1.0, "c_l": 0.1, "duration_s": 2, "xbar_l": 0.1,
         "xbar_l_se": 0.01, "cpu_s": 1.0, "feed.drop_height": 0.03},
    ]).to_csv(earlier, index=False)
    run = _finished_heap(tmp_path, "base", 0.6, wall=100.0)  # tiny: R_d 1.5, R_rho 1, feed c_l 0.1
    now = heap_table([("baseline", run)])
    merged = keep_previous(now, earlier)
    assert list(merged["label"]) == ["fixed-inlet", "baseline"]
    assert list(merged.columns) == list(COLUMNS) + list(KINEMATICS) + ["feed.drop_height"]
    assert list(merged["xbar_l"]) == [0.81, 0.6]  # the re-measured run replaces its old row
    alone = keep_previous(None, earlier)
    assert len(alone) == 2 and list(alone.columns) == list(merged.columns)
    pd.DataFrame({"label": ["x"]}).to_csv(earlier, index=False)
    with pytest.raises(ConfigError, match=r"heap40.csv: column\(s\) .*'R_d'.* missing"):
        keep_previous(now, earlier)


def test_the_angle_screen_is_the_source_heap_cut_to_10_cm_one_factor_per_series():
    from granmix.grids.cases import load_grid

    grid = load_grid("workflow/config/angle-screen.yaml")
    levels = {"wall-0.25": ("contacts", "friction_wall", 0.25), "rolling-0.02": ("contacts", "rolling_friction", 0.02),
              "wall-0": ("contacts", "friction_wall", 0.0),
              "no-tangential-damping": ("contacts", "tangential_damping", 0.0),
              "kt-1": ("contacts", "kt_over_kn", 1.0), "limit-force": ("contacts", "limit_force", True),
              "restitution-delivered": ("contacts", "restitution_target", "delivered"),
              "steps-50": ("run", "steps_per_collision", 50)}
    assert [s.name for s in grid.series] == ["baseline", *levels, "seed-2", "tangential-both"]
    (base,) = grid.series_named("baseline").cases
    assert (base.get("geometry.width"), base.get("geometry.gap"), base.get("species.R_d"), base.get("species.R_rho"),
            base.get("feed.c_l"), base.get("run.duration")) == (0.1, 0.015, 1.5, 2, 0.1, 4)
    for name, (part, key, value) in levels.items():
        (case,) = grid.series_named(name).cases
        assert case.scene[part][key] == value and base.scene[part][key] != value
        other = {k: dict(v) if isinstance(v, dict) else v for k, v in case.scene.items()}
        other[part] = {**other[part], key: base.scene[part][key]}
        assert other == base.scene, name  # nothing else differs from the baseline
    (seed,) = grid.series_named("seed-2").cases
    assert seed.scene["run"]["seed"] != base.scene["run"]["seed"]
    assert {**seed.scene, "run": {**seed.scene["run"], "seed": base.scene["run"]["seed"]}} == base.scene
    (both,) = grid.series_named("tangential-both").cases
    assert (both.scene["contacts"]["tangential_damping"], both.scene["contacts"]["kt_over_kn"]) == (0.0, 1.0)
    assert {**both.scene, "contacts": base.scene["contacts"]} == base.scene
