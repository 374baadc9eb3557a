"""The cost-accuracy study's logic on synthetic inputs: loading, the study-only path,
costs from a log, the resolve rule, the tables, the chosen defaults, the bias, the report.

No LIGGGHTS runs and no timing thresholds here: the study's runs are its own product.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from granmix.core.classify import side
from granmix.studies.accuracy.choose import choose_defaults, duration_needed, resolves, scaling_bias
from granmix.studies.accuracy.measure import collect
from granmix.studies.accuracy.report import report
from granmix.studies.accuracy.runs import apply_stop, cost_share, particle_steps, write_run_dir
from granmix.studies.accuracy.study import AXES, RECORD, RunSpec, load_study, resolve_scene
from granmix.scenes.limits import MIN_STEPS_PER_COLLISION
from granmix.scenes.layering import load_scene
from granmix.core.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]

STUDY = {
    "study": "acc-test",
    "scene": "tiny",
    "overrides": {"run": {"duration": 1.5, "steps_per_collision": 20}},
    "points": {
        "rising": {"species.R_rho": 1, "feed.c_l": 0.1},
        "mixed": {"species.R_rho": 2, "feed.c_l": 0.1},
    },
    "duration": {"points": ["rising", "mixed"], "end_times": [0.5, 1.0, 1.5]},
    "timestep": {"points": ["mixed"], "steps_per_collision": [10, 20, 40]},
    "scale": {"points": ["mixed"], "heaps": [{"name": "small"},
                                             {"name": "wide", "overrides": {"geometry": {"width": 0.1}}}]},
}


def study(**changes):
    data = copy.deepcopy(STUDY)
    data.update(changes)
    return load_study(data, label="test.yaml")


def test_load_study_runs_and_axes():
    s = study()
    ids = [r.id for r in s.runs]
    assert len(ids) == len(set(ids)) == 5  # 2 references, N = 10 and 40, the wide heap
    ref = s.reference_run("mixed")
    assert set(ref.axes) == {"duration", "timestep", "scale"}
    assert set(s.reference_run("rising").axes) == {"duration"}
    assert s.reference_steps == 20
    n10 = [r for r in s.runs if r.steps_per_collision == 10]
    assert len(n10) == 1 and n10[0].study_only and n10[0].axes == ("timestep",)
    assert not any(r.study_only for r in s.runs if r.steps_per_collision >= MIN_STEPS_PER_COLLISION)
    wide = [r for r in s.runs if r.heap == "wide"][0]
    assert wide.scene["geometry"]["width"] == 0.1 and wide.axes == ("scale",)
    assert s.run_dir(ref.id) == Path("results/acc-test/runs") / ref.id


def test_heap_points_and_ranks():
    heaps = [{"name": "small"},
             {"name": "wide", "overrides": {"geometry": {"width": 0.1}}, "points": ["mixed"], "ranks": 2}]
    s = study(scale={"points": ["rising", "mixed"], "heaps": heaps})
    on_scale = {(r.point, r.heap) for r in s.runs if "scale" in r.axes}
    assert on_scale == {("rising", "small"), ("mixed", "small"), ("mixed", "wide")}
    wide = [r for r in s.runs if r.heap == "wide"][0]
    assert s.run_ranks(wide.id) == 2 and wide.ranks == 2
    assert s.run_ranks(s.reference_run("mixed").id) == s.ranks == 1


@pytest.mark.parametrize("points, heaps, message", [
    (["rising", "mixed"], [{"name": "small", "points": ["mixed"]}, {"name": "wide", "overrides": {"geometry": {"width": 0.1}}}],
     r"first heap is every point's reference"),
    (["mixed"], [{"name": "small"}, {"name": "wide", "overrides": {"geometry": {"width": 0.1}}, "points": ["rising"]}],
     r"scale.heaps\[1\] \(wide\).points: \['rising'\] are not in scale.points"),
    (["mixed"], [{"name": "small"}, {"name": "wide", "points": ["nope"]}], "point 'nope' is not one of"),
    (["mixed"], [{"name": "small"}, {"name": "wide", "ranks": 0}], "ranks"),
])
def test_heap_points_refused(points, heaps, message):
    with pytest.raises(ConfigError, match=message):
        study(scale={"points": points, "heaps": heaps})


def test_repository_study_configs_load():
    for name in ("accuracy.yaml", "accuracy-cluster.yaml"):
        s = load_study(REPO / "workflow" / "config" / name)
        assert {"rising", "mixed", "sinking", "feed-0.6"} <= set(s.points)
        assert min(s.timestep_values) == 10


@pytest.mark.parametrize("change, message", [
    ({"duration": {"points": ["nope"], "end_times": [1.0]}}, "point 'nope' is not one of"),
    ({"duration": {"points": ["mixed"], "end_times": [2.0]}}, "exceed the reference duration"),
    ({"bogus": 1}, "unknown key"),
    ({"timestep": {"points": ["mixed"], "steps_per_collision": [2]}}, "must be >= 4"),
])
def test_load_study_refuses(change, message):
    with pytest.raises(ConfigError, match=message):
        study(**change)


def test_study_only_path_skips_only_the_step_limit():
    with pytest.raises(ConfigError, match="steps_per_collision"):
        load_scene("tiny", {"run": {"steps_per_collision": 10}})  # users are still refused
    scene, only = resolve_scene("tiny", {"run": {"steps_per_collision": 10}}, label="t")
    assert only and scene["run"]["steps_per_collision"] == 10
    assert scene == load_scene("tiny", {"run": {"steps_per_collision": 20}}) | {
        "run": {**scene["run"]}}  # identical apart from N
    # every other cross-field check still applies on the study-only path
    with pytest.raises(ConfigError, match="geometry.gap"):
        resolve_scene("tiny", {"run": {"steps_per_collision": 10}, "geometry": {"gap": 0.005}}, label="t")
    scene20, only20 = resolve_scene("tiny", {"run": {"steps_per_collision": 20}}, label="t")
    assert not only20 and scene20 == load_scene("tiny", {"run": {"steps_per_collision": 20}})


def test_write_run_dir_study_only(tmp_path):
    from granmix.runs.rundir import load_run

    s = study()
    spec = [r for r in s.runs if r.study_only][0]
    out = write_run_dir(spec, tmp_path / spec.id)
    doc = json.loads((out / "scene.json").read_text())
    assert doc["study_only"] is True and "below the validation limit" in doc["study_only_reason"]
    scene, derived = load_run(out)
    assert derived["dt"] == pytest.approx(scene["contacts"]["t_c"] / 10)
    assert (out / "in.liggghts").read_text().count("timestep") >= 1
    assert (out / "meshes" / "bottom.stl").exists()
    write_run_dir(spec, out)  # the same scene again is accepted
    other = [r for r in s.runs if not r.study_only][0]
    with pytest.raises(ConfigError, match="different scene"):
        write_run_dir(RunSpec(**{**spec.__dict__, "scene": other.scene}), out)


def _fake_log(path: Path, pairs):
    lines = ["# granmix run: liggghts (from step 0)", "    Step    Atoms         KinEng            CPU "]
    lines += [f"{s:8d} {a:8d} 0.1 {s / 100:.2f}" for s, a in pairs]
    path.write_text("\n".join(lines) + "\n")


def test_particle_steps_and_cost_share(tmp_path):
    # The heap fills linearly: atoms = step / 10, so work(step) = step^2 / 20 and half
    # the steps cost a quarter of the work.
    _fake_log(tmp_path / "log.liggghts", [(s, s // 10) for s in range(0, 1001, 100)])
    steps, work = particle_steps(tmp_path)
    assert work[-1] == pytest.approx(1000 ** 2 / 20)
    assert cost_share(steps, work, 500) == pytest.approx(0.25)
    assert cost_share(steps, work, 1000) == pytest.approx(1.0)


def test_resolves_rule():
    assert resolves(0.0, 0.0075)
    assert not resolves(0.0, 0.0076)
    assert resolves(-0.005, 0.005)
    assert not resolves(float("nan"), 0.001)
    assert not resolves(0.001, None)
    assert resolves(0.01, 0.004, band=0.015, sigmas=1)


def _record(spec, offset, se, wall, durations=()):
    base = {"run": spec.id, "point": spec.point, "heap": spec.heap, "N": spec.steps_per_collision,
            "study_only": spec.study_only, "R_d": 1.5, "R_rho": spec.scene["species"]["R_rho"], "c_l": 0.1,
            "width_m": spec.scene["geometry"]["width"], "gap_m": 0.01, "ranks": 1, "finished": True}
    whole = {**base, "duration_s": 1.5, "wall_s": wall, "cpu_s": wall, "particles": 1000,
             "particle_steps": 1e6, "xbar_l": 0.5 + offset, "offset": offset, "uncertainty": se,
             "class": side(offset),
             "t_start_s": 0.3, "steady": True, "deposited_particles": 800}
    rows = [{**whole, "duration_s": t, "wall_s": wall * (t / 1.5) ** 2, "cpu_s": wall * (t / 1.5) ** 2,
             "offset": o, "xbar_l": 0.5 + o, "uncertainty": u} for t, o, u in durations]
    return {"run": whole, "duration": rows}


def _synthetic_records(s):
    rec = {}
    for r in s.runs:
        if r.point == "rising":
            rec[r.id] = _record(r, 0.20, 0.004, 100.0,
                                [(0.5, 0.30, 0.05), (1.0, 0.205, 0.004), (1.5, 0.20, 0.004)])
        elif r.heap == "wide":
            rec[r.id] = _record(r, 0.012, 0.003, 120.0)
        elif r.steps_per_collision == 10:
            rec[r.id] = _record(r, 0.030, 0.004, 50.0)
        elif r.steps_per_collision == 40:
            rec[r.id] = _record(r, 0.001, 0.003, 200.0)
        else:
            rec[r.id] = _record(r, 0.002, 0.003, 100.0,
                                [(0.5, -0.05, 0.04), (1.0, 0.004, 0.004), (1.5, 0.002, 0.003)])
    return rec


def test_collect_choose_defaults_and_bias():
    s = study()
    table = collect(s, _synthetic_records(s))
    assert set(table["axis"]) == set(AXES)
    dur = table[table["axis"] == "duration"]
    assert len(dur) == 6
    mixed = dur[dur["point"] == "mixed"].set_index("setting")
    assert mixed.loc[1.5, "deviation"] == 0 and mixed.loc[1.5, "resolves"]
    assert mixed.loc[1.0, "deviation"] == pytest.approx(0.002)
    assert not mixed.loc[0.5, "resolves"]
    ts = table[table["axis"] == "timestep"].set_index("setting")
    assert list(ts.index) == [10, 20, 40]
    assert ts.loc[10, "deviation"] == pytest.approx(0.029) and not ts.loc[10, "resolves"]
    assert ts.loc[20, "resolves"]
    d = choose_defaults(table, s)
    assert d["duration"]["setting"] == 1.0 and d["duration"]["resolved"]
    assert d["timestep"]["setting"] == 20 and d["timestep"]["default"] == max(20, MIN_STEPS_PER_COLLISION)
    # the small heap deviates by 0.002 - 0.012 = -0.010; + 2 x 0.003 = 0.016 > 0.015
    assert d["scale"]["setting"] == "wide"
    bias = scaling_bias(table, s)
    assert len(bias) == 1
    b = bias[0]
    assert (b["small"], b["large"]) == ("small", "wide")
    assert b["bias"] == pytest.approx(-0.010)
    assert b["bias_se"] == pytest.approx(np.hypot(0.003, 0.003))
    assert b["same_class"]


def test_choose_defaults_says_when_nothing_resolves():
    s = study()
    rec = _synthetic_records(s)
    for r in rec.values():
        r["run"]["uncertainty"] = 0.02
        for row in r["duration"]:
            row["uncertainty"] = 0.02
    d = choose_defaults(collect(s, rec), s)
    assert d["duration"]["setting"] is None and "no setting resolves" in d["duration"]["reason"]
    assert d["timestep"]["provisional"] and not d["timestep"]["resolved"]


def test_missing_records_are_left_out():
    s = study()
    rec = _synthetic_records(s)
    wide = [r.id for r in s.runs if r.heap == "wide"][0]
    del rec[wide]
    table = collect(s, rec)
    assert "wide" not in set(table["setting"].astype(str))
    assert scaling_bias(table, s) == []


def test_report_writes_table_figures_and_defaults(tmp_path):
    s = study()
    for rid, rec in _synthetic_records(s).items():
        d = s.run_dir(rid, tmp_path)
        d.mkdir(parents=True)
        (d / RECORD).write_text(json.dumps(rec))
    summary = report(s, root=tmp_path)
    out = tmp_path / "acc-test"
    for axis in AXES:
        assert (out / f"accuracy-{axis}.png").stat().st_size > 0
        assert (out / f"accuracy-{axis}.pdf").stat().st_size > 0
    import pandas as pd

    csv = pd.read_csv(out / "accuracy.csv")
    assert len(csv) == len(summary["table"]) == 6 + 3 + 2
    saved = json.loads((out / "defaults.json").read_text())
    assert saved["defaults"]["timestep"]["setting"] == 20
    assert saved["runs_missing"] == []
    assert "| timestep | mixed | N = 10 (study only) | 0.3 s |" in summary["markdown"]


def test_report_without_records_fails(tmp_path):
    from granmix.core.errors import AnalysisError

    with pytest.raises(AnalysisError, match="no run of study"):
        report(study(), root=tmp_path)


def test_timestep_end_time_stops_the_other_steps_only(tmp_path):
    s = study(timestep={"points": ["mixed"], "steps_per_collision": [10, 20, 40], "end_time": 1.0})
    stopped = {r.steps_per_collision: r.stop_time for r in s.runs if r.point == "mixed" and r.heap == "small"}
    assert stopped == {10: 1.0, 20: None, 40: 1.0}
    with pytest.raises(ConfigError, match="exceeds the duration"):
        study(timestep={"points": ["mixed"], "steps_per_collision": [10, 20], "end_time": 2.0})
    spec = [r for r in s.runs if r.steps_per_collision == 40][0]
    # a directory rendered for the whole duration (same scene) is brought to the stop
    full = RunSpec(**{**spec.__dict__, "stop_time": None})
    out = write_run_dir(full, tmp_path / spec.id)
    whole = json.loads((out / "scene.json").read_text())["derived"]
    assert apply_stop(spec, out)
    doc = json.loads((out / "scene.json").read_text())
    dt = doc["derived"]["dt"]
    assert doc["derived"]["steps_total"] == round(1.0 / dt) < whole["steps_total"]
    assert doc["derived"]["geometry"] == whole["geometry"]  # same box and feed
    assert doc["stop_time_s"] == 1.0
    assert f"run             {round(1.0 / dt)} upto" in (out / "in.liggghts").read_text()
    assert not apply_stop(spec, out)  # already applied
    (out / "run.json").write_text("{}")
    assert not apply_stop(spec, out)  # a finished run is never changed


def test_timestep_rows_use_the_comparison_record():
    s = study(timestep={"points": ["mixed"], "steps_per_collision": [10, 20, 40], "end_time": 1.0})
    rec = _synthetic_records(s)
    for r in s.runs:
        if r.point == "mixed" and r.heap == "small":
            rec[r.id]["timestep"] = {**rec[r.id]["run"], "duration_s": 1.0, "offset": 0.01 * r.steps_per_collision / 10,
                                     "uncertainty": 0.001}
    ts = collect(s, rec)
    ts = ts[ts["axis"] == "timestep"].set_index("setting")
    assert ts.loc[40, "offset"] == pytest.approx(0.04) and ts.loc[40, "deviation"] == 0
    assert ts.loc[20, "deviation"] == pytest.approx(-0.02)
    assert set(ts["duration_s"]) == {1.0}


def test_duration_needed_extrapolates_the_uncertainty():
    s = study()
    rec = _synthetic_records(s)
    # se = 0.01 / sqrt(T - 0.3) at the later end times: 2 se <= 0.015 needs T = 0.3 + (2 x 0.01 / 0.015)^2
    for r in rec.values():
        for row in r["duration"]:
            row["uncertainty"] = 0.01 / np.sqrt(row["duration_s"] - 0.3)
    table = collect(s, rec)
    need = {n["point"]: n for n in duration_needed(table, s)}
    assert set(need) == {"rising", "mixed"}
    assert need["mixed"]["a"] == pytest.approx(0.01)
    assert need["mixed"]["duration_needed_s"] == pytest.approx(0.3 + (2 * 0.01 / 0.015) ** 2)
    ratio = (need["mixed"]["duration_needed_s"] / 1.5) ** 2
    assert need["mixed"]["cpu_needed_s"] == pytest.approx(100.0 * ratio)


def test_provisional_setting_when_noise_hides_the_band():
    s = study()
    rec = _synthetic_records(s)
    for r in s.runs:  # every time step agrees within the noise, but the noise is too large to resolve the band
        if r.point == "mixed" and r.heap == "small":
            rec[r.id]["run"].update(offset=0.004 * (r.steps_per_collision == 10), uncertainty=0.01)
    table = collect(s, rec)
    ts = table[table["axis"] == "timestep"].set_index("setting")
    assert not ts["resolves"].any() and ts["consistent"].all()
    assert ts.loc[10, "deviation_se"] == pytest.approx(np.hypot(0.01, 0.01))
    d = choose_defaults(table, s)["timestep"]
    assert d["setting"] == 10 and d["provisional"] and not d["resolved"]
    assert d["default"] == MIN_STEPS_PER_COLLISION
    assert d["shift_bound"] == pytest.approx(0.004 + 2 * np.hypot(0.01, 0.01))


def test_committed_study_and_the_doc_show_the_same_table():
    """docs/accuracy.md shows the table `snakemake accuracy` printed, verbatim."""
    import pandas as pd

    committed = REPO / "docs" / "accuracy" / "accuracy.md"
    table = committed.read_text().strip()
    doc = (REPO / "docs" / "accuracy.md").read_text()
    assert table in doc, "docs/accuracy.md must show docs/accuracy/accuracy.md verbatim"
    rows = pd.read_csv(REPO / "docs" / "accuracy" / "accuracy.csv")
    assert len(table.splitlines()) == len(rows) + 2
    # Every run of the study as committed is in the table.
    s = load_study(REPO / "workflow" / "config" / "accuracy.yaml")
    assert {(p, a) for p, a in zip(rows["point"], rows["axis"])} >= {(r.point, a) for r in s.runs for a in r.axes}
