"""Heap geometry against closed forms: the bottom plane, its STL, the feed region."""

from __future__ import annotations

import math

import numpy as np
import pytest

from granmix.core.constants import GRAVITY
from granmix.scenes.geometry import bottom_stl_text, feed_region_height, heap_geometry, scene_layout
from granmix.scenes.layering import load_scene


def _geometry(**kw: float) -> object:
    args = dict(width=0.4, gap=0.015, angle_deg=28.0, feed_length=0.03, height=None, q=2e-3, duration=10.0,
                d_max=0.003, feed_height=0.01)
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
