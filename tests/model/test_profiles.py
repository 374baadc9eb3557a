"""Speed shapes across the flowing layer: their integrals, the continuum model's limits and
conservation with each, and the e-folding length a threshold depth implies."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from granmix.core.errors import ModelError
from granmix.model.coefficients import CoefficientSet, Validity
from granmix.model.continuum import solve_heap
from granmix.model.profiles import SpeedProfile, decay_from_threshold, exponential, linear

PROV = {"source": "synthetic test set", "method": "closed form", "date": "2026-12-18", "engine": "none", "scene": "none"}


def rising() -> CoefficientSet:
    """Large particles rise at every concentration: w_l = gamma_dot d_s 0.1 (1 - c)."""
    return CoefficientSet.polynomial([[0.1, 0.0], [0.0, 0.0]], [[0.0]], PROV, Validity((1.0, 3.0), (0.1, 10.0), (0.0, 1.0)))


@pytest.mark.parametrize("profile", [linear(), exponential(0.2), exponential(0.5), exponential(3.0)])
def test_every_shape_carries_half_the_layer_and_its_shear_is_its_slope(profile: SpeedProfile) -> None:
    assert quad(lambda z: float(profile.g(z)), -1.0, 0.0)[0] == pytest.approx(0.5, rel=1e-12)
    assert float(profile.W(-1.0)) == pytest.approx(-0.5, rel=1e-12) and float(profile.W(0.0)) == 0.0
    Z = np.linspace(-0.95, -0.05, 7)
    h = 1e-6
    np.testing.assert_allclose(profile.shear(Z), (profile.g(Z + h) - profile.g(Z - h)) / (2 * h), rtol=1e-6)
    np.testing.assert_allclose((profile.W(Z + h) - profile.W(Z - h)) / (2 * h), profile.g(Z), rtol=1e-6)


def test_the_linear_shape_given_explicitly_is_the_default_solution() -> None:
    a = solve_heap(1.5, [1.0, 3.0], 0.1, rising(), L=0.4, delta=0.015, d_s=0.002, warn=False)
    b = solve_heap(1.5, [1.0, 3.0], 0.1, rising(), L=0.4, delta=0.015, d_s=0.002, warn=False, profile=linear())
    np.testing.assert_array_equal(a.c_dep, b.c_dep)


@pytest.mark.parametrize("decay", [0.15, 0.5, 2.0])
def test_an_exponential_layer_conserves_mass_keeps_bounds_and_does_nothing_without_segregation(decay: float) -> None:
    none = solve_heap(1.5, 2.0, 0.3, CoefficientSet.constant(0.0, 0.0), L=0.4, delta=0.015, d_s=0.002,
                      profile=exponential(decay))
    np.testing.assert_allclose(none.c_dep, 0.3, atol=1e-13)
    sol = solve_heap(1.5, 1.0, [0.1, 0.5, 0.9], rising(), L=0.4, delta=0.015, d_s=0.002, warn=False,
                     profile=exponential(decay))
    assert np.max(sol.mass_balance_error) < 1e-12
    assert np.all(sol.c_min >= -1e-9) and np.all(sol.c_max <= 1 + 1e-9)
    assert np.all(sol.offset > 0)  # large particles rise: deposited downstream


def test_a_plug_layer_has_no_shear_and_so_does_not_segregate() -> None:
    """As the e-folding length grows the shape tends to a plug (g = 1/2): the shear rate, and
    with it segregation and diffusion, vanish, and the deposit is the feed."""
    offsets = [float(solve_heap(1.5, 1.0, 0.3, rising(), L=0.4, delta=0.015, d_s=0.002, warn=False,
                                profile=exponential(d)).offset[0]) for d in (1.0, 10.0, 1000.0)]
    assert offsets[0] > offsets[1] > offsets[2] > 0
    assert offsets[2] < 1e-3


def test_the_decay_length_a_threshold_depth_implies_recovers_the_profile() -> None:
    """Sample an exponential layer of known e-folding length: the depth at which its speed
    falls to a threshold gives that length back."""
    us, lam = 0.12, 0.006  # surface speed m/s, e-folding length m
    vth = 0.014
    depth = lam * np.log(us / vth)  # where u = us exp(-d / lam) reaches vth
    assert decay_from_threshold(us, vth) * depth == pytest.approx(lam, rel=1e-12)


@pytest.mark.parametrize("args, match", [(("cubic",), "kind is 'cubic'; allowed: 'linear', 'exponential'"),
                                         (("exponential", 0.0), "decay is 0.0; allowed"),
                                         (("exponential", None), "decay is None; allowed"),
                                         (("exponential", float("inf")), "decay is inf; allowed")])
def test_bad_shapes_are_refused(args: tuple, match: str) -> None:
    with pytest.raises(ModelError, match=match):
        SpeedProfile(*args)


@pytest.mark.parametrize("us, vth", [(0.01, 0.014), (0.1, 0.0), (float("nan"), 0.01)])
def test_bad_threshold_speeds_are_refused(us: float, vth: float) -> None:
    with pytest.raises(ModelError, match="allowed: 0 < threshold < surface speed"):
        decay_from_threshold(us, vth)
