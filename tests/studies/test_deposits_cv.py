"""The deposit fit's diffusion constant and its leave-one-point-out check
(granmix.studies.calibration.deposits: fit_diffusion, cross_validate).

Truth is the forward model: deposits built by a known law *and* a known diffusion
constant at two heap lengths, which is what separates ``A`` from ``C_1``, ``C_2`` (the
diffusion number grows with the length as the segregation number does, but saturates the
sorting differently)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from granmix.core.errors import ConfigError
from granmix.model.coefficients import load_coefficients
from granmix.studies.calibration.deposits import (DepositFit, cross_validate, cv_rms, deposit_cases, fit_deposits, polynomial_set,
                                                  predict_xbar)

TRUE_C1 = np.array([[0.05, -0.12], [0.30, -0.30]])
TRUE_C2 = np.array([[-0.08, 0.03], [0.26, 0.60]])
TRUE_A = 0.3
GRID = {"nx": 30, "nz": 10}
POINTS = [(1.25, 1.0), (1.25, 3.0), (1.5, 2.0), (1.5, 4.0), (2.0, 1.0), (2.0, 3.0), (2.5, 2.0), (2.5, 4.0)]


def _cases(widths: tuple[float, ...] = (0.2, 0.4), A: float = TRUE_A, grid: dict[str, int] | None = None) -> pd.DataFrame:
    rows = [{"case": f"w{w:g}-{i}-{c}", "scene": "synthetic", "R_d": rd, "R_rho": rr, "c_l": c, "width_m": w,
             "delta_m": 0.012, "d_s_m": 0.002, "q_m2_s": 2e-3, "xbar_l_dem_se": 0.004}
            for w in widths for i, (rd, rr) in enumerate(POINTS) for c in (0.1, 0.5)]
    t = pd.DataFrame(rows)
    truth = polynomial_set(TRUE_C1, TRUE_C2, diffusion={"A": A})
    t["xbar_l_dem"] = predict_xbar(t, truth, **(GRID if grid is None else grid))
    return t


def test_a_set_carries_its_diffusion_constant_into_the_solver() -> None:
    from granmix.model import continuum

    plain, with_A = polynomial_set(TRUE_C1, TRUE_C2), polynomial_set(TRUE_C1, TRUE_C2, diffusion={"A": TRUE_A})
    default = continuum.solve_heap(1.5, 1.0, 0.1, plain, L=0.4, delta=0.012, d_s=0.002, warn=False)
    explicit = continuum.solve_heap(1.5, 1.0, 0.1, plain, L=0.4, delta=0.012, d_s=0.002, A=continuum.A_DIFFUSION,
                                    warn=False)
    assert float(default.offset[0]) == float(explicit.offset[0])  # a set without the block: the model's 0.042
    sol = continuum.solve_heap(1.5, 1.0, 0.1, with_A, L=0.4, delta=0.012, d_s=0.002, warn=False)
    same = continuum.solve_heap(1.5, 1.0, 0.1, plain, L=0.4, delta=0.012, d_s=0.002, A=TRUE_A, warn=False)
    assert float(sol.offset[0]) == float(same.offset[0])
    assert float(sol.diffusion_number[0]) == pytest.approx(TRUE_A * 0.4 * 0.002**2 / 0.012**3, rel=1e-12)
    # stronger diffusion sorts a long heap less: the effect the fit uses
    assert float(sol.offset[0]) < float(default.offset[0]) - 0.02


def test_the_fit_finds_the_diffusion_constant_that_built_the_deposits() -> None:
    cases = _cases()
    start = polynomial_set(0.8 * TRUE_C1, 0.8 * TRUE_C2)  # and the model's 0.042, seven times too small
    fit = fit_deposits(cases, start, floor=0.0, fit_diffusion=True, **GRID)
    assert fit.A == pytest.approx(TRUE_A, rel=2e-2) and 0 < (fit.A_se or 0) < 0.1 * TRUE_A
    np.testing.assert_allclose(fit.C_1, TRUE_C1, atol=5e-3)
    np.testing.assert_allclose(fit.C_2, TRUE_C2, atol=1e-2)
    assert fit.dof == len(cases) - 9 and fit.covariance.shape == (8, 8) and fit.rms("train") < 1e-3
    assert fit.diffusion == {"A": fit.A, "A_se": fit.A_se}
    # without the parameter the law alone cannot build both lengths' deposits
    fixed = fit_deposits(cases, start, floor=0.0, **GRID)
    assert fixed.A is None and fixed.diffusion is None and fixed.rms("train") > 5 * fit.rms("train")


def _with_three_long_cases(A: float, grid: dict[str, int] | None = None) -> pd.DataFrame:
    """Four 20 cm mixtures of both feeds and three 40 cm mixtures of one feed: 11 cases, so that
    every fold keeps the 10 an 8-term law needs and one case has weight in the fit."""
    t = _cases((0.2, 0.4), A=A, grid=grid)
    pts = [POINTS[i] for i in (0, 2, 5, 7)]  # ratios that span the 4-term basis
    short = t[(t["width_m"] == 0.2) & pd.Series(list(zip(t["R_d"], t["R_rho"]))).isin(pts).to_numpy()]
    long = t[(t["width_m"] == 0.4) & (t["c_l"] == 0.1)].iloc[[2, 3, 5]]
    return pd.concat([short, long], ignore_index=True)


@pytest.fixture(scope="module")
def fitted() -> tuple[pd.DataFrame, DepositFit]:
    """The small table with the fixed-A model's own deposits (40 cm ones off the law), and its
    fit: made once for the tests that only read them."""
    from granmix.model.continuum import A_DIFFUSION

    cases = _with_three_long_cases(A_DIFFUSION)
    cases.loc[cases["width_m"] == 0.4, "xbar_l_dem"] += [0.01, -0.01, 0.02]
    return cases, fit_deposits(cases, polynomial_set(TRUE_C1, TRUE_C2), floor=0.0, **GRID)


def test_a_left_out_point_is_predicted_by_the_others_alone() -> None:
    from granmix.model.continuum import A_DIFFUSION

    cases = _with_three_long_cases(A_DIFFUSION)  # the fixed-A fit's own model: every fold can be exact
    wrong = ((cases["width_m"] == 0.4) & (cases["R_d"] == 2.0)).to_numpy()
    assert wrong.sum() == 1
    truth = float(cases.loc[wrong, "xbar_l_dem"].iloc[0])
    cases.loc[wrong, "xbar_l_dem"] = truth - 0.05  # wrong on purpose, and with an error that makes it count
    cases.loc[wrong, "xbar_l_dem_se"] = 1e-3
    fit = fit_deposits(cases, polynomial_set(TRUE_C1, TRUE_C2), floor=0.0, **GRID)
    out = cross_validate(cases, fit, widths=[0.4], jobs=2, **GRID)
    in_one = cross_validate(cases, fit, widths=[0.4], **GRID)
    np.testing.assert_array_equal(out["xbar_l_cv"].to_numpy(), in_one["xbar_l_cv"].to_numpy())  # folds in processes
    assert fit.cases["xbar_l_cv"].isna().all()  # a fit alone has no cross-validation
    at_40 = (out["width_m"] == 0.4).to_numpy()
    assert out.loc[at_40, "xbar_l_cv"].notna().all() and out.loc[~at_40, "xbar_l_cv"].isna().all()
    # the fit that saw the wrong value is pulled towards it; the fold that did not see it is not
    pulled = abs(float(out.loc[wrong, "xbar_l_fit"].iloc[0]) - truth)
    left_out = abs(float(out.loc[wrong, "xbar_l_cv"].iloc[0]) - truth)
    assert pulled > 0.01 and left_out < 2e-3
    assert float(out.loc[wrong, "residual_cv"].iloc[0]) == pytest.approx(left_out + 0.05, abs=2e-3)
    # the other two are predicted with the wrong value among the rest: worse than by the exact law
    r_cv, n = cv_rms(out[at_40 & ~wrong])
    assert n == 2 and r_cv > 1e-3


@pytest.mark.parametrize(("kwargs", "said"), [
    ({"widths": [0.3]}, "cross-validation width 0.3 m: no training case has it; allowed: 0.2, 0.4"),
    ({"widths": [0.4], "held_out_widths": [0.4]}, "cross-validation width 0.4 m: no training case has it"),
    ({"widths": [0.4], "jobs": 0}, "jobs = 0; allowed: an integer >= 1"),
    ({"widths": [0.4], "jobs": True}, "jobs = True"),
])
def test_a_cross_validation_that_cannot_be_made_is_refused_before_any_fold(kwargs, said, fitted,
                                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    from granmix.studies.calibration import deposits

    cases, fit = fitted
    held = tuple(kwargs.pop("held_out_widths", ()))
    if held:  # the fit's table as a fit that held the 40 cm cases out would have it
        roles = np.where(np.isclose(fit.cases["width_m"], 0.4), "held-out", "train")
        fit = dataclasses.replace(fit, cases=fit.cases.assign(role=roles))

    def no_fold(*a: object, **k: object) -> None:
        raise AssertionError("a fold ran before the settings were checked")

    monkeypatch.setattr(deposits, "_fold", no_fold)
    with pytest.raises(ConfigError, match="^tbl.csv: ") as err:
        cross_validate(cases, fit, source="tbl.csv", **kwargs, **GRID)
    assert said in str(err.value)


def test_the_command_fits_the_diffusion_cross_validates_and_says_how_to_regenerate(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    from granmix.cli import main
    from granmix.model import continuum
    from granmix.model.coefficients import save_coefficients

    for name, value in GRID.items():  # the command solves on the solver's default grid: a coarse one here
        monkeypatch.setattr(continuum, f"DEFAULT_{name.upper()}", value)
    t = _cases()
    cases = pd.concat([t[t["width_m"] == 0.2], t[(t["width_m"] == 0.4) & (t["c_l"] == 0.1)].iloc[[2, 3, 5]]],
                      ignore_index=True)
    src, kept, out, start = (tmp_path / n for n in ("cases.csv", "dep.cases.csv", "dep.yaml", "start.yaml"))
    cases.to_csv(src, index=False)
    save_coefficients(polynomial_set(1.05 * TRUE_C1, 0.95 * TRUE_C2, name="start", diffusion={"A": 0.25}), start)
    assert main(["calibrate", "fit-deposits", str(src), "-o", str(out), "--start", str(start), "--fit-diffusion",
                 "--cross-validate-width", "0.4", "--cases-out", str(kept)]) == 0
    said = capsys.readouterr().out
    cs = load_coefficients(out)
    assert cs.diffusion is not None and cs.diffusion["A"] == pytest.approx(TRUE_A, rel=0.02)
    assert f"A = {cs.diffusion['A']:.3f}" in said and "leave-one-point-out RMS" in said
    notes = cs.provenance["notes"]
    assert "--fit-diffusion --cross-validate-width 0.4" in notes and "over 3 cases" in notes
    assert "and the mixture diffusion constant A" in cs.provenance["method"]
    again = deposit_cases(str(kept))
    assert again["xbar_l_cv"].notna().sum() == 3 and (again["residual_cv"].dropna().abs() < 0.01).all()
    assert "diffusion: A = " in cs.describe()


@pytest.mark.parametrize(("argv", "said"), [
    (["--cross-validate-width", "0"], "--cross-validate-width = 0.0; allowed: a heap length > 0 m"),
    (["--cross-validate-width", "nan"], "--cross-validate-width = nan"),
    (["--jobs", "0"], "--jobs = 0; allowed: an integer >= 1"),
])
def test_the_command_refuses_bad_settings_before_reading_the_table(argv, said, tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from granmix.cli import main

    assert main(["calibrate", "fit-deposits", str(tmp_path / "absent.csv"), "-o", str(tmp_path / "x.yaml"), *argv]) != 0
    assert said in capsys.readouterr().err
