"""Contact constants: closed forms, and the real engine reproducing t_c and e."""

from __future__ import annotations

import math

import pytest

from granmix.scenes.layering import load_scene
from granmix.scenes.contacts import collision_time, pair_constants, restitution_of, type_matrix
from granmix.core.errors import ConfigError

MASS = 1000.0 * math.pi / 6 * 0.002**3


@pytest.mark.parametrize("e", [0.05, 0.2, 0.5, 0.9, 1.0])
@pytest.mark.parametrize("m_j", [MASS, 10 * MASS, None])
def test_constants_give_requested_collision(e: float, m_j: float | None) -> None:
    c = pair_constants(MASS, m_j, t_c=5e-4, restitution=e, kt_over_kn=2 / 7)
    assert collision_time(c.k_n, c.gamma_n, c.m_eff) == pytest.approx(5e-4, rel=1e-12)
    assert restitution_of(c.k_n, c.gamma_n, c.m_eff) == pytest.approx(e, rel=1e-12)
    assert c.k_t == pytest.approx(2 / 7 * c.k_n)


def test_stiffness_scales_with_effective_mass_and_damping_does_not() -> None:
    matrix = type_matrix([MASS, 8 * MASS], t_c=5e-4, restitution=0.2, kt_over_kn=0.3)
    ss, sl, ll, sw, lw = matrix[0][0], matrix[0][1], matrix[1][1], matrix[0][2], matrix[1][2]
    assert ss.m_eff == pytest.approx(MASS / 2)
    assert sl.m_eff == pytest.approx(8 * MASS / 9)
    assert sw.m_eff == pytest.approx(MASS) and lw.m_eff == pytest.approx(8 * MASS)
    assert ll.k_n / ss.k_n == pytest.approx(8.0)
    assert {round(c.gamma_n, 9) for row in matrix for c in row} == {round(ss.gamma_n, 9)}
    assert matrix[0][1] == matrix[1][0]


@pytest.mark.parametrize("kwargs, field", [({"t_c": 0.0}, "t_c"), ({"t_c": -1e-4}, "t_c"), ({"restitution": 0.0}, "restitution"), ({"restitution": 1.2}, "restitution")])
def test_bad_contact_values_are_refused(kwargs: dict[str, float], field: str) -> None:
    args = {"t_c": 5e-4, "restitution": 0.2, "kt_over_kn": 0.3} | kwargs
    with pytest.raises(ConfigError, match=field):
        pair_constants(MASS, MASS, **args)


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
