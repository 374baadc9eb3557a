"""The continuum model inverted on heap deposits (granmix.studies.calibration.deposits).

Truth is the forward model itself: deposits a known polynomial law builds are given as
"DEM" values, and the inversion must find that law again, from a different start, while
held-out cases with wrong values must not move it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from granmix.core.errors import ConfigError
from granmix.model.coefficients import CoefficientSet, load_coefficients, save_coefficients
from granmix.studies.calibration.deposits import (deposit_cases, fit_deposits, polynomial_set, predict_xbar,
                                                  project_start)

TRUE_C1 = np.array([[0.05, -0.12], [0.30, -0.30]])
TRUE_C2 = np.array([[-0.08, 0.03], [0.26, 0.60]])
GRID = {"nx": 30, "nz": 10}


def _cases(width: float = 0.2, grid: dict[str, int] | None = None) -> pd.DataFrame:
    pts = [(1.25, 1.0), (1.25, 3.0), (1.5, 2.0), (1.5, 4.0), (2.0, 1.0), (2.0, 3.0), (2.5, 2.0), (2.5, 4.0)]
    rows = [{"case": f"w{width:g}-{i}-{c}", "scene": "synthetic", "R_d": rd, "R_rho": rr, "c_l": c, "width_m": width,
             "delta_m": 0.012, "d_s_m": 0.002, "q_m2_s": 2e-3, "xbar_l_dem_se": 0.004}
            for i, (rd, rr) in enumerate(pts) for c in (0.1, 0.5)]
    t = pd.DataFrame(rows)
    t["xbar_l_dem"] = predict_xbar(t, polynomial_set(TRUE_C1, TRUE_C2), **(GRID if grid is None else grid))
    return t


def test_the_inversion_finds_the_law_that_built_the_deposits_and_ignores_the_held_out_cases() -> None:
    train = _cases()
    held = _cases(0.4)
    truth_40 = held["xbar_l_dem"].to_numpy().copy()
    held["xbar_l_dem"] = 0.95  # wrong on purpose: held out, so it must not pull the fit
    cases = pd.concat([train, held], ignore_index=True)
    assert np.ptp(train["xbar_l_dem"]) > 0.2  # the law sorts: rising and sinking cases both
    start = polynomial_set(0.5 * TRUE_C1, -0.5 * TRUE_C2)  # half as strong, C_2 of the wrong sign
    fit = fit_deposits(cases, start, floor=0.0, held_out_widths=[0.4], **GRID)
    np.testing.assert_allclose(fit.C_1, TRUE_C1, atol=2e-3)
    np.testing.assert_allclose(fit.C_2, TRUE_C2, atol=5e-3)
    assert fit.chi2 < 1e-2 and fit.dof == len(train) - 8
    out = fit.cases.set_index("case")
    assert (out.loc[held["case"], "role"] == "held-out").all() and (out.loc[train["case"], "role"] == "train").all()
    np.testing.assert_allclose(out.loc[held["case"], "xbar_l_fit"], truth_40, atol=2e-3)
    assert fit.rms("train") < 1e-3 and fit.rms("held-out") > 0.2  # held out against its wrong values
    np.testing.assert_allclose(out["xbar_l_start"], predict_xbar(cases, start, **GRID), atol=1e-12)
    assert np.abs(out.loc[train["case"], "xbar_l_start"].to_numpy() - train["xbar_l_dem"].to_numpy()).max() > 0.05
    assert np.all(np.diag(fit.covariance) > 0)


def test_the_start_is_the_start_sets_law_projected_on_the_basis() -> None:
    cases = _cases()
    p = project_start(polynomial_set(TRUE_C1, TRUE_C2), cases, (2, 2))
    np.testing.assert_allclose(p, np.r_[TRUE_C1.ravel(), TRUE_C2.ravel()], atol=1e-12)
    const = project_start(CoefficientSet.constant(0.1, -0.2), cases, (2, 2))
    np.testing.assert_allclose(const, [0.1, 0, 0, 0, -0.2, 0, 0, 0], atol=1e-12)


def test_cases_of_mixed_heaps_in_any_row_order_get_their_own_solve() -> None:
    from granmix.model import continuum

    t = pd.concat([_cases(), _cases(0.4)], ignore_index=True)
    t["delta_m"] = np.linspace(0.009, 0.02, len(t))  # every case its own depth
    t = t.sample(frac=1.0, random_state=3)  # widths interleaved, labels no longer positions
    t.index = t.index * 7 + 5
    cs = polynomial_set(TRUE_C1, TRUE_C2)
    batch = predict_xbar(t, cs, **GRID)
    one = [0.5 + float(continuum.solve_heap(r.R_d, r.R_rho, r.c_l, cs, L=r.width_m, delta=r.delta_m, d_s=r.d_s_m,
                                            q=r.q_m2_s, warn=False, **GRID).offset[0]) for r in t.itertuples()]
    np.testing.assert_allclose(batch, one, atol=1e-4)  # a batch shares its steps: equal to the solver tolerance
    assert np.abs(np.diff(np.sort(one))).max() > 1e-2  # while the cases differ by far more


def test_the_covariance_follows_the_errors_and_is_scaled_by_a_poor_fit() -> None:
    """Exact data: doubling every DEM error quadruples the covariance (chi2/dof < 1, no
    scaling). Data off the law: the scaling by chi2/dof cancels the doubling."""
    t = _cases().iloc[::2].reset_index(drop=True)  # 8 cases of one feed each point, plus 2 below
    t = pd.concat([t, _cases().iloc[[1, 3]]], ignore_index=True)
    truth = polynomial_set(TRUE_C1, TRUE_C2)

    def cov(frame: pd.DataFrame, start: CoefficientSet = truth) -> np.ndarray:
        return fit_deposits(frame, start, floor=0.0, **GRID).covariance

    exact = cov(t)
    np.testing.assert_allclose(cov(t.assign(xbar_l_dem_se=2 * t["xbar_l_dem_se"])), 4 * exact, rtol=2e-2)
    off = t.assign(xbar_l_dem=t["xbar_l_dem"] + 0.03 * np.cos(np.arange(len(t)) * 2.1))
    poor = fit_deposits(off, truth, floor=0.0, **GRID)
    assert poor.chi2 / poor.dof > 4  # 0.03 off the law against 0.004 errors
    at_minimum = polynomial_set(poor.C_1, poor.C_2)  # the same minimum, reached at once
    np.testing.assert_allclose(cov(off.assign(xbar_l_dem_se=2 * off["xbar_l_dem_se"]), at_minimum), poor.covariance,
                               rtol=2e-2)


def test_a_held_out_case_needs_no_dem_result() -> None:
    t = pd.concat([_cases(), _cases(0.4).iloc[:2].assign(xbar_l_dem=np.nan, xbar_l_dem_se=np.nan)], ignore_index=True)
    fit = fit_deposits(t, polynomial_set(TRUE_C1, TRUE_C2), floor=0.0, held_out_widths=[0.4], **GRID)
    held = fit.cases[fit.cases["role"] == "held-out"]
    assert len(held) == 2 and held["xbar_l_fit"].between(0, 1).all() and np.isnan(fit.rms("held-out"))


@pytest.mark.parametrize(("change", "kwargs", "said"), [
    (lambda t: t.drop(columns="delta_m"), {}, "no column 'delta_m'"),
    (lambda t: t.assign(R_d=0.8), {}, "R_d = 0.8"),
    (lambda t: t.assign(R_d=["abc"] + [1.5] * (len(t) - 1)), {}, "R_d = 'abc'; allowed: a number"),
    (lambda t: t.assign(c_l=1.5), {}, "c_l = 1.5"),
    (lambda t: t.assign(delta_m=0.0), {}, "delta_m = 0.0"),
    (lambda t: t.assign(xbar_l_dem_se=np.nan), {}, "xbar_l_dem_se = nan; allowed: a finite value >= 0"),
    (lambda t: t.assign(xbar_l_dem_se=-0.01), {}, "xbar_l_dem_se = -0.01"),
    (lambda t: t.assign(xbar_l_dem=np.nan), {}, "xbar_l_dem = nan; allowed: 0 to 1 for a training case"),
    (lambda t: pd.concat([t, t.iloc[:1]]), {}, "appears twice"),
    (lambda t: t, {"held_out_widths": [0.3]}, "held-out width 0.3 m: no case has it; allowed: 0.2"),
    (lambda t: t.assign(role="held-out"), {}, "has role 'held-out' in the table but is a training case here"),
    (lambda t: t.iloc[:9], {}, "9 training cases for 8 parameters; allowed: at least 10"),
    (lambda t: t.assign(R_rho=1.0), {}, "determine 2 of the 4 terms"),
    (lambda t: t, {"floor": -0.01}, "floor = -0.01"),
    (lambda t: t, {"shape": (0, 2)}, "allowed: at least one power"),
    (lambda t: t.assign(xbar_l_dem_se=0.0), {"floor": 0.0}, "neither an error nor a floor"),
])
def test_a_table_or_setting_that_cannot_be_fitted_is_refused_before_any_solve(change, kwargs, said,
                                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    from granmix.model import continuum

    table = change(_cases())

    def no_solve(*a: object, **k: object) -> None:
        raise AssertionError("solved before the table was checked")

    monkeypatch.setattr(continuum, "solve_heap", no_solve)
    with pytest.raises(ConfigError, match="^tbl.csv: ") as err:
        fit_deposits(table, CoefficientSet.constant(0.0, 0.0), source="tbl.csv", **kwargs)
    assert said in str(err.value)


def test_a_validation_table_whose_rows_of_one_case_disagree_is_refused(tmp_path: Path) -> None:
    t = _cases()
    both = pd.concat([t.assign(model="a"), t.assign(model="b", xbar_l_dem=t["xbar_l_dem"] + 0.01)], ignore_index=True)
    both.to_csv(tmp_path / "cases.csv", index=False)
    with pytest.raises(ConfigError, match="xbar_l_dem differs between its rows; allowed: one DEM result per case"):
        deposit_cases(str(tmp_path / "cases.csv"))


def test_the_command_writes_a_set_whose_provenance_regenerates_it_from_its_own_table(tmp_path: Path) -> None:
    from granmix.cli import main

    cases = pd.concat([_cases(grid={}), _cases(0.4, grid={}).iloc[:2]], ignore_index=True)  # the solver's own grid
    # a validation table has one row per case and set: the DEM side is read once per case
    both = pd.concat([cases.assign(model="a, linear"), cases.assign(model="b, linear")], ignore_index=True)
    src = tmp_path / "cases.csv"
    both.to_csv(src, index=False)
    assert len(deposit_cases(str(src))) == len(cases)
    kept, out, start = tmp_path / "dep.cases.csv", tmp_path / "dep.yaml", tmp_path / "start.yaml"
    save_coefficients(polynomial_set(1.1 * TRUE_C1, 0.9 * TRUE_C2, name="start"), start)
    assert main(["calibrate", "fit-deposits", str(src), "-o", str(out), "--start", str(start),
                 "--hold-out-width", "0.4", "--cases-out", str(kept), "--floor", "0.002"]) == 0
    cs = load_coefficients(out)
    assert cs.name == "dep" and cs.has_errors
    assert cs.validity.R_d == (1.25, 2.5) and cs.validity.R_rho == (1.0, 4.0) and cs.validity.c_l == (0.1, 0.5)
    notes = cs.provenance["notes"]
    assert f"fit-deposits {kept}" in notes and "--hold-out-width 0.4" in notes and "--floor 0.002" in notes
    again = deposit_cases(str(kept))
    assert set(again["role"]) == {"train", "held-out"} and len(again) == len(cases)
    C1, C2 = cs.evaluate(np.array([1.5, 2.0]), np.array([2.0, 3.0]), warn=False)
    T1, T2 = polynomial_set(TRUE_C1, TRUE_C2).evaluate(np.array([1.5, 2.0]), np.array([2.0, 3.0]), warn=False)
    np.testing.assert_allclose(np.r_[C1, C2], np.r_[T1, T2], atol=1e-3)
