"""The scene-type protocol: the heap and the chute both go through it, and grids accept either."""

from __future__ import annotations

from pathlib import Path

import pytest

from granmix.core.errors import ConfigError
from granmix.grids.cases import load_grid, write_case, read_case
from granmix.scenes.cost import estimate_cost, throughput
from granmix.scenes.protocol import SceneType, Work, no_files
from granmix.scenes.types import SCENE_TYPES, scene_type


@pytest.mark.parametrize("name", ["heap", "chute"])
def test_each_type_provides_the_protocol(name: str) -> None:
    st = scene_type(name)
    scene = st.load("tiny" if name == "heap" else {}, None)
    derived = st.derive(scene)
    assert derived["template"].endswith(".liggghts.j2") and derived["steps_total"] > 0 and derived["dt"] > 0
    files = st.files(scene, derived)
    assert all(isinstance(k, str) and isinstance(v, str) for k, v in files.items())
    work = st.work(scene)
    assert work.steps == derived["steps_total"] and work.particles > 0 and work.particle_steps > 0
    for field in st.key_fields:
        node = scene
        for part in field.split("."):
            node = node[part]


def test_heap_work_is_half_the_final_count_times_the_steps_and_the_chute_the_whole() -> None:
    heap = scene_type("heap").work(scene_type("heap").load("demo", None))
    assert heap.particle_steps == 0.5 * heap.particles * heap.steps
    chute = scene_type("chute").work(scene_type("chute").load({}, None))
    assert chute.particle_steps == chute.particles * chute.steps


def test_one_cost_model_for_both_types() -> None:
    for name, src in (("heap", "demo"), ("chute", {})):
        st = scene_type(name)
        scene = st.load(src, None)
        cost = estimate_cost(scene, ranks=1, scene_type=name)
        assert cost.particle_steps == st.work(scene).particle_steps
        assert cost.core_seconds == pytest.approx(cost.particle_steps / throughput(cost.particle_steps / cost.steps))


def test_unknown_type_and_analysis_are_refused() -> None:
    with pytest.raises(ConfigError, match="scene type 'tumbler' is not known; granmix has: chute, heap"):
        scene_type("tumbler")
    with pytest.raises(ValueError, match="analysis = 'x'"):
        SceneType("t", "scene", lambda s, o: {}, lambda s: {}, no_files, lambda s: Work(0, 0, 0.0), "x", ())
    assert set(SCENE_TYPES) == {"heap", "chute"}


def test_a_chute_grid_loads_and_writes_its_cases(tmp_path: Path) -> None:
    (tmp_path / "chute.yaml").write_text("mixture: {c_l: 0.5}\n")
    grid = load_grid({"grid": "c", "scene_type": "chute", "scene": str(tmp_path / "chute.yaml"),
                      "series": [{"name": "s", "product": {"species.R_rho": [1, 2], "mixture.c_l": [0.3]}}]})
    assert grid.scene_type == "chute" and len(grid.cases) == 2
    case = next(iter(grid.cases.values()))
    assert case.label() == "R_d=1.5, R_rho=1, c_l=0.3"
    out = write_case(case.scene, tmp_path / case.id, expect_id=case.id, scene_type="chute")
    record = read_case(out)
    assert record["scene_type"] == "chute" and record["params"]["mixture.c_l"] == 0.3
    assert (out / "in.liggghts").read_text().count("chute") > 0


def test_a_chute_grid_refuses_heap_fields() -> None:
    with pytest.raises(ConfigError, match=r"unknown field 'feed.c_l'; the chute fields are .*mixture.c_l"):
        load_grid({"grid": "c", "scene_type": "chute", "scene": "x.yaml",
                   "series": [{"name": "s", "points": [{"feed.c_l": 0.1}]}]})
