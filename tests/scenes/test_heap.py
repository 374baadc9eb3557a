"""Rendered scenes: golden files, feed conversion, and leaving out what a scene does not use."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from granmix.scenes.layering import load_scene
from granmix.core.errors import ConfigError
from granmix.scenes.heap import derive
from granmix.scenes.engine import mass_fraction_large, render_input
from granmix.runs.rundir import render
from tests.golden_cases import GOLDEN
from tests.regenerate_golden import GOLDEN_DIR, rendered


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_rendered_input_matches_golden_file(name: str) -> None:
    expected = (GOLDEN_DIR / f"{name}.liggghts").read_text()
    assert rendered(name) == expected, f"run `make golden` and review the diff of tests/data/golden/{name}.liggghts"


def test_volume_fraction_becomes_mass_fraction() -> None:
    scene = load_scene("tiny", {"species": {"R_rho": 3.0}, "feed": {"c_l": 0.1}})
    text = render_input(scene, derive(scene))
    # 0.1 large by volume at three times the density: 0.3 / (0.3 + 0.9) = 0.25 by mass.
    assert re.search(r"particledistribution/discrete \d+ 2 pts\d 0\.75 pts\d 0\.25\b", text)
    assert mass_fraction_large(0.5, 1000.0, 1000.0) == 0.5
    assert mass_fraction_large(0.0, 3000.0, 1000.0) == 0.0 and mass_fraction_large(1.0, 3000.0, 1000.0) == 1.0


def test_mass_rate_from_q_gap_and_packing() -> None:
    scene = load_scene("tiny", {"species": {"R_rho": 2.0}, "feed": {"c_l": 0.5, "packing_fraction": 0.55}})
    d = derive(scene)
    solid = 0.55 * scene["feed"]["q"] * scene["geometry"]["gap"]
    assert d["feed_volume_rate"] == pytest.approx(solid)
    assert d["feed_mass_rate"] == pytest.approx(solid * (0.5 * 2000.0 + 0.5 * 1000.0))


@pytest.mark.parametrize("c_l, species", [(0.0, "small"), (1.0, "large")])
def test_pure_feed_defines_one_species(c_l: float, species: str) -> None:
    scene = load_scene("tiny", {"feed": {"c_l": c_l}})
    d = derive(scene)
    text = render_input(scene, d)
    assert d["n_types"] == 2 and list(d["types"].values())[0]["species"] == species
    assert text.count("particletemplate/sphere") == 1
    assert "create_box      2 domain" in text
    assert "peratomtypepair 2 " in text


def test_dump_carries_only_what_the_analysis_reads() -> None:
    mono = load_scene("tiny")
    text = render_input(mono, derive(mono))
    dump = next(line for line in text.splitlines() if line.startswith("dump "))
    assert dump.split()[6:] == ["id", "type", "x", "y", "z", "vx", "vz"]
    spread = load_scene("tiny", {"species": {"size_spread": 0.1}})
    text = render_input(spread, derive(spread))
    dump = next(line for line in text.splitlines() if line.startswith("dump "))
    assert dump.split()[6:] == ["id", "type", "x", "y", "z", "vx", "vz", "radius"]
    assert text.count("particletemplate/sphere") == 10


def test_heap_walls_and_nothing_else() -> None:
    scene = load_scene("tiny")
    text = render_input(scene, derive(scene))
    walls = [line.split()[1] for line in text.splitlines() if " wall/gran " in line]
    assert walls == ["wall_bottom", "wall_side_lo", "wall_side_hi", "wall_feed", "wall_end"]
    assert text.count("mesh/surface") == 1
    assert "compute" not in text and "lost ignore" not in text


def test_render_writes_run_directory(tmp_path: Path) -> None:
    out = render("tiny", tmp_path / "case")
    for name in ("in.liggghts", "scene.yaml", "scene.json", "meshes/bottom.stl"):
        assert (out / name).is_file(), name
    data = json.loads((out / "scene.json").read_text())
    bottom = data["derived"]["bottom"]
    assert bottom["z_at_feed"] == pytest.approx(0.06 * math.tan(math.radians(28)))
    stl = (out / "meshes" / "bottom.stl").read_text()
    assert stl.count("facet normal") == 2
    # Re-rendering the same scene is fine; a different one into the same directory is not.
    render("tiny", out)
    with pytest.raises(ConfigError, match="already holds a different scene"):
        render("tiny", out, overrides={"species": {"R_rho": 2.0}})


def test_stl_bottom_is_the_inclined_plane(tmp_path: Path) -> None:
    out = render("tiny", tmp_path / "case")
    vertices = [tuple(map(float, line.split()[1:])) for line in (out / "meshes/bottom.stl").read_text().splitlines() if line.strip().startswith("vertex")]
    tan = math.tan(math.radians(28))
    for x, _, z in vertices:
        assert z == pytest.approx((0.06 - x) * tan, abs=1e-9)
