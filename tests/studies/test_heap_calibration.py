"""Tests of granmix.studies.calibration.heap and `granmix calibrate fit-heap`.

The bins are synthetic: every case of the shipped heap calibration grid gets bins of
``y = (1 - c)(C_1 + C_2 c)`` with ``C_1``, ``C_2`` planes in ``(ln R_d, ln R_rho)`` and
Gaussian noise of the stated error, so the fit has a known truth.
"""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from granmix.core.errors import ConfigError
from granmix.grids.cases import load_grid
from granmix.measure.heap_layer import HEAP_TABLE_COLUMNS
from granmix.model.coefficients import load_coefficients
from granmix.studies.calibration.heap import CHECK_SERIES, analyse_heap_table, assign_roles, width_checks
from granmix.studies.calibration.runs import write_table

REPO = Path(__file__).resolve().parents[2]
GRID = REPO / "workflow" / "config" / "heap-calibration.yaml"


def truth(R_d: float, R_rho: float) -> tuple[float, float]:
    """The synthetic coefficients (dimensionless)."""
    return 0.3 * math.log(R_d) - 0.15 * math.log(R_rho), 0.1 * math.log(R_rho)


@pytest.fixture(scope="module")
def grid():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the grid's soft-contact warnings are the scene's business
        return load_grid(GRID)


def synthetic_bins(grid, rng: np.random.Generator, *, check_shift: float = 0.0, n: int = 24) -> pd.DataFrame:
    """Bins of every case of ``grid``; the check series' bins shifted by ``check_shift`` in y."""
    rows = []
    for series in grid.series:
        shift = check_shift if series.name in CHECK_SERIES else 0.0
        c_feed = series.cases[0].scene["feed"]["c_l"]
        for case in series.cases:
            R_d, R_rho = case.params["species.R_d"], case.params["species.R_rho"]
            C_1, C_2 = truth(R_d, R_rho)
            # a feed at 0.1 fills the layer at low c_l, one at 0.5 at high c_l
            for k, c in enumerate(rng.uniform(0.02, 0.3, n) if c_feed < 0.3 else rng.uniform(0.3, 0.8, n)):
                se = 0.006
                y = (1 - c) * (C_1 + C_2 * c) + shift + rng.normal(0.0, se)
                rows.append({"case": case.id, "role": "heap", "R_d": R_d, "R_rho": R_rho, "c_l0": c_feed, "seed": 1,
                             "t_lo": 2.0, "t_hi": 10.0, "z_d_l": -1.0 - k % 6, "n_blocks": 8, "n_large": 200,
                             "n_small": 800, "solid_fraction": 0.56, "c_l": c, "c_l_se": 0.003, "shear_rate": 30.0,
                             "shear_rate_se": 1.0, "w_l": y * 30 * 0.002, "w_l_se": se * 0.06, "dcdz": 0.0, "y": y,
                             "y_se": se, "y_diffusion": 0.0, "x_lo_m": 0.05, "x_hi_m": 0.1,
                             "inertial_number": 0.1, "u_m_s": 0.2, "delta_m": 0.012})
    return pd.DataFrame(rows, columns=list(HEAP_TABLE_COLUMNS))


def test_the_heap_fit_recovers_known_surfaces_and_the_width_check_agrees(grid) -> None:
    table = assign_roles(grid, synthetic_bins(grid, np.random.default_rng(3)))
    assert set(table.loc[table["R_d"] == 1.25, "role"]) == {"fit"}
    assert (table["role"] == "check").sum() == 3 * 24  # the three full-width cases
    result = analyse_heap_table(table)
    s1, s2 = result["surfaces"]
    assert s1.a[1, 0] == pytest.approx(0.3, abs=0.02) and s1.a[0, 1] == pytest.approx(-0.15, abs=0.02)
    assert s2.a[0, 1] == pytest.approx(0.1, abs=0.03)
    fits = result["fits"]
    assert len(fits[fits["role"] == "fit"]) == 16 and len(fits[fits["role"] == "check"]) == 3
    widths = result["widths"]
    assert list(zip(widths["R_d"], widths["R_rho"])) == [(1.5, 1.0), (1.5, 2.0), (1.5, 3.0)]
    # the same truth at both widths: z is a standard normal draw (|z| <= 2, `agree`, in 95 % of draws)
    assert (widths["z"].abs() < 3).all(), widths
    for r in widths.itertuples():  # both widths give the truth at c_l = 0.1 within their errors
        C_1, C_2 = truth(r.R_d, r.R_rho)
        assert r.y_fit == pytest.approx(0.9 * (C_1 + 0.1 * C_2), abs=3 * r.y_fit_se)


def test_a_full_width_heap_that_segregates_otherwise_fails_the_width_check(grid) -> None:
    table = assign_roles(grid, synthetic_bins(grid, np.random.default_rng(4), check_shift=0.03))
    widths = analyse_heap_table(table)["widths"]
    assert widths["agree"].tolist() == [False, False, False] and (widths["z"] > 2).all()


def test_width_check_without_its_fit_point_is_listed_undecided() -> None:
    fits = pd.DataFrame([{"role": "check", "R_d": 1.5, "R_rho": 1.0, "C_1": 0.1, "C_1_se": 0.01, "C_2": 0.0,
                          "C_2_se": 0.05, "cov_12": 0.0}])
    row = width_checks(fits).iloc[0]
    assert row["agree"] is None and math.isnan(row["z"])
    assert row["y_check"] == pytest.approx(0.09) and row["y_check_se"] == pytest.approx(0.9 * math.hypot(0.01, 0.005))


def test_fit_heap_writes_a_set_with_provenance_and_the_check_tables(grid, tmp_path: Path, monkeypatch,
                                                                    capsys: pytest.CaptureFixture[str]) -> None:
    from granmix.cli import main

    monkeypatch.chdir(tmp_path)
    write_table(synthetic_bins(grid, np.random.default_rng(5)), tmp_path / "bins.csv")
    out = tmp_path / "granmix-heap-test.yaml"
    assert main(["calibrate", "fit-heap", str(GRID), str(tmp_path / "bins.csv"), "-o", str(out), "--report",
                 str(tmp_path / "report"), "--date", "2026-12-18"]) == 0
    assert re.search(r"width check: [0-3] of 3 full-width point\(s\) agree within 2 errors", capsys.readouterr().out)
    cset = load_coefficients(str(out))
    assert cset.name == "granmix-heap-test"
    assert cset.validity.R_d == (1.25, 2.5) and cset.validity.R_rho == (1.0, 4.0)
    assert 0.02 <= cset.validity.c_l[0] < 0.05 and 0.75 < cset.validity.c_l[1] <= 0.8
    C_1, C_2 = (float(v) for v in cset.evaluate(2.0, 2.0))
    assert (C_1, C_2) == pytest.approx(truth(2.0, 2.0), abs=0.01)
    prov = yaml.safe_load(out.read_text())["provenance"]
    assert "heap calibration heap-calibration" in prov["source"] and "bins.csv" in prov["source"]
    assert str(tmp_path) not in yaml.safe_dump(prov)  # no directory of the machine
    assert "Width check" in prov["notes"] and prov["date"] == "2026-12-18"
    # the regeneration runs series by series (the header's commands): a whole-grid snakemake
    # would run the check cases the 40 cm map shares a second time
    assert "header of" in prov["notes"] and "snakemake --configfile" not in prov["notes"]
    for name in ("fits.csv", "surface-checks.csv", "width-checks.csv", "fits.png"):
        assert (tmp_path / "report" / name).stat().st_size > 100


def test_bins_of_another_grid_and_an_unknown_check_series_are_refused(grid, tmp_path: Path) -> None:
    bins = synthetic_bins(grid, np.random.default_rng(6))
    stray = bins.copy()
    stray.loc[0, "case"] = "0123456789"
    with pytest.raises(ConfigError, match=r"bins.csv: case '0123456789' is not a case of grid heap-calibration"):
        assign_roles(grid, stray, source="bins.csv")
    with pytest.raises(ConfigError, match=r"check series 'check-80cm' is not in the grid; allowed: feed-0.1, feed-0.5"):
        assign_roles(grid, bins, check_series=["check-80cm"])


def test_fit_heap_admits_the_dilute_bins_when_asked_and_refuses_a_solid_fraction_out_of_range(
        grid, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from granmix.cli import main

    bins = synthetic_bins(grid, np.random.default_rng(6))
    bins.loc[bins.index[::4], "solid_fraction"] = 0.30  # a quarter of the bins from the dilute top of the layer
    write_table(bins, tmp_path / "bins.csv")
    counts = {}
    for phi in (None, 0.0):
        out = tmp_path / f"set-{phi}.yaml"
        extra = [] if phi is None else ["--min-solid-fraction", str(phi)]
        assert main(["calibrate", "fit-heap", str(GRID), str(tmp_path / "bins.csv"), "-o", str(out),
                     "--report", str(tmp_path / f"report-{phi}"), *extra]) == 0
        fits = pd.read_csv(tmp_path / f"report-{phi}" / "fits.csv")
        counts[phi] = int(fits["n"].sum())
        method = yaml.safe_load(out.read_text())["provenance"]["method"]
        assert f"solid fraction >= {0.45 if phi is None else 0:g}" in method
    assert counts[0.0] == len(bins) and counts[None] == len(bins) - len(bins.index[::4])
    capsys.readouterr()
    assert main(["calibrate", "fit-heap", str(GRID), str(tmp_path / "bins.csv"), "-o", str(tmp_path / "x.yaml"),
                 "--min-solid-fraction", "0.9"]) != 0
    err = capsys.readouterr().err
    assert "--min-solid-fraction 0.9" in err and "0 to 0.7" in err
    assert not (tmp_path / "x.yaml").exists()


def test_fit_heap_leaves_out_the_feed_zone_when_asked_and_refuses_a_cut_beyond_the_last_bin(
        grid, tmp_path: Path, monkeypatch, capsys: pytest.CaptureFixture[str]) -> None:
    from granmix.cli import main

    monkeypatch.chdir(tmp_path)
    bins = synthetic_bins(grid, np.random.default_rng(8))
    # four along bins of 5 cm; the first one (under the feed) lies by +0.05 in y
    along = np.arange(len(bins)) % 4
    bins["x_lo_m"], bins["x_hi_m"] = 0.05 * along, 0.05 * (along + 1)
    bins.loc[along == 0, "y"] += 0.05
    write_table(bins, tmp_path / "bins.csv")
    errors = {}
    for cut in (0.0, 0.03, None):  # None: the default, the grid's feed region (0.02 m)
        out = tmp_path / f"set-{cut}.yaml"
        extra = [] if cut is None else ["--x-min", str(cut)]
        assert main(["calibrate", "fit-heap", str(GRID), "bins.csv", "-o", str(out), "--report", f"report-{cut}",
                     *extra]) == 0
        fits = pd.read_csv(tmp_path / f"report-{cut}" / "fits.csv")
        assert int(fits["n"].sum()) == (len(bins) if cut == 0 else int((along > 0).sum()))
        C_1, C_2 = (float(v) for v in load_coefficients(str(out)).evaluate(2.0, 2.0))
        t_1, t_2 = truth(2.0, 2.0)
        errors[cut] = abs((1 - 0.1) * (C_1 + C_2 * 0.1) - (1 - 0.1) * (t_1 + t_2 * 0.1))
        prov = yaml.safe_load(out.read_text())["provenance"]
        if cut is None:
            assert "starting 0.02 m or more from the feed wall" in prov["method"]
            assert "-o set-None.yaml (the fit" in prov["notes"]  # the default needs no option
        elif cut:
            assert "starting 0.03 m or more from the feed wall" in prov["method"]
            assert "-o set-0.03.yaml --x-min 0.03 " in prov["notes"]  # the regeneration repeats the cut
        else:
            assert "in every along-surface bin" in prov["method"] and "--x-min 0 " in prov["notes"]
    # the contaminated quarter biases y(0.1) by about 0.05 / 4; without it the fit finds the truth
    assert errors[0.0] > 0.008 and errors[0.03] < 0.004 and errors[None] == errors[0.03], errors
    capsys.readouterr()
    assert main(["calibrate", "fit-heap", str(GRID), "bins.csv", "-o", "x.yaml", "--x-min", "0.2"]) != 0
    err = capsys.readouterr().err
    assert "bins.csv (--x-min): the along-bin cut x_min = 0.2 m leaves no along-surface bin" in err
    assert "allowed: 0 to 0.15 m" in err and not (tmp_path / "x.yaml").exists()


def test_the_fits_figure_draws_another_calibrations_point_fit_in_the_panel_of_its_point(grid) -> None:
    import matplotlib

    matplotlib.use("agg")
    import matplotlib.pyplot as plt

    from granmix.studies.calibration.report import fits_figure

    result = analyse_heap_table(assign_roles(grid, synthetic_bins(grid, np.random.default_rng(9), n=8)))
    other = pd.DataFrame([{"role": "fit", "R_d": 2.0, "R_rho": 3.0, "C_1": -0.04, "C_2": 0.5}])
    fig = fits_figure(result, other=other, other_label="chute point fit")
    try:
        dotted = {ax.get_title(): line for ax in fig.axes for line in ax.get_lines() if line.get_linestyle() == ":"}
        assert list(dotted) == [r"fit: $R_d = 2$, $R_\rho = 3$"]  # that panel alone
        c, y = dotted[r"fit: $R_d = 2$, $R_\rho = 3$"].get_data()
        np.testing.assert_allclose(y, (1 - c) * (-0.04 + 0.5 * c))
        assert "chute point fit" in [t.get_text() for t in fig.legends[0].get_texts()]
    finally:
        plt.close(fig)


def test_fit_heap_keeps_only_the_faster_sheared_bins_when_asked_and_says_so(grid, tmp_path: Path, monkeypatch,
                                                                            capsys: pytest.CaptureFixture[str]) -> None:
    from granmix.cli import main

    monkeypatch.chdir(tmp_path)
    bins = synthetic_bins(grid, np.random.default_rng(10))
    slow = bins.index[::4]
    bins.loc[slow, "shear_rate"] = 5.0  # a sixth of the others' 30 per second: kept at 0.1, not at 0.25
    write_table(bins, tmp_path / "bins.csv")
    for f, n in ((None, len(bins)), (0.25, len(bins) - len(slow))):
        extra = [] if f is None else ["--min-shear-rate", str(f)]
        out = tmp_path / f"set-{f}.yaml"
        assert main(["calibrate", "fit-heap", str(GRID), "bins.csv", "-o", str(out), "--report", f"r-{f}", *extra]) == 0
        assert int(pd.read_csv(tmp_path / f"r-{f}" / "fits.csv")["n"].sum()) == n
        prov = yaml.safe_load(out.read_text())["provenance"]
        assert f"shear rate >= {0.1 if f is None else f:g} of the run's largest" in prov["method"]
        assert ("--min-shear-rate 0.25" in prov["notes"]) == (f is not None)
    capsys.readouterr()
    assert main(["calibrate", "fit-heap", str(GRID), "bins.csv", "-o", "x.yaml", "--min-shear-rate", "1.5"]) != 0
    err = capsys.readouterr().err
    assert "--min-shear-rate 1.5: a fraction of the run's largest shear rate, allowed 0 to 1" in err
    assert not (tmp_path / "x.yaml").exists()


def test_fit_heap_weights_by_the_flux_when_asked_and_says_so(grid, tmp_path: Path, monkeypatch) -> None:
    """Half of each run's bins barely move forward (a tenth of the others' speed) and lie
    0.1 above the truth: weighted by their errors alone the fit goes halfway towards them,
    weighted by the flux as well it stays within 0.015 of the truth at c_l = 0.1."""
    from granmix.cli import main

    monkeypatch.chdir(tmp_path)
    bins = synthetic_bins(grid, np.random.default_rng(12))
    slow = bins.index[::2]
    bins.loc[slow, "u_m_s"] = 0.02
    bins.loc[slow, "y"] += 0.1
    write_table(bins, tmp_path / "bins.csv")
    miss = {}
    for flag in (False, True):
        out = tmp_path / f"set-{flag}.yaml"
        extra = ["--flux-weights"] if flag else []
        assert main(["calibrate", "fit-heap", str(GRID), "bins.csv", "-o", str(out), "--report", f"r-{flag}", *extra]) == 0
        fits = pd.read_csv(tmp_path / f"r-{flag}" / "fits.csv")
        fits = fits[fits["role"] == "fit"]
        miss[flag] = np.array([0.9 * (r.C_1 + 0.1 * r.C_2) - 0.9 * (truth(r.R_d, r.R_rho)[0] + 0.1 * truth(r.R_d, r.R_rho)[1])
                               for r in fits.itertuples()])
        prov = yaml.safe_load(out.read_text())["provenance"]
        assert ("share of the along flux" in prov["method"]) == flag and ("--flux-weights" in prov["notes"]) == flag
    assert np.all(miss[False] > 0.03) and np.all(np.abs(miss[True]) < 0.015)


def test_flux_weights_are_refused_for_a_table_without_the_along_speed() -> None:
    from granmix.core.errors import AnalysisError
    from granmix.measure.layer import select_bins

    chute_like = synthetic_bins(load_grid(GRID), np.random.default_rng(1)).drop(columns=["u_m_s"])
    assert len(select_bins(chute_like)) == len(chute_like)
    with pytest.raises(AnalysisError, match="flux weights need the along-surface speed u_m_s"):
        select_bins(chute_like, flux_weights=True)
