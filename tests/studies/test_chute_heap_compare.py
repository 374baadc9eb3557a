"""Tests of granmix.studies.calibration.compare: the heap calibration beside the chute's.

The inertial number is checked against its closed form; the comparisons against
synthetic bins of a known truth, where the heap either follows the chute's law or departs
from it by a known amount in one range of the inertial number.
"""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from granmix.core.constants import GRAVITY
from granmix.core.errors import ConfigError
from granmix.studies.calibration.compare import (
    chute_inertial_number,
    inertial_comparison,
    point_comparison,
    point_y,
)
from granmix.studies.calibration.config import cases, load_calibration

REPO = Path(__file__).resolve().parents[2]
CHUTE_CONFIG = REPO / "workflow" / "config" / "calibration.yaml"
CHUTE_BINS = REPO / "granmix" / "data" / "coefficients" / "granmix-chute-v2.bins.csv"


@pytest.fixture(scope="module")
def chute_cases():
    return cases(load_calibration(CHUTE_CONFIG))


def test_the_chute_inertial_number_is_the_heap_tables_definition(chute_cases) -> None:
    case = chute_cases[0]
    sp, geo = case.scene["species"], case.scene["geometry"]
    d_s, d_l = sp["d_s"], sp["R_d"] * sp["d_s"]
    table = pd.DataFrame({"case": [case.id] * 3, "R_d": [sp["R_d"]] * 3, "c_l": [0.0, 1.0, 0.5],
                          "z_d_l": [2.0, 2.0, geo["depth"] + 0.5], "shear_rate": [-10.0, 10.0, 10.0]})
    got = chute_inertial_number(table, {case.id: case.scene})
    depth = (geo["depth"] - 2.0) * d_l
    p_over_rho = 0.6 * GRAVITY * math.cos(math.radians(geo["angle"])) * depth
    assert got.iloc[0] == pytest.approx(10.0 * d_s / math.sqrt(p_over_rho), rel=1e-12)  # |gamma_dot|, all small
    assert got.iloc[1] == pytest.approx(10.0 * d_l / math.sqrt(p_over_rho), rel=1e-12)  # all large
    assert math.isnan(got.iloc[2])  # above the settled bed's surface


def test_a_chute_bin_of_an_unknown_case_is_refused(chute_cases) -> None:
    table = pd.DataFrame({"case": ["0123456789"], "R_d": [1.5], "c_l": [0.1], "z_d_l": [1.0], "shear_rate": [5.0]})
    with pytest.raises(ConfigError, match=r"bins.csv: case '0123456789' is not a case of the chute calibration"):
        chute_inertial_number(table, {c.id: c.scene for c in chute_cases}, source="bins.csv")


def _fit_row(R_d: float, R_rho: float, C_1: float, C_2: float, se: float = 0.01) -> dict:
    return {"role": "fit", "R_d": R_d, "R_rho": R_rho, "C_1": C_1, "C_1_se": se, "C_2": C_2, "C_2_se": 2 * se,
            "cov_12": -0.5 * se * 2 * se, "c_min": 0.05, "c_max": 0.4}


def test_point_comparison_matches_equal_fits_and_flags_a_shifted_one() -> None:
    chute = pd.DataFrame([_fit_row(1.5, 1.0, 0.13, 0.04), _fit_row(1.5, 3.0, 0.0, 0.14), _fit_row(2.0, 2.0, 0.02, 0.3)])
    heap = pd.DataFrame([_fit_row(1.5, 1.0, 0.13, 0.04), _fit_row(1.5, 3.0, -0.06, 0.14),
                         _fit_row(2.5, 4.0, 0.0, 0.0)])  # (2.5, 4) has no chute fit
    out = point_comparison(heap, chute, c_l=0.1)
    assert list(zip(out["R_d"], out["R_rho"])) == [(1.5, 1.0), (1.5, 3.0)]
    same, shifted = out.iloc[0], out.iloc[1]
    assert same["z"] == 0.0 and same["agree"]
    assert same["y_heap"] == pytest.approx(0.9 * (0.13 + 0.004))
    y, se = point_y(pd.Series(_fit_row(1.5, 3.0, 0.0, 0.14)), 0.1)
    assert shifted["y_chute"] == pytest.approx(float(y)) and shifted["y_chute_se"] == pytest.approx(float(se))
    # the heap's C_1 is 0.06 lower: y lower by 0.9 * 0.06, in the two fits' combined errors
    assert shifted["y_heap"] - shifted["y_chute"] == pytest.approx(-0.054)
    assert shifted["z"] == pytest.approx(-0.054 / (math.sqrt(2) * float(se))) and not shifted["agree"]


def _bins(rng: np.random.Generator, n: int, truth, inertial: np.ndarray, se: float = 0.004) -> pd.DataFrame:
    c = rng.uniform(0.05, 0.6, n)
    y = truth(c, inertial) + rng.normal(0.0, se, n)
    return pd.DataFrame({"role": "fit", "R_d": 1.5, "R_rho": 2.0, "c_l": c, "inertial_number": inertial,
                         "y_fit": y, "y_se": se})


def test_inertial_comparison_matches_c_l_per_bin_and_finds_a_departure_in_one_range() -> None:
    rng = np.random.default_rng(11)
    C_1, C_2, b = 0.02, 0.18, -0.01  # chute law, and a residual trend b ln(I / 0.1) shared by both

    def law(c, i):
        return (1 - c) * (C_1 + C_2 * c) + b * np.log(i / 0.1)

    chute_i, heap_i = np.exp(rng.uniform(np.log(0.01), np.log(0.9), 4000)), np.exp(rng.uniform(np.log(0.01), np.log(0.29), 3000))
    chute = _bins(rng, chute_i.size, law, chute_i)
    heap = _bins(rng, heap_i.size, lambda c, i: law(c, i) + np.where(i < 0.03, 0.02, 0.0), heap_i)
    fits = pd.DataFrame([_fit_row(1.5, 2.0, C_1, C_2, se=0.0)])
    out = inertial_comparison(heap, chute, fits).set_index("I_lo")
    assert list(out.index) == [0.0, 0.03, 0.1, 0.3]
    assert out.loc[0.3, "n_heap"] == 0 and out.loc[0.3, "n_chute"] > 0  # the heap never reaches I = 0.3
    for lo in (0.03, 0.1):  # same law: the same residual in both, whatever the c_l of the bins
        assert abs(out.loc[lo, "z"]) < 3.5
    # the residual is the shared trend b ln(I / 0.1): positive at low I, negative at high I
    assert out.loc[0.03, "chute_residual"] > 0.004 and out.loc[0.3, "chute_residual"] < -0.006
    slow = out.loc[0.0]  # the heap departs by +0.02 below I = 0.03
    assert slow["heap_residual"] - slow["chute_residual"] == pytest.approx(0.02, abs=4 * slow["heap_residual_se"])
    assert slow["z"] > 5


def test_fit_heap_compares_with_the_shipped_chute(tmp_path: Path, monkeypatch, capsys: pytest.CaptureFixture[str]) -> None:
    from tests.studies.test_heap_calibration import GRID, synthetic_bins

    from granmix.cli import main
    from granmix.grids.cases import load_grid
    from granmix.studies.calibration.runs import write_table

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        grid = load_grid(GRID)
    monkeypatch.chdir(tmp_path)
    write_table(synthetic_bins(grid, np.random.default_rng(5)), tmp_path / "bins.csv")
    assert main(["calibrate", "fit-heap", str(GRID), "bins.csv", "-o", "heap.yaml", "--report", "report",
                 "--chute", str(CHUTE_CONFIG), str(CHUTE_BINS), "--date", "2026-12-18"]) == 0
    assert re.search(r"against the chute \(.*granmix-chute-v2.bins.csv\): \d+ of 16 point\(s\) agree within 2 errors "
                     r"at local c_l 0.1", capsys.readouterr().out)
    points = pd.read_csv(tmp_path / "report" / "chute-points.csv")
    assert len(points) == 16  # the heap grid's 4 x 4 points are all chute points
    shipped = pd.read_csv(REPO / "granmix" / "data" / "coefficients" / "granmix-chute-v2.fits.csv")
    row = shipped[(shipped["role"] == "fit") & (shipped["R_d"] == 1.5) & (shipped["R_rho"] == 3.0)].iloc[0]
    got = points[(points["R_d"] == 1.5) & (points["R_rho"] == 3.0)].iloc[0]
    assert got["y_chute"] == pytest.approx(float(point_y(row, 0.1)[0]), abs=1e-6)  # the shipped fit, refitted
    inertial = pd.read_csv(tmp_path / "report" / "chute-inertial.csv")
    assert set(inertial["I_lo"]) <= {0.0, 0.03, 0.1, 0.3} and (inertial["n_chute"] > 0).any()
