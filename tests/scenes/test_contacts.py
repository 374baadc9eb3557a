"""Contact constants: closed forms (the real engine reproducing them: tests/scenes/test_collision.py)."""

from __future__ import annotations

import math

import pytest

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


@pytest.mark.liggghts
@pytest.mark.parametrize(("target", "limit"), [("nominal", False), ("delivered", False), ("nominal", True)])
def test_the_engine_delivers_what_contact_delivery_says_at_the_scenes_time_step(target: str, limit: bool,
                                                                                 liggghts_exe: str) -> None:
    """Binary collisions in LIGGGHTS at the scene's own N = 20, over contact phases: the
    mean restitution and duration are those granmix reports in ``derived.contact_delivery``
    (the nominal constants deliver about 8 % less than e; ``delivered`` gives e itself; a
    normal force that may not pull, ``limit_force``, delivers far more)."""
    from granmix.scenes.collision import INITIAL_GAP, measure_collision
    from granmix.scenes.heap import derive
    from granmix.scenes.layering import load_scene

    scene = load_scene("tiny", {"contacts": {"restitution_target": target, "limit_force": limit}})
    n = scene["run"]["steps_per_collision"]
    report = derive(scene)["contact_delivery"]
    dt = scene["contacts"]["t_c"] / n
    gap0 = INITIAL_GAP * 0.5 * scene["species"]["d_s"]
    base = round(gap0 / (0.1 * dt))
    phases = 8
    got = [measure_collision(scene, ("small", "small"), steps_per_collision=n, speed=gap0 / ((base + k / phases) * dt),
                             liggghts=liggghts_exe) for k in range(phases)]
    e_mean = sum(r.restitution for r in got) / phases
    t_mean = sum(r.t_c for r in got) / phases
    assert e_mean == pytest.approx(report["restitution"], rel=0.02)
    assert min(r.restitution for r in got) == pytest.approx(report["restitution_worst_phase"], rel=0.02)
    assert t_mean == pytest.approx(report["t_c_s"], rel=0.005)
    if target == "delivered":
        assert e_mean == pytest.approx(scene["contacts"]["restitution"], rel=0.02)
    elif limit:
        assert e_mean > 1.3 * scene["contacts"]["restitution"]
    else:
        assert e_mean < 0.95 * scene["contacts"]["restitution"]


def test_delivered_contact_converges_to_the_constants_and_inverts() -> None:
    """At a fine step the stepped collision is the continuous one; the solved input
    restitution delivers the target at each N, and grows as N falls."""
    from granmix.scenes.contacts import delivered_contact, input_restitution

    fine = delivered_contact(5e-4, 0.3, 2000)
    assert fine.t_c == pytest.approx(5e-4, rel=1e-3) and fine.restitution == pytest.approx(0.3, rel=2e-3)
    inputs = []
    for n in (10, 20, 40):
        e_in = input_restitution(0.3, n)
        assert delivered_contact(5e-4, e_in, n).restitution == pytest.approx(0.3, abs=1e-6)
        inputs.append(e_in)
    assert inputs[0] > inputs[1] > inputs[2] > 0.3
