"""The calibration chute: scene checks, rendered input (leaving out what it does not use), and one real run."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from granmix.runs.rundir import render as render_scene
from granmix.scenes.chute import MAX_SETTLING_IMPACT_SCALE, derive, load_chute, settling_impact_scale
from granmix.core.errors import ConfigError
from granmix.scenes.engine import render_input


def render_chute(source, outdir, overrides=None):  # type: ignore[no-untyped-def]
    return render_scene(source, outdir, overrides, scene_type="chute")

#: A chute small and short enough for CI: R_d = 1.5, equal densities, half large by volume.
CI_CHUTE = {
    "name": "ci-chute",
    "species": {"R_d": 1.5, "R_rho": 1.0},
    "mixture": {"c_l": 0.5},
    "geometry": {"length": 10},
    "run": {"duration": 1.2, "dump_interval": 0.02, "restart_interval": 0.6},
}


def _lines(text: str, start: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith(start)]


def test_rendered_chute_is_periodic_and_has_no_feed_mesh_or_end_walls() -> None:
    scene = load_chute({"species": {"R_d": 2.0, "R_rho": 3.0}, "mixture": {"c_l": 0.25}})
    d = derive(scene)
    text = render_input(scene, d)
    assert _lines(text, "boundary") == ["boundary        p f f"]
    for absent in ("insert/rate", "mesh/surface", "xplane", "zplane", "n_meshes", "STL", ".stl"):
        assert absent not in text, absent
    walls = _lines(text, "fix             wall_")
    assert [w.split()[-2:] for w in walls] == [["yplane", "0.0"], ["yplane", f"{d['geometry']['gap']:.10g}"]]
    assert len(_lines(text, "fix             ins all insert/pack")) == 1
    assert "insert_every once" in text and "fix             frozen base freeze" in text
    gravity = _lines(text, "fix             gravi")[0].split()
    theta = math.radians(scene["geometry"]["angle"])
    assert [float(v) for v in gravity[-3:]] == pytest.approx([math.sin(theta), 0.0, -math.cos(theta)])
    # 0.25 large by volume at three times the density: 0.75 / (0.75 + 0.75) = 0.5 by mass.
    assert "pdd all particledistribution/discrete" in text and " pts2 0.5" in text
    dump = _lines(text, "dump ")[0].split()
    assert dump[6:] == list(d["dump_columns"]) and "restart" in text


def test_resume_input_reads_the_restart_and_inserts_nothing() -> None:
    scene = load_chute({})
    text = render_input(scene, derive(scene), resume_from="restart/restart.40000.bin")
    assert "read_restart    restart/restart.40000.bin" in text
    for absent in ("create_box", "create_atoms", "insert/pack", "particletemplate"):
        assert absent not in text
    # The base is frozen again: fix freeze is not stored in restart files.
    assert "group           base type 3" in text and "fix             frozen base freeze" in text


def test_box_is_a_whole_number_of_base_particles_and_holds_the_bed() -> None:
    scene = load_chute({"species": {"R_d": 1.75}, "geometry": {"length": 13.3}})
    d = derive(scene)
    base = d["base"]
    assert d["geometry"]["length"] == pytest.approx(base["n_x"] * base["diameter"])
    assert base["n_x"] == math.floor(13.3 * 1.75)
    assert base["y_hi"] <= d["geometry"]["gap"] + 1e-12
    fill = (d["fill"]["z_hi"] - d["fill"]["z_lo"]) * scene["packing"]["insert_fraction"]
    assert fill == pytest.approx(d["bed_height"] * scene["packing"]["packing_fraction"])
    assert d["geometry"]["box_hi"][2] > d["fill"]["z_hi"]
    # Contacts: the base particles carry the wall type, so they use the wall row (m_eff = particle mass).
    assert d["contacts"][0][2]["m_eff"] == pytest.approx(d["masses"][0])


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"mixture": {"c_l": 0.0}}, "mixture.c_l = 0.0: must be > 0"),
        ({"geometry": {"gap": 1.5}}, "geometry.gap = 1.5: must be >= 2"),
        ({"geometry": {"length": 4, "base_diameter": 1}, "species": {"R_d": 1.0}}, "only 4 base particles"),
        ({"run": {"steps_per_collision": 10}}, "steps_per_collision = 10"),
        ({"feed": {"c_l": 0.1}}, "unknown key(s) 'feed'"),
    ],
)
def test_bad_chutes_are_refused_with_the_field(fields: dict, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_chute(fields)
    assert message in str(err.value)


def test_render_refuses_to_overwrite_another_scene(tmp_path: Path) -> None:
    out = render_chute({"mixture": {"c_l": 0.3}}, tmp_path / "run")
    data = json.loads((out / "scene.json").read_text())
    assert data["derived"]["template"] == "chute.liggghts.j2"
    with pytest.raises(ConfigError, match="already holds a different scene"):
        render_chute({"mixture": {"c_l": 0.4}}, tmp_path / "run")


@pytest.mark.liggghts
def test_large_particles_rise_at_equal_density(tmp_path: Path, liggghts_exe: str) -> None:
    """A real chute at R_d = 1.5, R_rho = 1: the sheared bins give w_l > 0 beyond three errors."""
    from granmix.measure.layer import measure_run, select_bins
    from granmix.runs.runner import run

    out = render_chute(CI_CHUTE, tmp_path / "chute")
    result = run(out, liggghts=liggghts_exe, progress=False)
    assert result["steps"] == derive(load_chute(CI_CHUTE))["steps_total"]
    table = measure_run(out, t_start=0.3, window=0.9, block=0.05)
    used = select_bins(table)
    assert len(used) >= 3
    w = 1.0 / used["y_se"].to_numpy() ** 2
    mean = float(np.sum(w * used["y_fit"].to_numpy()) / np.sum(w))
    err = float(np.sqrt(1.0 / np.sum(w)))
    assert np.isfinite(err) and err > 0
    assert mean > 3 * err, f"w_l/(gamma_dot d_s) = {mean:.3g} +- {err:.2g}"
    raw = used["w_l"].to_numpy()
    assert np.average(raw, weights=1 / used["w_l_se"].to_numpy() ** 2) > 0


def test_mass_ratio_beyond_the_stability_battery_is_refused() -> None:
    with pytest.raises(ConfigError, match="more than 135 times as heavy"):
        load_chute({"species": {"R_d": 3.0, "R_rho": 6.0}})
    # 135 itself passes the mass-ratio check; its settling impact needs the shorter t_c.
    load_chute({"species": {"R_d": 3.0, "R_rho": 5.0}, "contacts": {"t_c": 2.5e-4}})


def test_settling_impact_beyond_the_calibration_runs_is_refused() -> None:
    # R_d = 3, R_rho = 3 lost a particle while its loose start settled; 2.75, 3.5 ran.
    with pytest.raises(ConfigError) as err:
        load_chute({"species": {"R_d": 3.0, "R_rho": 3.0}})
    msg = str(err.value)
    assert "species.R_d = 3.0 with species.R_rho = 3.0" in msg and "0.776" in msg and "shorten contacts.t_c" in msg
    assert settling_impact_scale(load_chute({"species": {"R_d": 2.75, "R_rho": 3.5}})) <= MAX_SETTLING_IMPACT_SCALE
    # The remedies the message names bring it back: half t_c halves the scale; a denser
    # start shortens the drop.
    half = load_chute({"species": {"R_d": 3.0, "R_rho": 3.0}, "contacts": {"t_c": 2.5e-4}})
    assert math.isclose(settling_impact_scale(half), 0.776 / 2, rel_tol=2e-3)
    load_chute({"species": {"R_d": 3.0, "R_rho": 3.0}, "packing": {"insert_fraction": 0.3}})


def test_contact_options_reach_the_pair_style_and_every_wall_and_keep_ids_when_absent() -> None:
    """The chute's optional contact fields: absent, the input is as before; set, the pair
    style and both side walls carry them (settings at the end of a wall line)."""
    from granmix.core.ids import case_id

    plain = load_chute(CI_CHUTE)
    assert "tangential_damping" not in plain["contacts"] and "limit_force" not in plain["contacts"]
    text = render_input(plain, derive(plain))
    assert _lines(text, "pair_style") == ["pair_style      gran model hooke/stiffness tangential history"]
    options = {**CI_CHUTE, "contacts": {"tangential_damping": 0.0, "limit_force": True, "rolling_friction": 0.05}}
    scene = load_chute(options)
    assert case_id(scene) != case_id(plain)
    text = render_input(scene, derive(scene))
    assert _lines(text, "pair_style")[0].endswith("rolling_friction epsd2 tangential_damping off limitForce on")
    walls = [line for line in text.splitlines() if " wall/gran " in line]
    assert len(walls) == 2 and all(w.endswith("tangential_damping off limitForce on") for w in walls)
    assert "coefficientRollingFriction" in text
    half = load_chute({**CI_CHUTE, "contacts": {"tangential_damping": 0.5}})
    d = derive(half)["contacts"]
    assert d[0][0]["gamma_t"] == pytest.approx(0.5 * d[0][0]["gamma_n"])


@pytest.mark.liggghts
def test_a_chute_with_every_contact_option_runs(tmp_path: Path, liggghts_exe: str) -> None:
    """LIGGGHTS takes the options as granmix writes them (a short chute run completes)."""
    from granmix.runs.runner import run

    options = {**CI_CHUTE, "run": {**CI_CHUTE["run"], "duration": 0.1},
               "contacts": {"tangential_damping": 0.0, "limit_force": True, "rolling_friction": 0.05,
                            "restitution_target": "delivered"}}
    out = render_chute(options, tmp_path / "chute")
    result = run(out, liggghts=liggghts_exe, progress=False)
    assert result["steps"] == derive(load_chute(options))["steps_total"]
