"""The stability battery's heap: resolution without the safety checks, and its derived samplers."""

from __future__ import annotations

import copy
import math

import pytest

from granmix.core.constants import GRAVITY
from granmix.core.errors import ConfigError
from granmix.scenes import heap
from granmix.scenes.battery import (
    SAMPLES_FILE,
    SAMPLES_PER_COLLISION,
    TEMPLATE,
    battery_derive,
    resolve_battery_scene,
    stability_context,
)
from granmix.scenes.engine import render_input
from granmix.scenes.layering import load_scene

UNSAFE = {"preset": "tiny", "run": {"steps_per_collision": 4}}


def test_resolves_like_load_scene_but_without_the_cross_field_checks() -> None:
    assert resolve_battery_scene({"preset": "tiny"}) == load_scene("tiny")
    spec = copy.deepcopy(UNSAFE)
    scene = resolve_battery_scene(spec)
    assert spec == UNSAFE, "the spec is not modified"
    assert scene["run"]["steps_per_collision"] == 4 and "preset" not in scene
    assert scene["geometry"] == load_scene("tiny")["geometry"]
    with pytest.raises(ConfigError, match="steps_per_collision = 4"):
        load_scene(UNSAFE)


def test_the_schema_is_still_enforced_and_names_the_battery() -> None:
    with pytest.raises(ConfigError, match=r"stability battery scene: species.R_d = 0.5"):
        resolve_battery_scene({"preset": "tiny", "species": {"R_d": 0.5}})
    with pytest.raises(ConfigError, match="preset"):
        resolve_battery_scene({"preset": "huge"})


@pytest.mark.parametrize("n, every", [(4, 1), (3, 1), (20, 5), (40, 10), (15, 3)])
def test_stability_context(n: int, every: int) -> None:
    scene = resolve_battery_scene({"preset": "tiny", "run": {"steps_per_collision": n}})
    derived = heap.derive(scene)
    ctx = stability_context(scene, derived)
    assert ctx["every"] == every == max(1, n // SAMPLES_PER_COLLISION)
    assert ctx["file"] == SAMPLES_FILE
    angle = math.radians(scene["geometry"]["bottom_angle"])
    assert ctx["cos_angle"] == pytest.approx(math.cos(angle)) and ctx["sin_angle"] == pytest.approx(math.sin(angle))
    assert ctx["two_g"] == pytest.approx(2 * GRAVITY)
    assert ctx["inlet_speed_sq"] == pytest.approx(scene["feed"]["inlet_speed"] ** 2)
    assert ctx["z_top"] == derived["geometry"]["feed_hi"][2]
    assert (ctx["width"], ctx["gap"]) == (scene["geometry"]["width"], scene["geometry"]["gap"])


@pytest.mark.parametrize("n", [4, 6, 20, 40])
def test_battery_derive_is_the_heap_with_samplers_and_aligned_dumps(n: int) -> None:
    scene = resolve_battery_scene({"preset": "tiny", "run": {"steps_per_collision": n}})
    derived = battery_derive(scene)
    plain = heap.derive(scene)
    assert derived["template"] == TEMPLATE
    every = derived["stability"]["every"]
    assert derived["dump_every"] % every == 0 and derived["dump_every"] >= every
    assert abs(derived["dump_every"] - plain["dump_every"]) <= every / 2
    assert derived["dump_interval"] == pytest.approx(derived["dump_every"] * derived["dt"])
    changed = {"template", "stability", "dump_every", "dump_interval"}
    assert {k: v for k, v in derived.items() if k not in changed} == {k: v for k, v in plain.items() if k not in changed}


def test_the_battery_input_samples_into_the_samples_file() -> None:
    scene = resolve_battery_scene({"preset": "tiny"})
    text = render_input(scene, battery_derive(scene))
    assert "compute         st_pair all pair/gran/local delta" in text and SAMPLES_FILE in text
    assert SAMPLES_FILE not in render_input(scene, heap.derive(scene))
