"""Coefficient sets: file format, provenance, interpolation, validity range."""

from __future__ import annotations

import copy
import warnings

import numpy as np
import pytest
import yaml

from granmix.model.coefficients import CoefficientSet, Validity, load_coefficients, log_basis, save_coefficients, schema_path
from granmix.core.errors import ConfigError, ModelError, ValidityRangeWarning

PROV = {"source": "synthetic test set", "method": "closed form", "date": "2026-12-13", "engine": "none", "scene": "none"}
# c_l,eq = 0.1 + 0.5 ln R_rho - ln R_d with C_2 = 0.5
A, B, K, C2 = 0.1, 0.5, 1.0, 0.5


def c_eq_exact(R_d, R_rho):
    return A + B * np.log(R_rho) - K * np.log(R_d)


def polynomial_set() -> CoefficientSet:
    return CoefficientSet.polynomial([[-C2 * A, -C2 * B], [C2 * K, 0.0]], [[C2]], PROV, Validity((1.0, 3.0), (0.1, 10.0), (0.0, 1.0)))


def document() -> dict:
    rd = [1.0, 1.5, 2.0, 3.0]
    rr = [0.1, 0.5, 1.0, 3.0, 10.0]
    LR, LP = np.meshgrid(np.log(rd), np.log(rr), indexing="ij")
    return {
        "format": "granmix-coefficients/1",
        "name": "grid-test",
        "provenance": dict(PROV),
        "validity": {"R_d": [1.0, 3.0], "R_rho": [0.1, 10.0], "c_l": [0.05, 0.95]},
        "surface": {
            "kind": "grid",
            "interpolation": "spline-ln",
            "R_d": rd,
            "R_rho": rr,
            "C_1": (-C2 * (A + B * LP - K * LR)).tolist(),
            "C_2": np.full(LR.shape, C2).tolist(),
        },
    }


def test_polynomial_surface_matches_closed_form():
    cs = polynomial_set()
    rd = np.array([1.0, 1.3, 2.2, 3.0])
    rr = np.array([0.1, 1.0, 2.5, 10.0])
    C1, C2_ = cs.evaluate(rd, rr)
    np.testing.assert_allclose(-C1 / C2_, c_eq_exact(rd, rr), rtol=0, atol=1e-14)


def test_grid_surface_reproduces_a_function_linear_in_the_logs():
    cs = CoefficientSet.from_dict(document())
    rd, rr = np.meshgrid(np.linspace(1.0, 3.0, 7), np.geomspace(0.1, 10.0, 9))
    C1, C2_ = cs.evaluate(rd, rr)
    np.testing.assert_allclose(-C1 / C2_, c_eq_exact(rd, rr), atol=1e-12)
    assert C1.shape == rd.shape


def test_grid_spline_is_smooth_between_nodes():
    doc = document()
    rd = np.array(doc["surface"]["R_d"])
    rr = np.array(doc["surface"]["R_rho"])
    LR, LP = np.meshgrid(np.log(rd), np.log(rr), indexing="ij")
    doc["surface"]["C_1"] = (np.sin(LR) * np.cos(LP)).tolist()
    cs = CoefficientSet.from_dict(doc)
    x = np.linspace(1.0, 3.0, 401)
    C1, _ = cs.evaluate(x, np.full_like(x, 0.7))
    second = np.diff(C1, 2)
    assert np.max(np.abs(second)) < 1e-3  # no kinks at the nodes


def test_yaml_round_trip(tmp_path):
    cs = CoefficientSet.from_dict(document(), origin="doc")
    path = save_coefficients(cs, tmp_path / "set.yaml")
    again = load_coefficients(path)
    assert again.provenance == cs.provenance
    assert again.validity == cs.validity
    np.testing.assert_allclose(again.evaluate(1.7, 2.0), cs.evaluate(1.7, 2.0))
    assert "source: synthetic test set" in again.describe()


@pytest.mark.parametrize("field", ["source", "method", "date", "engine", "scene"])
def test_missing_provenance_is_refused(tmp_path, field):
    doc = document()
    del doc["provenance"][field]
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError) as err:
        load_coefficients(path)
    assert str(path) in str(err.value) and "provenance" in str(err.value) and field in str(err.value)


def test_empty_provenance_and_bad_date_are_refused():
    doc = document()
    doc["provenance"]["source"] = "  "
    with pytest.raises(ConfigError, match="provenance.source"):
        CoefficientSet.from_dict(doc, origin="f.yaml")
    doc = document()
    doc["provenance"]["date"] = "2026-13-45"
    with pytest.raises(ConfigError, match="provenance.date"):
        CoefficientSet.from_dict(doc, origin="f.yaml")


def test_inconsistent_grid_is_refused():
    doc = document()
    doc["surface"]["C_2"] = doc["surface"]["C_2"][:-1]
    with pytest.raises(ConfigError, match=r"surface.C_2 has shape \(3, 5\).*\(4, 5\)"):
        CoefficientSet.from_dict(doc, origin="f.yaml")
    doc = document()
    doc["surface"]["R_rho"] = [0.1, 1.0, 0.5, 3.0, 10.0]
    with pytest.raises(ConfigError, match="surface.R_rho must hold at least 2 strictly increasing"):
        CoefficientSet.from_dict(doc, origin="f.yaml")


def test_validity_outside_grid_and_unknown_fields_are_refused():
    doc = document()
    doc["validity"]["R_d"] = [1.0, 4.0]
    with pytest.raises(ConfigError, match="outside the grid"):
        CoefficientSet.from_dict(doc, origin="f.yaml")
    doc = document()
    doc["surface"]["C3"] = [[0.0]]
    with pytest.raises(ConfigError, match="f.yaml: surface"):
        CoefficientSet.from_dict(doc, origin="f.yaml")
    doc = document()
    doc["validity"]["c_l"] = [0.0, 1.5]
    with pytest.raises(ConfigError, match="validity.c_l"):
        CoefficientSet.from_dict(doc, origin="f.yaml")


def test_not_a_mapping_and_missing_file(tmp_path):
    p = tmp_path / "list.yaml"
    p.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping at top level"):
        load_coefficients(p)
    with pytest.raises(ConfigError, match="cannot read"):
        load_coefficients(tmp_path / "absent.yaml")


def test_outside_validity_warns_and_inside_does_not():
    cs = CoefficientSet.from_dict(document())
    with warnings.catch_warnings():
        warnings.simplefilter("error", ValidityRangeWarning)
        cs.evaluate(1.5, 2.0, c_l=0.5)
    with pytest.warns(ValidityRangeWarning, match="outside its validity range"):
        cs.evaluate(1.5, 2.0, c_l=0.99)
    with pytest.warns(ValidityRangeWarning):
        cs.evaluate(1.5, 20.0)
    assert bool(cs.outside(1.5, 20.0))


def test_bad_ratios_are_refused():
    cs = polynomial_set()
    with pytest.raises(ModelError, match="R_d must be >= 1"):
        cs.evaluate(0.9, 1.0)
    with pytest.raises(ModelError, match="R_rho must be > 0"):
        cs.evaluate(1.5, 0.0)


def test_schema_describes_every_field_and_forbids_extras():
    schema = yaml.safe_load(schema_path().read_text())

    def walk(node, path):
        if isinstance(node, dict):
            if node.get("type") == "object":
                assert node.get("additionalProperties") is False, path
            for name, sub in node.get("properties", {}).items():
                assert "description" in sub, f"{path}.{name} has no description"
                walk(sub, f"{path}.{name}")
            for i, sub in enumerate(node.get("oneOf", [])):
                walk(sub, f"{path}[{i}]")

    walk(schema, "")
    doc = copy.deepcopy(document())
    doc["extra"] = 1
    with pytest.raises(ConfigError, match="Additional properties"):
        CoefficientSet.from_dict(doc)


def test_the_surface_basis_is_the_one_the_set_evaluates_with():
    # one basis serves the set's values, its errors and the calibration's fit
    a = np.array([[0.1, -0.2, 0.05], [0.3, 0.02, -0.01]])
    rd, rr = np.meshgrid([1.0, 1.5, 3.0], [0.5, 1.0, 4.0], indexing="ij")
    phi = log_basis(rd, rr, a.shape)
    assert phi.shape == (3, 3, 6)
    np.testing.assert_allclose(phi[..., 0], 1.0)
    np.testing.assert_allclose(phi[..., 4], np.log(rd) * np.log(rr))  # i = 1, j = 1
    cs = CoefficientSet.polynomial(a, [[0.0]], PROV, Validity((1.0, 3.0), (0.5, 5.0), (0.0, 1.0)))
    np.testing.assert_allclose(phi @ a.ravel(), cs.evaluate(rd, rr)[0], rtol=1e-13)


def test_a_set_with_its_fits_covariance_gives_closed_form_errors_and_round_trips(tmp_path):
    # C_1 = a00 + a01 ln R_rho with V_1 = [[v0, c], [c, v1]]; C_2 = b00 with variance w
    v1 = np.array([[4e-4, -1e-4], [-1e-4, 9e-4]])
    v2 = np.array([[2.5e-3]])
    cs = CoefficientSet.polynomial([[0.1, -0.2]], [[0.3]], PROV, Validity((1.0, 3.0), (0.5, 5.0), (0.0, 1.0)),
                                   covariance=(v1, v2))
    assert cs.has_errors
    rr = np.array([0.5, 1.0, 3.0])
    ly = np.log(rr)
    se1, se2 = cs.evaluate_se(1.7, rr)
    np.testing.assert_allclose(se1, np.sqrt(4e-4 + ly**2 * 9e-4 - 2 * ly * 1e-4), rtol=1e-12)
    np.testing.assert_allclose(se2, 0.05, rtol=1e-12)
    back = load_coefficients(save_coefficients(cs, tmp_path / "c.yaml"))
    np.testing.assert_allclose(back.evaluate_se(1.7, rr)[0], se1, rtol=1e-12)
    up = cs.shifted(dC_1=0.01, dC_2=-0.02)  # a constant moves everywhere, the errors stay
    C1, C2 = cs.evaluate(2.0, rr)
    U1, U2 = up.evaluate(2.0, rr)
    np.testing.assert_allclose(U1 - C1, 0.01, atol=1e-15)
    np.testing.assert_allclose(U2 - C2, -0.02, atol=1e-15)
    np.testing.assert_allclose(up.evaluate_se(2.0, rr)[0], cs.evaluate_se(2.0, rr)[0])
    assert up.name == cs.name and "shifted" in up.origin


def test_a_set_without_errors_says_so_and_a_grid_set_cannot_be_shifted():
    assert not polynomial_set().has_errors
    assert np.isnan(polynomial_set().evaluate_se(1.5, 2.0)[0])
    grid = CoefficientSet.from_dict(document())
    assert not grid.has_errors and np.all(np.isnan(grid.evaluate_se([1.5, 2.0], 2.0)[1]))
    with pytest.raises(ModelError, match="only a polynomial set can be shifted; this one is a grid set"):
        grid.shifted(dC_1=0.1)


def test_a_cross_covariance_gives_the_closed_form_correlation_and_survives_save_and_shift(tmp_path):
    # C_1 = a00 + a01 ln R_rho (V_1), C_2 = b00 (V_2 = w), cross X = [[x0], [x1]]:
    # cov(C_1, C_2) = x0 + x1 ln R_rho
    v1 = np.array([[4e-4, -1e-4], [-1e-4, 9e-4]])
    v2 = np.array([[2.5e-3]])
    x = np.array([[-6e-4], [3e-4]])
    cs = CoefficientSet.polynomial([[0.1, -0.2]], [[0.3]], PROV, Validity((1.0, 3.0), (0.5, 5.0), (0.0, 1.0)),
                                   covariance=(v1, v2, x))
    rr = np.array([0.5, 1.0, 3.0])
    se1, se2 = cs.evaluate_se(1.7, rr)
    want = (-6e-4 + 3e-4 * np.log(rr)) / (se1 * se2)
    np.testing.assert_allclose(cs.evaluate_correlation(1.7, rr), want, rtol=1e-12)
    assert np.all(np.abs(want) < 1) and np.ptp(want) > 0.1
    back = load_coefficients(save_coefficients(cs, tmp_path / "c.yaml"))
    np.testing.assert_allclose(back.evaluate_correlation(1.7, rr), want, rtol=1e-12)
    np.testing.assert_allclose(cs.shifted(dC_1=0.01).evaluate_correlation(1.7, rr), want, rtol=1e-12)
    apart = CoefficientSet.polynomial([[0.1, -0.2]], [[0.3]], PROV, Validity((1.0, 3.0), (0.5, 5.0), (0.0, 1.0)),
                                      covariance=(v1, v2))
    np.testing.assert_allclose(apart.evaluate_correlation(1.7, rr), 0.0)  # fitted apart: independent
    assert np.all(np.isnan(polynomial_set().evaluate_correlation(1.7, rr)))  # no errors at all


@pytest.mark.parametrize("extra, message", [
    ({"C_12_cov": [[1e-5], [1e-5]]}, r"surface.C_12_cov is given without surface.C_1_cov and surface.C_2_cov"),
    ({"C_1_cov": [[1e-4, 0.0], [0.0, 1e-4]], "C_2_cov": [[1e-4]], "C_12_cov": [[1e-5, 1e-5]]},
     r"surface.C_12_cov must be the 2 x 1 cross-covariance .* got shape \(1, 2\)"),
])
def test_a_malformed_cross_covariance_is_refused(extra, message):
    doc = {"format": "granmix-coefficients/1", "name": "x", "provenance": dict(PROV),
           "validity": {"R_d": [1.0, 3.0], "R_rho": [0.5, 5.0], "c_l": [0.0, 1.0]},
           "surface": {"kind": "polynomial", "C_1": [[0.1, -0.2]], "C_2": [[0.3]], **extra}}
    with pytest.raises(ConfigError, match=message):
        CoefficientSet.from_dict(doc, origin="c.yaml")


@pytest.mark.parametrize("cov_1, cov_2, message", [
    ([[1e-4]], [[1e-4]], r"surface.C_1_cov must be the 2 x 2 symmetric covariance of surface.C_1's coefficients"),
    ([[1e-4, 0.0], [1e-5, 1e-4]], [[1e-4]], r"surface.C_1_cov must be the 2 x 2 symmetric"),
    ([[1e-4, 0.0], [0.0, 1e-4]], [[-1e-4]], r"surface.C_2_cov must be the 1 x 1 symmetric .* non-negative diagonal"),
    ([[1e-4, 0.0], [0.0, 1e-4]], None, r"surface.C_1_cov is given without surface.C_2_cov; give both or neither"),
])
def test_a_malformed_covariance_is_refused(cov_1, cov_2, message):
    doc = {"format": "granmix-coefficients/1", "name": "x", "provenance": dict(PROV),
           "validity": {"R_d": [1.0, 3.0], "R_rho": [0.5, 5.0], "c_l": [0.0, 1.0]},
           "surface": {"kind": "polynomial", "C_1": [[0.1, -0.2]], "C_2": [[0.3]], "C_1_cov": cov_1}}
    if cov_2 is not None:
        doc["surface"]["C_2_cov"] = cov_2
    with pytest.raises(ConfigError, match=message):
        CoefficientSet.from_dict(doc, origin="c.yaml")


def test_the_shipped_sets_carry_their_fits_covariance():
    for name in ("granmix-chute-v1", "granmix-chute-v2", "granmix-chute-v3"):
        cs = load_coefficients(name)
        se1, se2 = cs.evaluate_se(1.5, 3.0)
        assert cs.has_errors and 0.0 < se1 < 0.05 and 0.0 < se2 < 0.1


def test_a_fitted_diffusion_constant_round_trips_and_survives_a_shift(tmp_path):
    cs = CoefficientSet.polynomial([[0.1, -0.2]], [[0.3]], PROV, Validity((1.0, 3.0), (0.1, 10.0), (0.0, 1.0)),
                                   diffusion={"A": 0.36, "A_se": 0.1})
    back = load_coefficients(save_coefficients(cs, tmp_path / "d.yaml"))
    assert back.diffusion == {"A": 0.36, "A_se": 0.1} and back.shifted(dC_1=0.01).diffusion == back.diffusion
    assert "diffusion: A = 0.36 +- 0.1 (fitted with the set)" in back.describe()
    assert polynomial_set().diffusion is None and "diffusion" not in polynomial_set().to_dict()
    doc = document()
    assert CoefficientSet.from_dict(doc).diffusion is None  # a grid set may carry one as well, or not


@pytest.mark.parametrize(("block", "said"), [
    ({"A": 0.0}, "f.yaml: diffusion.A: 0.0 is less than or equal to the minimum of 0"),
    ({"A": -0.3}, "f.yaml: diffusion.A: -0.3 is less than or equal to the minimum of 0"),
    ({"A_se": 0.1}, "f.yaml: diffusion: 'A' is a required property"),
    ({"A": 0.3, "A_se": -0.1}, "f.yaml: diffusion.A_se: -0.1 is less than the minimum of 0"),
    ({"A": 0.3, "B": 1.0}, "f.yaml: diffusion: Additional properties are not allowed ('B' was unexpected)"),
    ({"A": float("nan")}, "diffusion.A"),
])
def test_a_bad_diffusion_block_is_refused_naming_the_field(block, said):
    doc = document()
    doc["diffusion"] = block
    with pytest.raises(ConfigError) as err:
        CoefficientSet.from_dict(doc, origin="f.yaml")
    assert said in str(err.value)
