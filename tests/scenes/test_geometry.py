"""Heap geometry against closed forms: the bottom plane, its STL, the feed region."""

from __future__ import annotations

import math

import numpy as np
import pytest

from granmix.core.constants import GRAVITY
from granmix.scenes.geometry import (bottom_stl_text, feed_region_height, feed_stages, heap_geometry, scene_layout,
                                     steepening_rise)
from granmix.scenes.layering import load_scene


def _geometry(**kw: float) -> object:
    args = dict(width=0.4, gap=0.015, angle_deg=28.0, feed_length=0.03, height=None, q=2e-3, duration=10.0,
                d_max=0.003, feed_height=0.01, drop_height=0.03)
    args.update(kw)
    return heap_geometry(**args)  # type: ignore[arg-type]


def test_bottom_is_the_inclined_plane_high_at_the_feed() -> None:
    g = _geometry()
    assert g.bottom_height(0.0) == pytest.approx(0.4 * math.tan(math.radians(28.0)))
    assert g.bottom_height(0.4) == pytest.approx(0.0)
    assert g.bottom_height(0.2) == pytest.approx(0.5 * g.bottom_height(0.0))


def test_feed_region_clears_the_final_heap_and_sits_in_the_box() -> None:
    g = _geometry()
    assert g.heap_rise == pytest.approx(2e-3 * 10.0 / 0.4)  # v_r T = q T / W
    assert g.feed_lo[2] > g.z_at_feed + g.heap_rise
    assert g.feed_hi[2] + g.margin == pytest.approx(g.box_hi[2])
    assert g.feed_lo[0] == 0.0 and g.feed_hi[0] == 0.03 and g.feed_hi[1] == 0.015


def test_feed_region_height_is_one_interval_of_fall_or_three_diameters() -> None:
    v0, dt = 0.5, 0.02
    assert feed_region_height(v0, dt, 1e-3) == pytest.approx(v0 * dt + 0.5 * GRAVITY * dt**2)
    assert feed_region_height(0.0, 1e-4, 3e-3) == pytest.approx(9e-3)


def test_bottom_stl_is_two_facets_on_the_plane_with_a_unit_upward_normal() -> None:
    g = _geometry()
    text = bottom_stl_text(g)
    assert text.startswith("solid bottom") and text.rstrip().endswith("endsolid bottom")
    normals = np.array([[float(v) for v in line.split()[2:]] for line in text.splitlines() if "facet normal" in line])
    vertices = np.array([[float(v) for v in line.split()[1:]] for line in text.splitlines() if "vertex" in line])
    assert normals.shape == (2, 3) and vertices.shape == (6, 3)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0) and np.all(normals[:, 2] > 0)
    slope = -math.tan(math.radians(28.0))
    assert np.allclose(vertices[:, 2], g.bottom_height(0.0) + slope * vertices[:, 0])
    # the plane overhangs the walls so nothing slips past its edges
    assert vertices[:, 0].min() < 0 < 0.4 < vertices[:, 0].max()
    assert vertices[:, 1].min() < 0 < 0.015 < vertices[:, 1].max()
    edge = vertices[1] - vertices[0]
    assert abs(float(np.dot(normals[0], edge))) < 1e-9 * np.linalg.norm(edge)


def test_scene_layout_reads_the_scene() -> None:
    scene = load_scene("tiny")
    g = scene_layout(scene, 0.003)
    assert g.width == scene["geometry"]["width"] and g.gap == scene["geometry"]["gap"]
    assert g.angle_deg == scene["geometry"]["bottom_angle"]


def test_feed_stages_keep_the_drop_height_above_the_rising_surface() -> None:
    g = _geometry()
    dt, every, total = 2.5e-5, 800, 400_000  # 10 s
    stages = feed_stages(g, q=2e-3, dt=dt, insert_every=every, steps_total=total, rise_step=0.002)
    starts = [s["start_step"] for s in stages]
    assert starts[0] == 0 and starts == sorted(starts) and all(st % every == 0 for st in starts)
    # each stage lasts rise_step W / q = 0.4 s = 16000 steps (whole insertion intervals)
    assert np.all(np.diff(starts) == 16000) and len(stages) == 25
    ends = starts[1:] + [total]
    for stage, end in zip(stages, ends):
        surface = g.z_at_feed + steepening_rise(0.4, 28.0) + 2e-3 * end * dt / 0.4
        assert stage["z_lo"] == pytest.approx(surface + 0.03)  # drop_height above the surface at the stage's end
        assert stage["z_hi"] - stage["z_lo"] == pytest.approx(0.01)
    # the last stage is the box's feed region
    assert stages[-1]["z_lo"] == pytest.approx(g.feed_lo[2]) and stages[-1]["z_hi"] == pytest.approx(g.feed_hi[2])


def test_the_feed_height_does_not_depend_on_the_duration() -> None:
    """A 10 s and a 40 s render of one scene feed from the same height at the same time."""
    from granmix.scenes.heap import derive

    short = derive(load_scene("paper", {"run": {"duration": 10}}))["feed_stages"]
    long = derive(load_scene("paper", {"run": {"duration": 40}}))["feed_stages"]
    assert len(long) > len(short) > 1
    for a, b in zip(short, long):
        assert a["start_step"] == b["start_step"]
        assert a["z_lo"] == pytest.approx(b["z_lo"]) and a["z_hi"] == pytest.approx(b["z_hi"])
    # a longer drop height lifts every stage by the difference
    high = derive(load_scene("paper", {"run": {"duration": 10}, "feed": {"drop_height": 0.1}}))["feed_stages"]
    assert [h["z_lo"] - a["z_lo"] for h, a in zip(high, short)] == pytest.approx([0.07] * len(short))


def test_the_feed_regions_fill_counts_the_particles_still_falling_through_it() -> None:
    """Released at rest, a particle needs sqrt(2 h / g) to leave the region, so the region
    holds that many intervals' particles; fed fast enough to clear it in one interval, it
    holds one event's; the steady fill is the stream's solid fraction phi q / (L v)."""
    from granmix.scenes.geometry import feed_residence_time
    from granmix.scenes.limits import feed_region_fill

    scene = load_scene("paper")
    feed, geo = scene["feed"], scene["geometry"]
    d_max = scene["species"]["d_s"] * scene["species"]["R_d"]
    at_rest = {**scene, "feed": {**feed, "inlet_speed": 0.0}}
    h = feed_region_height(0.0, feed["insert_interval"], d_max)
    assert feed_residence_time(0.0, h) == pytest.approx(math.sqrt(2 * h / GRAVITY))
    per_event, fill = feed_region_fill(at_rest, d_max)
    assert per_event == pytest.approx(feed["packing_fraction"] * feed["q"] * feed["insert_interval"] / (geo["feed_length"] * h))
    assert fill == pytest.approx(per_event * math.sqrt(2 * h / GRAVITY) / feed["insert_interval"])
    # the mean speed through the region is h / t: the fill is the stream's solid fraction there
    assert fill == pytest.approx(feed["packing_fraction"] * feed["q"] / (geo["feed_length"] * h / math.sqrt(2 * h / GRAVITY)))
    fast = {**scene, "feed": {**feed, "inlet_speed": 2.0}}
    per_event, fill = feed_region_fill(fast, d_max)
    assert fill == pytest.approx(per_event)  # the region is one interval's fall tall: cleared in one interval
