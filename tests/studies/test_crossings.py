"""Crossings from rising to sinking along a row of heap cases: the DEM's by interpolation, with
its 2-se interval, and the model's against a closed-form equilibrium."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from granmix.core.errors import AnalysisError
from granmix.studies.crossings import combine_repeats, dem_crossings, dem_points, model_crossing, zero_of


def row(R_rho: list[float], offset, se: float = 0.01, R_d: float = 1.5, width: float = 0.4) -> pd.DataFrame:
    return pd.DataFrame({"case": [f"c{R_d}-{r}-{k}" for k, r in enumerate(R_rho)], "R_d": R_d, "c_l": 0.1,
                         "width_m": width, "R_rho": R_rho, "xbar_l_dem": 0.5 + np.asarray(offset), "xbar_l_dem_se": se})


def test_a_linear_row_crosses_where_its_line_does_and_its_interval_is_the_lines_2_se_apart() -> None:
    R = [1.0, 2.0, 3.0, 4.0]
    off = 0.2 - 0.1 * (np.asarray(R) - 1.0)  # zero at R_rho = 3
    t = dem_crossings(row(R, off))
    assert t["R_rho_dem"].iloc[0] == pytest.approx(3.0)
    assert t["R_rho_dem_lo"].iloc[0] == pytest.approx(3.0 - 0.02 / 0.1)
    assert t["R_rho_dem_hi"].iloc[0] == pytest.approx(3.0 + 0.02 / 0.1)
    assert t["note"].iloc[0] == "bracketed" and t["density_ratios"].iloc[0] == "1 2 3 4"


def test_repeats_are_combined_and_rows_without_a_crossing_say_why() -> None:
    r, o, s = combine_repeats([1, 1, 3], [0.30, 0.32, -0.1], [0.01, 0.01, 0.02])
    assert list(r) == [1, 3] and o[0] == pytest.approx(0.31) and s[0] == pytest.approx(0.01 / np.sqrt(2))
    t = dem_crossings(pd.concat([row([1.0, 2.0], [0.3, 0.1]), row([1.0, 3.0], [-0.05, -0.1], R_d=2.0),
                                 row([1.0, 2.0], [0.3, -0.1], width=0.1)]), min_width_m=0.4)
    assert list(t["note"]) == ["all rising", "all sinking"]
    assert np.isnan(t["R_rho_dem"]).all()
    open_side = dem_crossings(row([1.0, 2.0, 3.0], [0.3, 0.01, -0.01], se=0.05))
    assert open_side["note"].iloc[0] == "crossing found; a side of its 2-se interval is open"
    assert np.isnan(zero_of(np.array([1.0, 2.0]), np.array([0.1, 0.2])))


def test_the_map_points_combine_repeats_and_claim_a_class_only_where_the_error_allows(tmp_path) -> None:
    from granmix.cli import main

    cases = pd.concat([row([1.0, 1.0, 2.0, 3.0], [0.30, 0.32, 0.01, -0.02], se=[0.01, 0.01, 0.002, 0.01]),
                       row([2.0], [0.2], width=0.2)])
    p = dem_points(pd.concat([cases, cases.assign(model="another")]))  # one row per model: counted once
    wide = p[p["width_m"] == 0.4].set_index("R_rho")
    assert list(wide["runs"]) == [2, 1, 1] and wide.loc[1.0, "offset"] == pytest.approx(0.31)
    assert wide.loc[1.0, "offset_se"] == pytest.approx(0.01 / np.sqrt(2))
    # 0.01 +- 2 x 0.002 lies inside the mixed band; -0.02 +- 2 x 0.01 reaches both sides of it
    assert list(wide["class"]) == ["rising", "mixed", "undecided (leans sinking)"]
    # the offset map draws one feed and one width of them (here one row: symbols, no contours)
    p.to_csv(tmp_path / "points.csv", index=False)
    assert main(["figure", "offset-map", "--points", str(tmp_path / "points.csv"), "--c-l", "0.1", "--width", "0.4",
                 "--coefficients", "none", "-o", str(tmp_path / "m.png")]) == 0 and (tmp_path / "m.png").exists()
    assert main(["figure", "offset-map", "--points", str(tmp_path / "points.csv"), "--c-l", "0.1",
                 "-o", str(tmp_path / "n.png")]) == 2  # two widths and no --width
    assert main(["figure", "offset-map", "--points", str(tmp_path / "points.csv"), "--c-l", "0.3", "--width", "0.4",
                 "-o", str(tmp_path / "n.png")]) == 2
    assert not (tmp_path / "n.png").exists()


def test_the_models_crossing_is_the_closed_form_equilibrium_density_ratio() -> None:
    """The synthetic set of tests/model/test_continuum.py has c_eq = A + B ln R_rho - K ln R_d: a feed
    at c_eq does not segregate, so the offset is zero at R_rho = exp((c_l - A + K ln R_d) / B)."""
    from granmix.model.coefficients import CoefficientSet, Validity

    A, B, K, C2 = 0.1, 0.5, 1.0, 0.5
    prov = {"source": "synthetic", "method": "closed form", "date": "2026-12-18", "engine": "none", "scene": "none"}
    cs = CoefficientSet.polynomial([[-C2 * A, -C2 * B], [C2 * K, 0.0]], [[C2]], prov,
                                   Validity((1.0, 3.0), (0.1, 10.0), (0.0, 1.0)))
    R = model_crossing(1.5, 0.1, cs, L=0.4, delta=0.015, d_s=0.002)
    assert R == pytest.approx(np.exp((0.1 - A + K * np.log(1.5)) / B), abs=2e-3)
    with pytest.raises(AnalysisError, match="allowed: 0 < low < high"):
        model_crossing(1.5, 0.1, cs, L=0.4, delta=0.015, d_s=0.002, bracket=(3.0, 1.0))


def _linear_fits(R_d: float, R0: float, k: float, s: float, ratios=(1.0, 2.0, 3.0, 4.0)) -> pd.DataFrame:
    """Point fits with C_2 = 0 and C_1 = k (R0 - R_rho) +- s: y(c) is linear in R_rho, its zero exactly R0."""
    return pd.DataFrame([{"role": "fit", "R_d": R_d, "R_rho": r, "C_1": k * (R0 - r), "C_1_se": s, "C_2": 0.0,
                          "C_2_se": 0.0, "cov_12": 0.0} for r in ratios])


def test_fit_crossings_are_the_zero_of_the_point_fits_with_their_2se_interval() -> None:
    from granmix.studies.crossings import fit_crossings

    fits = pd.concat([_linear_fits(1.5, 2.6, 0.05, 0.005), _linear_fits(2.0, 3.9, 0.05, 0.01),
                      _linear_fits(2.5, 9.0, 0.05, 0.005), _linear_fits(3.0, 2.0, 0.05, 0.005).iloc[:1]])
    held = _linear_fits(1.5, 1.0, 0.05, 0.005).assign(role="held_out")  # not a fit: ignored
    out = fit_crossings(pd.concat([fits, held]), 0.1).set_index("R_d")
    assert list(out.index) == [1.5, 2.0, 2.5]  # R_d = 3 has a single point
    row = out.loc[1.5]
    assert row["R_rho_fit"] == pytest.approx(2.6) and row["note"] == "bracketed"
    # y -+ 2 se = 0.9 (k (R0 - R) -+ 2 s): zeros at R0 -+ 2 s / k
    assert (row["R_rho_fit_lo"], row["R_rho_fit_hi"]) == (pytest.approx(2.4), pytest.approx(2.8))
    open_side = out.loc[2.0]
    assert open_side["R_rho_fit"] == pytest.approx(3.9) and math.isnan(open_side["R_rho_fit_hi"])  # 4.3 > 4
    assert open_side["note"].startswith("crossing found; a side")
    assert out.loc[2.5, "note"] == "all rising" and math.isnan(out.loc[2.5, "R_rho_fit"])
