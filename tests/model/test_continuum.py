"""Continuum heap solver: exact limits, conservation, bounds, stiff cases, refinement, predict command."""

from __future__ import annotations

import numpy as np
import pytest

from granmix import cli
from granmix.model.coefficients import CoefficientSet, Validity, save_coefficients
from granmix.model.continuum import A_DIFFUSION, N_BINS, bin_profile, solve_dimensionless, solve_heap
from granmix.core.errors import ModelError

PROV = {"source": "synthetic test set", "method": "closed form", "date": "2026-12-13", "engine": "none", "scene": "none"}
A, B, K, C2 = 0.1, 0.5, 1.0, 0.5  # c_l,eq = A + B ln R_rho - K ln R_d
SCENE = {"L": 0.4, "d_s": 0.002}


def synthetic() -> CoefficientSet:
    return CoefficientSet.polynomial([[-C2 * A, -C2 * B], [C2 * K, 0.0]], [[C2]], PROV, Validity((1.0, 3.0), (0.1, 10.0), (0.0, 1.0)))


def c_eq(R_d, R_rho):
    return A + B * np.log(R_rho) - K * np.log(R_d)


def binned_step(c: float, rising: bool) -> float:
    """20-bin xbar_l of a perfectly segregated deposit (physics brief §5)."""
    X = np.array([0.0, 1.0 - c, 1.0]) if rising else np.array([0.0, c, 1.0])
    prof = np.array([[0.0, 1.0]]) if rising else np.array([[1.0, 0.0]])
    cb = bin_profile(X, prof)
    centres = (np.arange(N_BINS) + 0.5) / N_BINS
    return float((cb * centres).sum() / cb.sum())


def test_no_segregation_gives_a_uniform_deposit():
    sol = solve_heap([1.0, 1.5, 3.0], [0.5, 2.0, 8.0], [0.1, 0.5, 0.9], CoefficientSet.constant(0.0, 0.0),
                     L=0.4, delta=0.015, d_s=0.002)
    np.testing.assert_allclose(sol.c_dep, np.array([[0.1], [0.5], [0.9]]) * np.ones_like(sol.c_dep), atol=1e-14)
    np.testing.assert_allclose(sol.xbar_binned, 0.5, atol=1e-13)
    np.testing.assert_allclose(sol.xbar, 0.5, atol=1e-13)


def test_feed_at_equilibrium_does_not_segregate():
    cs = synthetic()
    rd, rr = np.array([1.2, 1.5, 2.0]), np.array([2.0, 3.0, 6.0])
    sol = solve_heap(rd, rr, c_eq(rd, rr), cs, L=0.4, delta=5 * rd * 0.002, d_s=0.002)
    np.testing.assert_allclose(sol.offset, 0.0, atol=1e-12)


def test_mass_balance_in_every_case():
    cs = synthetic()
    rd, rr, cf = (a.ravel() for a in np.meshgrid([1.0, 1.5, 3.0], [0.1, 1.0, 3.0, 10.0], [0.0, 0.1, 0.6, 1.0]))
    sol = solve_heap(rd, rr, cf, cs, L=0.4, delta=5 * rd * 0.002, d_s=0.002, warn=False)
    assert np.max(sol.mass_balance_error) < 1e-6
    assert np.max(sol.mass_balance_error) < 1e-12  # in fact to round-off
    np.testing.assert_allclose(sol.c_bins.mean(axis=1), cf, atol=1e-12)


@pytest.mark.parametrize("c", [0.1, 0.3, 0.6])
def test_strong_segregation_approaches_perfect_limits(c):
    # strongly rising (R_rho = 0.1, R_d = 3) and strongly sinking (R_rho = 10, R_d = 1) with a
    # segregation number of 100 and little diffusion
    rd = np.array([3.0, 1.0])
    rr = np.array([0.1, 10.0])
    sol = solve_heap(rd, rr, c, synthetic(), L=5.0, delta=0.01, d_s=0.002, A=A_DIFFUSION / 100)
    np.testing.assert_allclose(sol.xbar, [1 - c / 2, c / 2], atol=0.005)
    np.testing.assert_allclose(sol.xbar_binned, [binned_step(c, True), binned_step(c, False)], atol=0.005)
    # weaker segregation stays further from the limit
    weak = solve_heap(rd, rr, c, synthetic(), L=0.05, delta=0.01, d_s=0.002)
    assert abs(weak.xbar[0] - 0.5) < abs(sol.xbar[0] - 0.5) and abs(weak.xbar[1] - 0.5) < abs(sol.xbar[1] - 0.5)


def test_offset_changes_sign_where_the_feed_crosses_equilibrium():
    cs = synthetic()
    rd, rr = 1.5, 3.0
    ce = float(c_eq(rd, rr))
    feeds = ce + np.array([-0.2, -0.05, -0.01, 0.0, 0.01, 0.05, 0.2])
    sol = solve_heap(rd, rr, feeds, cs, L=0.4, delta=0.015, d_s=0.002)
    signs = np.sign(np.round(sol.offset, 12))
    assert signs.tolist() == [-1, -1, -1, 0, 1, 1, 1]


def _stiff_batch():
    rd, rr, cf = (a.ravel() for a in np.meshgrid([1.0, 1.5, 3.0], [0.1, 0.5, 2.0, 10.0], [0.0, 1e-3, 0.3, 0.999, 1.0]))
    C1, C2_ = synthetic().evaluate(rd, rr, warn=False)
    # L d_s / delta^2 = 100 and diffusion 100x below the brief's A (delta = 7.5 d_s)
    lam = np.full(rd.shape, 100.0)
    dn = (A_DIFFUSION / 100) * lam / 7.5
    return lam, dn, rd, C1, C2_, cf


def test_stiff_extreme_cases_bounded_and_conservative():
    lam, dn, rd, C1, C2_, cf = _stiff_batch()
    X, cdep, cmin, cmax, _ = solve_dimensionless(lam, dn, rd, C1, C2_, cf, nx=40, nz=40)
    assert cmin.min() >= -1e-12 and cmax.max() <= 1 + 1e-12
    assert np.all(cdep >= -1e-12) and np.all(cdep <= 1 + 1e-12)
    np.testing.assert_allclose(cdep @ np.diff(X), cf, atol=1e-12)
    np.testing.assert_array_equal(cdep[cf == 0.0], 0.0)
    np.testing.assert_allclose(cdep[cf == 1.0], 1.0, atol=1e-14)


def test_stiff_cases_converge_under_refinement():
    lam, dn, rd, C1, C2_, cf = _stiff_batch()
    keep = (cf > 0) & (cf < 1) & (rd > 1.0) & (np.isin(np.round(rr_of_batch(), 6), [0.1, 2.0, 10.0]))
    args = (lam[keep], dn[keep], rd[keep], C1[keep], C2_[keep], cf[keep])
    xb = []
    for n in (20, 40, 80):
        X, cdep, *_ = solve_dimensionless(*args, nx=n, nz=n)
        cb = bin_profile(X, cdep)
        xb.append((cb * (np.arange(N_BINS) + 0.5) / N_BINS).sum(1) / cb.sum(1))
    d1 = np.max(np.abs(xb[1] - xb[0]))
    d2 = np.max(np.abs(xb[2] - xb[1]))
    assert d2 < 0.7 * d1
    assert d2 < 5e-3


def rr_of_batch():
    return np.meshgrid([1.0, 1.5, 3.0], [0.1, 0.5, 2.0, 10.0], [0.0, 1e-3, 0.3, 0.999, 1.0])[1].ravel()


def test_binned_profile_is_exact_for_piecewise_constant_input():
    X = np.array([0.0, 0.3, 0.71, 1.0])
    prof = np.array([[0.2, 0.9, 0.4]])
    cb = bin_profile(X, prof)
    assert cb.shape == (1, N_BINS)
    np.testing.assert_allclose(cb.mean(), prof[0] @ np.diff(X))
    np.testing.assert_allclose(cb[0, 6], (0.3 - 0.3) + 0.9)  # bin [0.30, 0.35] lies in the second interval


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"R_d": 0.9}, "R_d = d_l/d_s must be >= 1"),
        ({"R_rho": 0.0}, "R_rho = rho_l/rho_s must be > 0"),
        ({"c_feed": 1.2}, "c_l must lie in"),
        ({"c_feed": -0.1}, "c_l must lie in"),
        ({"L": -0.4}, "L must be"),
        ({"delta": 0.0}, "delta must be"),
        ({"d_s": -1.0}, "d_s must be"),
        ({"nx": 1}, "nx and nz must be >= 2"),
        ({"R_d": [1.5, 2.0], "R_rho": [1.0, 2.0, 3.0]}, "one length"),
    ],
)
def test_bad_input_is_refused(kwargs, match):
    args = {"R_d": 1.5, "R_rho": 2.0, "c_feed": 0.3, "L": 0.4, "delta": 0.015, "d_s": 0.002}
    args.update(kwargs)
    with pytest.raises(ModelError, match=match):
        solve_heap(args.pop("R_d"), args.pop("R_rho"), args.pop("c_feed"), synthetic(), **args)


def test_cli_predict_with_explicit_geometry(tmp_path, capsys):
    path = str(save_coefficients(synthetic(), tmp_path / "s.yaml"))
    out_csv = tmp_path / "bins.csv"
    code = cli.main(["predict", "--R-d", "1.5", "--R-rho", "2", "--c-l", "0.1", "--coefficients", path,
                     "--scene", "", "--L", "0.4", "--q", "0.002", "--d-s", "0.002", "-o", str(out_csv)])
    assert code == 0
    out = capsys.readouterr().out
    sol = solve_heap(1.5, 2.0, 0.1, synthetic(), L=0.4, delta=0.015, d_s=0.002)
    assert f"xbar_l = {sol.xbar_binned[0]:.4f} (20 bins)" in out and "mass balance" in out
    lines = out_csv.read_text().splitlines()
    assert lines[0] == "x_m,x_over_L,c_l" and len(lines) == N_BINS + 1


def test_cli_predict_with_a_scene(tmp_path, capsys):
    path = str(save_coefficients(synthetic(), tmp_path / "s.yaml"))
    assert cli.main(["predict", "--R-d", "1.5", "--R-rho", "2", "--c-l", "0.1", "--scene", "demo", "--coefficients", path]) == 0
    out = capsys.readouterr().out
    assert "L = 0.1 m" in out and "xbar_l" in out
    assert cli.main(["predict", "--R-d", "1.5", "--R-rho", "20", "--c-l", "0.1", "--scene", "demo", "--coefficients", path]) == 0
    assert "note: coefficient set" in capsys.readouterr().out
    assert cli.main(["predict", "--R-d", "1.5", "--R-rho", "2", "--c-l", "1.5", "--scene", "demo", "--coefficients", path]) == 2
    assert "c_l must lie in [0, 1]" in capsys.readouterr().err


def test_cli_predict_solves_with_the_sets_own_diffusion_constant_and_says_so(tmp_path, capsys):
    from granmix.model.coefficients import load_coefficients

    plain = synthetic()
    doc = plain.to_dict()
    doc["diffusion"] = {"A": 0.3}
    own = save_coefficients(type(plain).from_dict(doc), tmp_path / "a.yaml")
    argv = ["predict", "--R-d", "1.5", "--R-rho", "2", "--c-l", "0.1", "--scene", "", "--L", "0.4", "--d-s", "0.002"]
    assert cli.main([*argv, "--coefficients", str(own)]) == 0
    out = capsys.readouterr().out
    sol = solve_heap(1.5, 2.0, 0.1, plain, L=0.4, delta=0.015, d_s=0.002, A=0.3)
    assert "(A = 0.3, the set's own)" in out and f"xbar_l = {sol.xbar_binned[0]:.4f} (20 bins)" in out
    default = solve_heap(1.5, 2.0, 0.1, plain, L=0.4, delta=0.015, d_s=0.002)
    assert f"{default.xbar_binned[0]:.4f}" != f"{sol.xbar_binned[0]:.4f}"  # the printed value tells the two apart
    assert load_coefficients(own).diffusion == {"A": 0.3}
    assert cli.main([*argv, "--coefficients", str(save_coefficients(plain, tmp_path / "p.yaml"))]) == 0
    assert "(A = 0.042)" in capsys.readouterr().out
