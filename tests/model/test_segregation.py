"""The segregation-velocity model against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from granmix.model.coefficients import CoefficientSet, Validity
from granmix.core.errors import ModelError
from granmix.model.segregation import (
    MIXED_TOLERANCE,
    classify_direction,
    classify_pair,
    dimensionless_velocity,
    equilibrium_concentration,
    equilibrium_orientation,
    equilibrium_ratio,
    segregation_velocity,
)

PROV = {"source": "synthetic test set", "method": "closed form", "date": "2026-12-13", "engine": "none", "scene": "none"}
A, B, K, C2 = 0.1, 0.5, 1.0, 0.5  # c_l,eq = A + B ln R_rho - K ln R_d


def synthetic() -> CoefficientSet:
    return CoefficientSet.polynomial([[-C2 * A, -C2 * B], [C2 * K, 0.0]], [[C2]], PROV, Validity((1.0, 3.0), (0.1, 10.0), (0.0, 1.0)))


def test_velocity_formula_and_units():
    cs = CoefficientSet.constant(0.1, -0.2)
    c = np.linspace(0.0, 1.0, 11)
    w = segregation_velocity(c, 20.0, 1.5, 1.0, 0.002, cs)
    np.testing.assert_allclose(w, 20.0 * 0.002 * (1 - c) * (0.1 - 0.2 * c), atol=1e-16)
    assert w[-1] == 0.0  # a species cannot segregate from itself
    assert w.shape == c.shape


def test_equilibrium_closed_form_and_nan_outside():
    cs = synthetic()
    rd, rr = np.meshgrid(np.linspace(1.0, 3.0, 21), np.geomspace(0.1, 10.0, 31))
    exact = A + B * np.log(rr) - K * np.log(rd)
    ceq = equilibrium_concentration(rd, rr, cs)
    inside = (exact > 0) & (exact < 1)
    np.testing.assert_allclose(ceq[inside], exact[inside], atol=1e-14)
    assert np.all(np.isnan(ceq[~inside]))
    np.testing.assert_allclose(equilibrium_ratio(rd, rr, cs), exact, atol=1e-14)
    # w_l vanishes at c_l,eq
    np.testing.assert_allclose(dimensionless_velocity(ceq[inside], rd[inside], rr[inside], cs), 0.0, atol=1e-15)


def test_direction_on_both_sides_of_equilibrium():
    cs = synthetic()
    rd, rr = 1.5, 3.0
    ceq = A + B * np.log(rr) - K * np.log(rd)
    out = classify_direction(np.array([ceq - 0.1, ceq, ceq + 0.1, 1.0]), rd, rr, cs)
    assert out.tolist() == ["sinking", "mixed", "rising", "mixed"]  # C_2 > 0: rise above c_eq
    # the tolerance is on |w_l/(gamma_dot d_s)|
    dc = 0.9 * MIXED_TOLERANCE / (C2 * (1 - ceq))
    assert classify_direction(ceq + dc, rd, rr, cs) == "mixed"
    assert classify_direction(ceq + 3 * dc, rd, rr, cs) == "rising"
    assert classify_direction(ceq + 3 * dc, rd, rr, cs, tol=0.1) == "mixed"


def test_pair_classes_and_boundaries():
    cs = synthetic()
    rr = 2.0
    # c_eq = 0 boundary at ln R_d = (A + B ln R_rho)/K, c_eq = 1 boundary at ln R_d = (A + B ln R_rho - 1)/K < 0
    rd0 = np.exp((A + B * np.log(rr)) / K)
    eps = 1e-9
    assert classify_pair(rd0 * (1 + 1e-6), rr, cs) == "rising"
    assert classify_pair(rd0 * (1 - 1e-6), rr, cs) == "bidirectional"
    np.testing.assert_allclose(equilibrium_ratio(rd0, rr, cs), 0.0, atol=eps)
    rr1 = np.exp((1 - A) / B)  # c_eq = 1 boundary at R_d = 1
    assert classify_pair(1.0, rr1 * 1.001, cs) == "sinking"
    assert classify_pair(1.0, rr1 * 0.999, cs) == "bidirectional"
    assert classify_pair(1.5, 1.0, CoefficientSet.constant(0.0, 0.0)) == "neutral"
    assert equilibrium_orientation(1.0, rr1 * 0.999, cs) == "rise-above"
    assert equilibrium_orientation(1.0, 1.0, CoefficientSet.constant(0.1, -0.4)) == "sink-above"


def test_vectorised_shapes():
    cs = synthetic()
    c = np.full((3, 4), 0.3)
    assert classify_direction(c, np.full((3, 4), 1.5), 2.0, cs).shape == (3, 4)
    assert classify_pair(np.array([1.1, 1.5, 2.9]), np.array([0.2, 2.0, 9.0]), cs).shape == (3,)


def test_bad_input_is_refused():
    cs = synthetic()
    with pytest.raises(ModelError, match="c_l must lie in"):
        classify_direction(1.2, 1.5, 2.0, cs)
    with pytest.raises(ModelError, match="gamma_dot"):
        segregation_velocity(0.2, -1.0, 1.5, 2.0, 0.002, cs)
    with pytest.raises(ModelError, match="d_s"):
        segregation_velocity(0.2, 1.0, 1.5, 2.0, 0.0, cs)
    with pytest.raises(ModelError, match="R_d"):
        equilibrium_concentration(0.5, 2.0, cs)
    with pytest.raises(ModelError, match="R_rho"):
        equilibrium_concentration(1.5, -2.0, cs)
