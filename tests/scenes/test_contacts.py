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
