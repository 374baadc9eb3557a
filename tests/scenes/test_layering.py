"""Scene validation: every bad input is refused with file, field, value and range."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from granmix.scenes.limits import MIN_STEPS_PER_COLLISION
from granmix.scenes.layering import load_scene
from granmix.core.schema import schema_defaults, load_schema
from granmix.core.errors import ConfigError


def write(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_presets_resolve_and_defaults_are_the_source_study() -> None:
    paper = load_scene("paper")
    assert paper["geometry"] == {"width": 0.4, "gap": 0.015, "bottom_angle": 28, "feed_length": 0.02, "height": None}
    assert paper["species"]["d_s"] == 0.002 and paper["species"]["rho_s"] == 1000
    assert paper["feed"]["q"] == pytest.approx(20e-4)  # 20 cm^2/s
    assert paper["contacts"]["t_c"] == 5e-4 and paper["contacts"]["restitution"] == 0.2
    assert paper["contacts"]["friction"] == 0.5 and paper["contacts"]["friction_wall"] == 0.5
    defaults = schema_defaults(load_schema("scene"))
    assert defaults["contacts"] == paper["contacts"]


def test_file_overrides_preset(tmp_path: Path) -> None:
    scene = load_scene(write(tmp_path, {"preset": "demo", "species": {"R_rho": 2.5}}))
    assert scene["species"]["R_rho"] == 2.5
    assert scene["geometry"]["width"] == load_scene("demo")["geometry"]["width"]


BAD = [
    ({"species": {"R_d": 0.9}}, "species.R_d = 0.9", ">= 1"),
    ({"species": {"R_rho": 0}}, "species.R_rho = 0", ">= 0.1"),
    ({"species": {"R_rho": -2}}, "species.R_rho = -2", ">= 0.1"),
    ({"species": {"R_rho": 12}}, "species.R_rho = 12", "<= 10"),
    ({"species": {"R_d": 3.5}}, "species.R_d = 3.5", "<= 3"),
    ({"run": {"steps_per_collision": 8}}, "run.steps_per_collision = 8", "exceeded the overlap limit in the stability battery"),
    ({"species": {"R_d": 3, "R_rho": 10}, "geometry": {"gap": 0.013, "feed_length": 0.02}}, "makes the heaviest particle 270 times", "R_rho * R_d^3"),
    ({"feed": {"c_l": -0.1}}, "feed.c_l = -0.1", ">= 0"),
    ({"feed": {"c_l": 1.5}}, "feed.c_l = 1.5", "<= 1"),
    ({"contacts": {"restitution": 0}}, "contacts.restitution = 0", "> 0"),
    ({"contacts": {"restitution": 1.01}}, "contacts.restitution = 1.01", "<= 1"),
    ({"contacts": {"t_c": 0}}, "contacts.t_c = 0", "> 0"),
    ({"contacts": {"t_c": -0.001}}, "contacts.t_c = -0.001", "> 0"),
    ({"run": {"steps_per_collision": MIN_STEPS_PER_COLLISION - 1}}, f"run.steps_per_collision = {MIN_STEPS_PER_COLLISION - 1}", f">= {MIN_STEPS_PER_COLLISION}"),
    ({"geometry": {"gap": 0.005}, "species": {"R_d": 2}}, "geometry.gap = 0.005", "at least 2 largest diameters = 0.008"),
    ({"feed": {"q": 0.05}}, "feed region cannot take feed.q = 0.05", "at most 20%"),
    # released at rest, the earlier events' particles are still in the region at the next one
    ({"feed": {"inlet_speed": 0.0}}, "at feed.inlet_speed = 0.0 m/s", "still falling through it"),
    ({"specie": {"R_d": 2}}, "unknown key(s) 'specie' at top level", "allowed keys are"),
    ({"species": {"Rd": 2}}, "unknown key(s) 'Rd' at species", "R_d"),
    ({"species": {"R_d": "big"}}, "species.R_d = 'big'", "type number"),
    ({"run": {"seed": 1.5}}, "run.seed = 1.5", "type integer"),
    ({"preset": "huge"}, "preset = 'huge'", "'paper', 'demo', 'tiny'"),
]


@pytest.mark.parametrize("data, where, allowed", BAD, ids=[b[1] for b in BAD])
def test_bad_scene_is_refused_with_a_clear_message(tmp_path: Path, data: dict, where: str, allowed: str) -> None:
    path = write(tmp_path, {"preset": "tiny", **data} if "preset" not in data else data)
    with pytest.raises(ConfigError) as info:
        load_scene(path)
    message = str(info.value)
    assert str(path) in message
    assert where in message
    assert allowed in message


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such file"):
        load_scene(tmp_path / "absent.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("species: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_scene(bad)
    listy = tmp_path / "list.yaml"
    listy.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        load_scene(listy)


def test_overrides_are_checked_too() -> None:
    with pytest.raises(ConfigError, match=r"overrides.*species.R_rho = 0"):
        load_scene("tiny", {"species": {"R_rho": 0}})


def test_height_too_low_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="geometry.height = 0.02 m is too low"):
        load_scene(write(tmp_path, {"preset": "tiny", "geometry": {"height": 0.02}}))


def test_soft_contacts_warn_with_the_cure() -> None:
    from granmix.core.errors import SoftContactWarning

    with pytest.warns(SoftContactWarning, match=r"contacts.t_c = 0.0005 s is soft.*contacts.t_c <= "):
        load_scene("tiny", {"species": {"R_rho": 10}})
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_scene("tiny", {"species": {"R_rho": 10}, "contacts": {"t_c": 2e-4}})
