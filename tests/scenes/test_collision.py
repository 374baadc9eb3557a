"""Binary collisions: planning one, reading the engine's output, and the real engine reproducing t_c and e."""

from __future__ import annotations

import math

import pytest

from granmix.core.errors import ConfigError, SimulationError
from granmix.scenes.collision import INITIAL_GAP, CollisionSetup, plan_collision, plate_stl_text, read_collision
from granmix.scenes.heap import derive
from granmix.scenes.layering import load_scene


def _plan(pair: tuple[str, str], overrides: dict | None = None, **kwargs: object) -> tuple[dict, CollisionSetup]:
    scene = load_scene("tiny", overrides or {"feed": {"c_l": 0.5}})
    return scene, plan_collision(scene, derive(scene), pair, **kwargs)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- planning


def test_a_particle_pair_starts_apart_and_approaches_at_the_speed() -> None:
    scene, setup = _plan(("small", "large"), speed=0.2, steps_per_collision=100)
    a, b = setup.particles
    r_a, r_b = 0.5 * a["diameter"], 0.5 * b["diameter"]
    assert (a["type"], b["type"]) == (1, 2) and not setup.spectator and setup.wall == "none"
    assert b["x"] - a["x"] - (r_a + r_b) == pytest.approx(INITIAL_GAP * r_a)
    assert a["vx"] - b["vx"] == pytest.approx(0.2)
    t_c = scene["contacts"]["t_c"]
    assert setup.dt == pytest.approx(t_c / 100)
    assert setup.context["steps"] == math.ceil((INITIAL_GAP * r_a / 0.2 + 2.5 * t_c) / setup.dt)
    assert all(lo < p["x"] < hi for p in setup.particles for lo, hi in [(setup.context["box_lo"][0], setup.context["box_hi"][0])])


def test_a_wall_goes_second_and_type_one_is_always_present() -> None:
    _, setup = _plan(("wall", "large"), wall="mesh")
    assert setup.pair == ("large", "wall") and setup.wall == "mesh"
    (p,) = setup.particles
    assert p["type"] == 2 and p["vx"] < 0 and p["x"] == pytest.approx((1 + INITIAL_GAP) * 0.5 * p["diameter"])
    assert [s["type"] for s in setup.spectator] == [1] and setup.spectator[0]["vx"] == 0.0
    assert setup.context["particles"] == setup.particles + setup.spectator
    assert setup.plate_half == pytest.approx(1.5 * p["diameter"])


@pytest.mark.parametrize("pair, kwargs, message", [
    (("small", "large"), {"overrides": {"feed": {"c_l": 0.0}}}, "species 'large' is not in this scene"),
    (("wall", "wall"), {}, "a wall cannot collide with a wall"),
    (("small", "wall"), {"wall": "sphere"}, "wall = 'sphere'"),
])
def test_impossible_collisions_are_refused(pair: tuple[str, str], kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        _plan(pair, **kwargs)


def test_plate_is_two_facets_facing_plus_x() -> None:
    text = plate_stl_text(0.003)
    assert text.startswith("solid plate") and text.rstrip().endswith("endsolid plate")
    assert text.count("facet normal 1 0 0") == 2 and text.count("vertex 0.000000000e+00") == 6


# ----------------------------------------------------------------------------- reading the output


def _output(setup: CollisionSetup, t_c: float, e: float, speed: float, *, last_step: int | None = None, touch: bool = True) -> str:
    """Per-step thermo output of a particle meeting a wall: half-sine overlap of length t_c."""
    r = 0.5 * setup.particles[0]["diameter"]
    t0 = INITIAL_GAP * r / speed
    amplitude = speed * t_c / math.pi if touch else -1e-9
    lines = ["Step v_x1 v_v1", "WARNING: something", "  1 2 3 4"]
    for k in range(setup.context["steps"] + 1 if last_step is None else last_step):
        t = k * setup.dt
        if t < t0:
            x, v = r + INITIAL_GAP * r - speed * t, -speed
        elif t < t0 + t_c:
            x, v = r - amplitude * math.sin(math.pi * (t - t0) / t_c), -speed * math.cos(math.pi * (t - t0) / t_c)
        else:
            x, v = r + e * speed * (t - t0 - t_c), e * speed
        lines.append(f"{k} {x:.12g} {v:.12g}")
    lines.append("Loop time of 0.1 on 1 procs for 10 steps with 1 atoms")
    return "\n".join(lines) + "\n"


def test_read_collision_finds_duration_and_restitution() -> None:
    scene, setup = _plan(("small", "wall"), steps_per_collision=200, speed=0.1)
    t_c = scene["contacts"]["t_c"]
    duration, restitution = read_collision(_output(setup, t_c, 0.3, 0.1), setup)
    assert duration == pytest.approx(t_c, rel=1e-3)
    assert restitution == pytest.approx(0.3)


def test_read_collision_refuses_a_collision_it_did_not_see() -> None:
    scene, setup = _plan(("small", "wall"), steps_per_collision=200, speed=0.1)
    t_c = scene["contacts"]["t_c"]
    with pytest.raises(SimulationError, match="never touched"):
        read_collision(_output(setup, t_c, 0.3, 0.1, touch=False), setup)
    cut = int((INITIAL_GAP * 0.5 * setup.particles[0]["diameter"] / 0.1 + 0.5 * t_c) / setup.dt)
    with pytest.raises(SimulationError, match="did not cover the whole contact"):
        read_collision(_output(setup, t_c, 0.3, 0.1, last_step=cut), setup)


# ----------------------------------------------------------------------------- the engine


PAIRS = [("small", "small"), ("small", "large"), ("large", "large"), ("small", "wall"), ("large", "wall")]


@pytest.mark.liggghts
@pytest.mark.filterwarnings("ignore::granmix.core.errors.SoftContactWarning")
@pytest.mark.parametrize("R_rho", [0.1, 1.0, 10.0])
@pytest.mark.parametrize("pair", PAIRS, ids=["-".join(p) for p in PAIRS])
def test_liggghts_binary_collision_matches_request(liggghts_exe: str, R_rho: float, pair: tuple[str, str]) -> None:
    from granmix.scenes.collision import measure_collision

    scene = load_scene("tiny", {"species": {"R_rho": R_rho, "R_d": 1.5}, "feed": {"c_l": 0.5}})
    result = measure_collision(scene, pair, steps_per_collision=1000, liggghts=liggghts_exe)
    assert abs(result.t_c_error) < 0.01, result
    assert abs(result.restitution_error) < 0.01, result


@pytest.mark.liggghts
@pytest.mark.parametrize("species", ["small", "large"])
def test_liggghts_mesh_wall_collision_matches_request(liggghts_exe: str, species: str) -> None:
    from granmix.scenes.collision import measure_collision

    scene = load_scene("tiny", {"species": {"R_rho": 3.0}, "feed": {"c_l": 0.5}})
    result = measure_collision(scene, (species, "wall"), wall="mesh", liggghts=liggghts_exe)
    assert abs(result.t_c_error) < 0.01, result
    assert abs(result.restitution_error) < 0.01, result


@pytest.mark.liggghts
def test_liggghts_collision_detects_wrong_damping(liggghts_exe: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The measurement has teeth: doubling gamma_n (a unit slip) is caught."""
    import granmix.scenes.heap as scenes
    from granmix.scenes.collision import measure_collision

    real_derive = scenes.derive

    def doubled_damping(scene):
        d = real_derive(scene)
        d["contacts"] = [[dict(c, gamma_n=2.0 * c["gamma_n"]) for c in row] for row in d["contacts"]]
        return d

    monkeypatch.setattr(scenes, "derive", doubled_damping)
    result = measure_collision(load_scene("tiny", {"feed": {"c_l": 0.5}}), ("small", "small"), liggghts=liggghts_exe)
    assert abs(result.restitution_error) > 0.5
