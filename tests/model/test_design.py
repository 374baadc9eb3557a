"""Design inversions against closed forms, the robustness band, and the design command."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from granmix import cli
from granmix.model.coefficients import CoefficientSet, Validity, save_coefficients
from granmix.model.design import MIXED_BAND, density_ratio_for, equilibrium_for, robustness_band, size_ratio_for
from granmix.core.errors import ModelError, ValidityRangeWarning

PROV = {"source": "synthetic test set", "method": "closed form", "date": "2026-12-13", "engine": "none", "scene": "none"}
A, B, K, C2 = 0.1, 0.5, 1.0, 0.5  # c_l,eq = A + B ln R_rho - K ln R_d


def synthetic() -> CoefficientSet:
    return CoefficientSet.polynomial([[-C2 * A, -C2 * B], [C2 * K, 0.0]], [[C2]], PROV, Validity((1.0, 3.0), (0.1, 10.0), (0.0, 1.0)))


def humped() -> CoefficientSet:
    """c_l,eq = 0.5 - 4 (ln R_d - 0.4)^2 + 0.2 ln R_rho: two R_d solutions for some c_l."""
    # C_1 = -(0.5 - 4 (x - 0.4)^2 + 0.2 y) = -(0.5 - 0.64) - 3.2 x + 4 x^2 - 0.2 y
    return CoefficientSet.polynomial([[0.14, -0.2], [-3.2, 0.0], [4.0, 0.0]], [[1.0]], PROV, Validity((1.0, 3.0), (0.1, 10.0), (0.0, 1.0)))


@pytest.mark.parametrize("R_rho, c_l", [(2.5, 0.3), (1.0, 0.05), (8.0, 0.9)])
def test_size_ratio_closed_form(R_rho, c_l):
    inv = size_ratio_for(R_rho, c_l, synthetic())
    expect = np.exp((A + B * np.log(R_rho) - c_l) / K)
    assert inv.quantity == "R_d" and inv.reason is None
    np.testing.assert_allclose(inv.solutions, [expect], rtol=1e-12)
    assert inv.orientation.tolist() == ["rise-above"]


@pytest.mark.parametrize("R_d, c_l", [(1.5, 0.3), (1.0, 0.5), (2.5, 0.1)])
def test_density_ratio_closed_form(R_d, c_l):
    inv = density_ratio_for(R_d, c_l, synthetic())
    expect = np.exp((c_l - A + K * np.log(R_d)) / B)
    np.testing.assert_allclose(inv.solutions, [expect], rtol=1e-12)


def test_equilibrium_and_direction():
    eq = equilibrium_for(1.5, 2.0, synthetic(), c_l=0.3)
    np.testing.assert_allclose(eq.c_eq, A + B * np.log(2.0) - K * np.log(1.5), atol=1e-14)
    assert (eq.pair_class, eq.below, eq.above, eq.direction) == ("bidirectional", "sinking", "rising", "rising")
    uni = equilibrium_for(2.5, 0.5, synthetic())
    assert uni.pair_class == "rising" and np.isnan(uni.c_eq) and uni.below == uni.above == "rising"


def test_every_solution_is_found():
    cs = humped()
    c_l = 0.3
    inv = size_ratio_for(1.0, c_l, cs)
    half = np.sqrt((0.5 - c_l) / 4.0)
    np.testing.assert_allclose(inv.solutions, np.exp([0.4 - half, 0.4 + half]), rtol=1e-12)
    assert inv.orientation.tolist() == ["rise-above", "rise-above"]


def test_boundaries_of_the_unidirectional_regions():
    cs = synthetic()
    # c_l = 0: the c_l,eq = 0 boundary (C_1 = 0); c_l = 1: the c_l,eq = 1 boundary (C_1 + C_2 = 0)
    zero = size_ratio_for(2.0, 0.0, cs).solutions
    np.testing.assert_allclose(zero, [np.exp((A + B * np.log(2.0)) / K)], rtol=1e-12)
    one = density_ratio_for(1.2, 1.0, cs).solutions
    np.testing.assert_allclose(one, [np.exp((1.0 - A + K * np.log(1.2)) / B)], rtol=1e-12)


def test_no_solution_says_why():
    cs = synthetic()
    inv = size_ratio_for(0.2, 0.3, cs)  # c_eq < 0.3 for every R_d >= 1 at R_rho = 0.2: large always rise
    assert inv.solutions.size == 0 and "rise for every R_d" in inv.reason
    inv = density_ratio_for(1.0, 0.05, cs, search=(3.0, 10.0))  # c_eq > 0.65 there: large always sink
    assert inv.solutions.size == 0 and "sink for every R_rho" in inv.reason


def test_bad_design_input_is_refused():
    cs = synthetic()
    with pytest.raises(ModelError, match="R_rho"):
        size_ratio_for(0.0, 0.3, cs)
    with pytest.raises(ModelError, match="c_l must lie in"):
        size_ratio_for(2.0, 1.3, cs)
    with pytest.raises(ModelError, match="R_d"):
        density_ratio_for(0.8, 0.3, cs)
    with pytest.raises(ModelError, match="search range"):
        size_ratio_for(2.0, 0.3, cs, search=(0.5, 2.0))


def test_search_outside_validity_warns():
    with pytest.warns(ValidityRangeWarning):
        inv = size_ratio_for(2.0, 0.3, synthetic(), search=(1.0, 4.0))
    assert inv.outside_validity


def test_robustness_band_brackets_the_equilibrium():
    cs = synthetic()
    R_rho, c_l = 2.5, 0.3
    R_d = float(size_ratio_for(R_rho, c_l, cs).solutions[0])
    band = robustness_band(R_d, R_rho, c_l, cs, L=0.4, delta=5 * R_d * 0.002, d_s=0.002)
    assert band.reason is None
    assert abs(band.offset) < 1e-9  # a feed at c_l,eq does not segregate at all
    assert band.c_low < c_l < band.c_high
    assert 0.0 < band.drift_down < 0.2 and 0.0 < band.drift_up < 0.2
    from granmix.model.continuum import solve_heap

    ends = solve_heap(R_d, R_rho, np.array([band.c_low, band.c_high]), cs, L=0.4, delta=5 * R_d * 0.002, d_s=0.002)
    np.testing.assert_allclose(np.abs(ends.offset), MIXED_BAND, atol=2e-4)


def test_robustness_band_of_a_segregating_design():
    band = robustness_band(1.5, 0.5, 0.3, synthetic(), L=0.4, delta=0.015, d_s=0.002)
    assert band.reason is not None and "segregate" in band.reason and np.isnan(band.c_low)


# ----------------------------------------------------------------------------- command line


@pytest.fixture()
def coeff_file(tmp_path):
    return str(save_coefficients(synthetic(), tmp_path / "synthetic.yaml"))


def test_cli_design_three_ways(coeff_file, capsys):
    assert cli.main(["design", "--R-rho", "2.5", "--c-l", "0.3", "--coefficients", coeff_file]) == 0
    out = capsys.readouterr().out
    assert f"R_d = {np.exp(A + B * np.log(2.5) - 0.3):.6f}" in out
    assert cli.main(["design", "--R-d", "1.5", "--R-rho", "2", "--coefficients", coeff_file]) == 0
    out = capsys.readouterr().out
    assert f"c_l,eq = {A + B * np.log(2.0) - np.log(1.5):.6f}" in out and "rising for c_l > c_l,eq" in out
    assert cli.main(["design", "--R-d", "1.5", "--c-l", "0.3", "--coefficients", coeff_file, "--L", "0.4", "--d-s", "0.002"]) == 0
    out = capsys.readouterr().out
    assert f"R_rho = {np.exp((0.3 - A + np.log(1.5)) / B):.6f}" in out and "robustness band" in out and "drift" in out


def test_cli_design_notes_validity_and_refuses_bad_input(coeff_file, tmp_path, capsys):
    assert cli.main(["design", "--R-d", "1.5", "--R-rho", "20", "--coefficients", coeff_file]) == 0
    assert "note: coefficient set" in capsys.readouterr().out
    assert cli.main(["design", "--R-d", "1.5", "--coefficients", coeff_file]) == 2
    assert "exactly two of" in capsys.readouterr().err
    assert cli.main(["design", "--R-d", "0.5", "--R-rho", "2", "--coefficients", coeff_file]) == 2
    assert "R_d = d_l/d_s must be >= 1" in capsys.readouterr().err
    assert cli.main(["design", "--R-d", "1.5", "--R-rho", "2", "--coefficients", "none"]) == 2
    assert "this command needs a coefficient set" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    doc = synthetic().to_dict()
    del doc["provenance"]["engine"]
    bad.write_text(yaml.safe_dump(doc))
    assert cli.main(["design", "--R-d", "1.5", "--R-rho", "2", "--coefficients", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "engine" in err
