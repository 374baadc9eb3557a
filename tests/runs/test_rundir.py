"""The run-directory layer: one writer and one reader per record, atomic, refusing to overwrite."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from granmix.core.errors import ConfigError
from granmix.runs import rundir
from granmix.scenes.heap import derive
from granmix.scenes.layering import load_scene


def test_render_writes_the_documented_layout(tmp_path: Path) -> None:
    out = rundir.render("tiny", tmp_path / "run")
    for name in ("in.liggghts", "scene.json", "scene.yaml", "meshes/bottom.stl"):
        assert (out / name).is_file(), name
    assert (out / "post").is_dir() and (out / "restart").is_dir()
    assert not list(out.rglob("*.in_progress"))
    doc = rundir.read_scene_doc(out)
    assert doc["scene_type"] == "heap"
    scene, derived = rundir.load_run(out)
    assert scene == load_scene("tiny") and derived == json.loads(json.dumps(derive(scene)))


def test_same_scene_rewrites_in_place_and_a_different_one_is_refused(tmp_path: Path) -> None:
    out = rundir.render("tiny", tmp_path / "run")
    rundir.render("tiny", out)  # same scene: fine
    scene = load_scene("tiny")
    rundir.write_run_directory(out, scene, derive(scene), scene_type="heap", notes={"study_only": True})
    assert rundir.read_scene_doc(out)["study_only"] is True
    with pytest.raises(ConfigError, match="already holds a different scene"):
        rundir.render("tiny", out, {"species": {"R_rho": 2}})


def test_chute_goes_through_the_same_layer(tmp_path: Path) -> None:
    out = rundir.render({"mixture": {"c_l": 0.3}}, tmp_path / "chute", scene_type="chute")
    doc = rundir.read_scene_doc(out)
    assert doc["scene_type"] == "chute" and doc["derived"]["template"].startswith("chute")
    assert not (out / "meshes").exists()  # the chute needs no mesh


def test_old_scene_records_get_their_type_from_the_template(tmp_path: Path) -> None:
    (tmp_path / "scene.json").write_text(json.dumps({"scene": {}, "derived": {"template": "chute.liggghts.j2"}}))
    assert rundir.read_scene_doc(tmp_path)["scene_type"] == "chute"


def test_readers_name_the_file_and_what_would_write_it(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"scene.json: no such file; is .* a run directory made by `granmix render`"):
        rundir.read_scene_doc(tmp_path)
    (tmp_path / "scene.json").write_text("{not json")
    with pytest.raises(ConfigError, match=r"scene.json: not valid JSON \(line 1"):
        rundir.read_scene_doc(tmp_path)
    (tmp_path / "scene.json").write_text(json.dumps({"scene": {}}))
    with pytest.raises(ConfigError, match="has no 'derived' block"):
        rundir.read_scene_doc(tmp_path)
    with pytest.raises(ConfigError, match=r"run.json: no such file; the run has not finished"):
        rundir.read_run_record(tmp_path)
    with pytest.raises(ConfigError, match=r"metrics.json: no such file; the run has not been analysed"):
        rundir.read_metrics(tmp_path)
    with pytest.raises(ConfigError, match=r"case.json: no such file"):
        rundir.read_case_record(tmp_path)
    assert rundir.read_run_record(tmp_path, missing_ok=True) == {}
    assert rundir.read_metrics(tmp_path, missing_ok=True) == {}
    assert rundir.read_segments(tmp_path) == []


def test_records_round_trip(tmp_path: Path) -> None:
    assert not rundir.is_finished(tmp_path)
    rundir.write_run_record(tmp_path, {"status": "complete", "steps": 10})
    assert rundir.is_finished(tmp_path) and rundir.read_run_record(tmp_path)["steps"] == 10
    rundir.write_segments(tmp_path, [{"start_step": 0, "step": 5}])
    assert rundir.read_segments(tmp_path) == [{"start_step": 0, "step": 5}]
    rundir.write_metrics(tmp_path, {"xbar_l": float("nan"), "n": 3})
    assert rundir.read_metrics(tmp_path) == {"xbar_l": None, "n": 3}
    rundir.write_case_record(tmp_path, {"id": "abc", "scene": {}})
    assert rundir.read_case_record(tmp_path)["id"] == "abc" and rundir.has_case_record(tmp_path)
    assert not list(tmp_path.glob("*.in_progress"))


def test_core_seconds_count_each_segment_at_its_own_rank_count():
    """A run resumed on two ranks after one: each segment's wall time times its ranks."""
    from granmix.runs.rundir import core_seconds

    rec = {"wall_time_s": 300.0, "ranks": 2,
           "segments": [{"wall_s": 100.0, "ranks": 1}, {"wall_s": 200.0, "ranks": 2}]}
    assert core_seconds(rec) == 500.0
    assert core_seconds({"wall_time_s": 300.0, "ranks": 2}) == 600.0
