"""granmix validate: the model's prediction for each analysed heap run, with the depth it measured."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from granmix.core.errors import AnalysisError
from granmix.runs.rundir import render, write_metrics
from granmix.studies.validation import rms_by_set, validate_runs


def analysed(tmp: Path, name: str, xbar: float, delta: float | None, **species: float) -> Path:
    """A rendered paper-scene run directory with the metrics an analysis would leave."""
    out = render("paper", tmp / name, {"run": {"duration": 10}, "species": species})
    layer = {} if delta is None else {"delta_m": delta, "surface_speed_m_s": 0.11, "threshold_m_s": 0.014}
    write_metrics(out, {"xbar_l": xbar, "xbar_l_se": 0.01, "class": "rising", "simulated_time_s": 10.0,
                        "flowing_layer": layer})
    return out


def test_the_prediction_uses_the_measured_depth_and_the_table_says_so(tmp_path: Path) -> None:
    from granmix.model import continuum
    from granmix.model.coefficients import load_coefficients, shipped_or_path

    thin = analysed(tmp_path, "thin", 0.80, 0.010, R_rho=1.0)
    thick = analysed(tmp_path, "thick", 0.80, 0.030, R_rho=2.0)
    none = analysed(tmp_path, "none", 0.60, None, R_rho=3.0)
    table = validate_runs([thin, thick, none, thin], ["granmix-chute-v2"])
    assert len(table) == 3  # the repeated directory counts once
    assert list(table["delta_source"]) == ["measured", "measured", "5 d_l"]
    assert table["delta_m"].iloc[2] == pytest.approx(5 * 1.5 * 0.002)
    cs = load_coefficients(shipped_or_path("granmix-chute-v2"))
    for _, row in table.iterrows():
        sol = continuum.solve_heap(np.array([1.5]), np.array([row["R_rho"]]), np.array([0.1]), cs, L=0.4,
                                   delta=row["delta_m"], d_s=0.002, q=0.002, warn=False)
        assert row["xbar_l_model"] == pytest.approx(0.5 + float(sol.offset[0]))
    rms = rms_by_set(table)
    diff = (table["xbar_l_model"] - table["xbar_l_dem"]).to_numpy()
    assert rms["rms"].iloc[0] == pytest.approx(float(np.sqrt(np.mean(diff**2))))
    assert rms_by_set(table, min_width_m=0.5).empty  # no case is that wide


def test_directories_that_are_not_analysed_heaps_are_named_and_left_out(tmp_path: Path, capsys) -> None:
    bare = render("paper", tmp_path / "bare", {"run": {"duration": 10}})
    with pytest.raises(AnalysisError, match="none of the 2 directories"):
        validate_runs([bare, tmp_path / "missing"], ["granmix-chute-v2"])
    err = capsys.readouterr().err
    assert "no xbar_l in metrics.json" in err and "not a run directory" in err


def test_validate_writes_its_table_rms_and_figure(tmp_path: Path) -> None:
    from granmix.cli import main

    runs = [analysed(tmp_path, f"r{k}", x, 0.015, R_rho=r) for k, (x, r) in enumerate([(0.8, 1.0), (0.55, 2.0)])]
    assert main(["validate", *map(str, runs), "-o", str(tmp_path / "val")]) == 0
    cases = pd.read_csv(tmp_path / "val" / "cases.csv")
    from granmix.model.coefficients import SHIPPED_DIR

    shipped = {p.stem for p in SHIPPED_DIR.glob("*.yaml")}
    assert {"granmix-chute-v1", "granmix-chute-v2", "granmix-chute-v3"} <= shipped
    assert set(cases["coefficients"]) == shipped and len(cases) == 2 * len(shipped)
    assert {"case", "scene", "R_d", "R_rho", "c_l", "duration_s", "xbar_l_dem", "xbar_l_dem_se", "xbar_l_model",
            "coefficients", "delta_m"} <= set(cases.columns)
    assert (tmp_path / "val" / "validation.png").stat().st_size > 10_000
    assert len(pd.read_csv(tmp_path / "val" / "rms.csv")) == 2 * len(shipped)
    cross = pd.read_csv(tmp_path / "val" / "crossings.csv")  # both runs rise: no DEM crossing, a model one each
    assert {"R_d", "c_l", "R_rho_dem", "R_rho_dem_lo", "R_rho_dem_hi", "R_rho_model"} <= set(cross.columns)
    assert list(cross["note"]) == ["all rising"] * len(shipped) and np.all(cross["R_rho_model"] > 2)
    # a later session: the run directories are gone, the table carries the cases, and both profiles run
    for d in runs:
        shutil.rmtree(d)
    assert main(["validate", "--previous", str(tmp_path / "val" / "cases.csv"), "--coefficients", "granmix-chute-v2",
                 "--profile", "linear", "--profile", "exponential", "-o", str(tmp_path / "again")]) == 0
    again = pd.read_csv(tmp_path / "again" / "cases.csv")
    lin = again[again["profile"] == "linear"].reset_index(drop=True)
    before = cases[cases["coefficients"] == "granmix-chute-v2"].reset_index(drop=True)
    np.testing.assert_allclose(lin["xbar_l_model"], before["xbar_l_model"], rtol=1e-12)
    assert list(lin["delta_source"]) == ["measured", "measured"]
    exp = again[again["profile"] == "exponential"]
    np.testing.assert_allclose(exp["decay"], 1 / np.log(0.11 / 0.014), rtol=1e-5)  # as the table writes it
    assert set(again["model"]) == {"granmix-chute-v2, linear", "granmix-chute-v2, exponential"}


def test_an_earlier_table_must_hold_what_a_prediction_needs(tmp_path: Path) -> None:
    from granmix.core.errors import ConfigError
    from granmix.studies.validation import previous_cases

    pd.DataFrame({"case": ["a"], "R_d": [1.5]}).to_csv(tmp_path / "cases.csv", index=False)
    with pytest.raises(ConfigError, match=r"cases.csv: column\(s\) .*'d_s_m'.* missing"):
        previous_cases(tmp_path / "cases.csv")
    with pytest.raises(ConfigError, match="profile 'cubic'; allowed: linear, exponential"):
        validate_runs([], ["granmix-chute-v2"], profiles=["cubic"])


REPO = Path(__file__).resolve().parents[2]
ACCURACY = (REPO / "workflow" / "config" / "accuracy.yaml", REPO / "docs" / "accuracy" / "accuracy.csv")


def test_the_accuracy_study_joins_as_one_case_per_run_at_its_longest_duration() -> None:
    """Every run of the committed accuracy table that the scene limits allow, at its last
    analysed end time, with its scene's size and feed; the N = 10 runs (below the limits,
    study only) stay out."""
    from granmix.studies.accuracy.study import load_study
    from granmix.studies.validation import accuracy_cases

    study = load_study(ACCURACY[0])
    table = pd.read_csv(ACCURACY[1])
    cases = accuracy_cases(*ACCURACY)
    runs = {c["run_dir"].split(": run ")[1].split(" at ")[0]: c for c in cases}
    allowed = {r.id for r in study.runs if not r.study_only} & set(table.loc[table["xbar_l"].notna(), "run"])
    assert set(runs) == allowed and not any("-N10-" in r for r in runs)
    assert len({c["case"] for c in cases}) == len(cases)
    rising = runs["Rd1.5-Rrho1-c0.1-N20-W0.1"]
    last = table[table["run"] == "Rd1.5-Rrho1-c0.1-N20-W0.1"].sort_values("duration_s").iloc[-1]
    assert (rising["duration_s"], rising["xbar_l_dem"], rising["xbar_l_dem_se"]) == \
        (last["duration_s"], last["xbar_l"], last["uncertainty"])
    assert (rising["R_rho"], rising["c_l"], rising["width_m"], rising["d_s_m"]) == (1.0, 0.1, 0.1, 0.002)
    assert runs["Rd1.5-Rrho2-c0.6-N20-W0.4"]["width_m"] == 0.4  # the study's 40 cm heap


def test_accuracy_cases_are_predicted_with_the_models_own_depth(tmp_path: Path) -> None:
    from granmix.scenes.heap import FLOW_LAYER_DEPTH_D_L

    table = validate_runs([], ["granmix-chute-v2"], accuracy=[ACCURACY])
    assert len(table) > 10 and set(table["delta_source"]) == {f"{FLOW_LAYER_DEPTH_D_L:g} d_l"}
    assert np.allclose(table["delta_m"], FLOW_LAYER_DEPTH_D_L * table["R_d"] * table["d_s_m"])
    assert table["xbar_l_model"].notna().all()


def test_an_accuracy_table_of_another_study_is_refused(tmp_path: Path) -> None:
    from granmix.core.errors import ConfigError
    from granmix.studies.validation import accuracy_cases

    other = tmp_path / "accuracy.csv"
    text = ACCURACY[1].read_text()
    other.write_text(text.replace("Rd1.5-Rrho1-c0.1-N20-W0.1", "Rd9-Rrho1-c0.1-N20-W0.1"))
    with pytest.raises(ConfigError, match=r"accuracy.csv: run 'Rd9-Rrho1-c0.1-N20-W0.1' in column run: .* has no run"):
        accuracy_cases(ACCURACY[0], other)
    short = tmp_path / "short.csv"
    short.write_text("run,heap\nx,demo\n")
    with pytest.raises(ConfigError, match=r"short.csv: column\(s\) \['duration_s', 'xbar_l', 'uncertainty', 'class'\] missing"):
        accuracy_cases(ACCURACY[0], short)


def test_the_models_error_is_its_coefficients_errors_carried_through(tmp_path: Path) -> None:
    from granmix.model import continuum
    from granmix.model.coefficients import CoefficientSet, Validity, load_coefficients, save_coefficients

    run = analysed(tmp_path, "r3", 0.45, 0.015, R_rho=3.0)
    prov = {"source": "synthetic", "method": "closed form", "date": "2026-12-18", "engine": "none", "scene": "none"}
    # C_1 known to +-0.01 and C_2 to +-0.02 everywhere: a constant set with its covariance
    cs = CoefficientSet.polynomial([[-0.02]], [[0.15]], prov, Validity((1.0, 3.0), (0.5, 5.0), (0.0, 1.0)),
                                   name="syn", covariance=(np.array([[1e-4]]), np.array([[4e-4]])))
    path = save_coefficients(cs, tmp_path / "syn.yaml")
    bare = save_coefficients(CoefficientSet.polynomial([[-0.02]], [[0.15]], prov, cs.validity, name="bare"),
                             tmp_path / "bare.yaml")
    row, plain = (validate_runs([run], [str(p)]).iloc[0] for p in (path, bare))

    def xbar(C_1: float, C_2: float) -> float:
        sol = continuum.solve_heap(np.array([1.5]), np.array([3.0]), np.array([0.1]), CoefficientSet.constant(C_1, C_2),
                                   L=0.4, delta=0.015, d_s=0.002, q=0.002, warn=False)
        return 0.5 + float(sol.offset[0])

    d_1 = 0.5 * (xbar(-0.01, 0.15) - xbar(-0.03, 0.15))
    d_2 = 0.5 * (xbar(-0.02, 0.17) - xbar(-0.02, 0.13))
    assert row["xbar_l_model"] == pytest.approx(xbar(-0.02, 0.15))
    assert row["xbar_l_model_se"] == pytest.approx(float(np.hypot(d_1, d_2)), rel=1e-9)
    assert 0.005 < row["xbar_l_model_se"] < 0.05  # 0.01 in C_1 is worth about 0.02 in xbar_l here
    assert np.isnan(plain["xbar_l_model_se"]) and plain["xbar_l_model"] == pytest.approx(row["xbar_l_model"])
    # one fit made both surfaces: their correlation rho enters as 2 rho d_1 d_2
    for rho in (-0.9, 0.6):
        tied = CoefficientSet.polynomial([[-0.02]], [[0.15]], prov, cs.validity, name=f"tied{rho}",
                                         covariance=(np.array([[1e-4]]), np.array([[4e-4]]),
                                                     np.array([[rho * 0.01 * 0.02]])))
        got = validate_runs([run], [tied]).iloc[0]["xbar_l_model_se"]
        assert got == pytest.approx(float(np.sqrt(d_1**2 + d_2**2 + 2 * rho * d_1 * d_2)), rel=1e-9)
    shipped = validate_runs([run], ["granmix-chute-v2"]).iloc[0]
    assert shipped["xbar_l_model_se"] > 0  # the shipped set carries its covariance
    assert load_coefficients("granmix-chute-v2").has_errors


def layer_bins(case: str, R_rho: float, C_1: float, C_2: float, c_values: np.ndarray, *, R_d: float = 1.5,
               noise: float = 0.0, rng: np.random.Generator | None = None) -> pd.DataFrame:
    """Heap bins of one case whose ``y`` is ``(1 - c)(C_1 + C_2 c)`` (plus Gaussian noise of ``noise``)."""
    from granmix.measure.heap_layer import HEAP_TABLE_COLUMNS

    rows = []
    for k, c in enumerate(c_values):
        y = (1 - c) * (C_1 + C_2 * c) + (rng.normal(0.0, noise) if noise else 0.0)
        rows.append({"case": case, "role": "heap", "R_d": R_d, "R_rho": R_rho, "c_l0": 0.1, "seed": 1, "t_lo": 6.0,
                     "t_hi": 16.0, "z_d_l": -1.0 - k % 5, "n_blocks": 8, "n_large": 300, "n_small": 9000,
                     "solid_fraction": 0.55, "c_l": c, "c_l_se": 0.003, "shear_rate": 20.0, "shear_rate_se": 1.0,
                     "w_l": y * 20 * 0.002, "w_l_se": 0.0002, "dcdz": 0.0, "y": y, "y_se": 0.005, "y_diffusion": 0.0,
                     "x_lo_m": 0.1 * (k % 4), "x_hi_m": 0.1 * (k % 4 + 1), "inertial_number": 0.1, "u_m_s": 0.1,
                     "delta_m": 0.015})
    return pd.DataFrame(rows, columns=list(HEAP_TABLE_COLUMNS))


def test_an_own_layer_fit_carries_the_correlation_of_its_two_coefficients() -> None:
    """C_1 and C_2 come from one fit of (1 - c)(C_1 + C_2 c): over c_l 0.03-0.3 their
    estimates are strongly anticorrelated, and the set says by how much."""
    from granmix.studies.calibration.fit import fit_point
    from granmix.studies.calibration.heap import own_fit_sets

    c = np.linspace(0.03, 0.3, 16)
    bins = layer_bins("aa", 1.0, 0.14, -0.2, c, noise=0.004, rng=np.random.default_rng(7))
    cs = own_fit_sets(bins, x_min_m=0.0)["aa"]
    f = fit_point(bins["c_l"].to_numpy(), bins["y"].to_numpy(), bins["y_se"].to_numpy(), bins["c_l_se"].to_numpy())
    rho = float(cs.evaluate_correlation(1.5, 1.0))
    assert rho == pytest.approx(f.cov[0, 1] / np.sqrt(f.cov[0, 0] * f.cov[1, 1]), rel=1e-9)
    assert -1.0 < rho < -0.8


def test_a_cases_own_layer_fit_predicts_it_and_no_segregation_leaves_the_deposit_mixed(tmp_path: Path, capsys) -> None:
    from granmix.cli import main
    from granmix.model import continuum
    from granmix.model.coefficients import CoefficientSet
    from granmix.studies.calibration.heap import OWN_FIT
    from granmix.studies.calibration.runs import write_table

    points = [(0.8, {"R_rho": 1.0}), (0.4, {"R_rho": 3.0}), (0.5, {"R_rho": 2.0}), (0.5, {"R_rho": 2.0, "R_d": 2.0})]
    runs = [analysed(tmp_path, f"r{k}", x, 0.015, **sp) for k, (x, sp) in enumerate(points)]
    ids = list(validate_runs(runs, ["granmix-chute-v2"])["case"])
    c = np.linspace(0.03, 0.3, 16)
    bins = pd.concat([layer_bins(ids[0], 1.0, 0.14, -0.2, c),  # rising, noise-free
                      layer_bins(ids[1], 3.0, -0.06, 0.1, c),  # sinking
                      layer_bins(ids[2], 2.0, 0.1, 0.2, c[:2]),  # too few bins to fit
                      layer_bins(ids[3], 2.0, 0.0, 0.0, c, R_d=2.0)])  # no segregation at all
    write_table(bins, tmp_path / "bins.csv")
    assert main(["validate", *map(str, runs), "--coefficients", "granmix-chute-v2", "--own-fit",
                 str(tmp_path / "bins.csv"), "-o", str(tmp_path / "val")]) == 0
    # the feed region's bins (the first along bin, from 0 m) are left out by default: one of the two
    assert f"case {ids[2]}: 1 bin(s) pass the selection, a fit needs 3" in capsys.readouterr().err
    table = pd.read_csv(tmp_path / "val" / "cases.csv", dtype={"case": str})
    own = table[table["coefficients"] == OWN_FIT].set_index("case")
    assert list(own.index) == [ids[0], ids[1], ids[3]] and set(own["model"]) == {f"{OWN_FIT}, linear"}
    # the rising case: its own exact coefficients, carried into the continuum model unchanged
    sol = continuum.solve_heap(np.array([1.5]), np.array([1.0]), np.array([0.1]), CoefficientSet.constant(0.14, -0.2),
                               L=0.4, delta=0.015, d_s=0.002, q=0.002, warn=False)
    assert own.loc[ids[0], "xbar_l_model"] == pytest.approx(0.5 + float(sol.offset[0]), abs=1e-6)
    assert own.loc[ids[0], "xbar_l_model"] > 0.6 and 0 < own.loc[ids[0], "xbar_l_model_se"] < 0.05
    # no segregation velocity anywhere: a uniform feed lays a uniform deposit
    assert own.loc[ids[3], "xbar_l_model"] == pytest.approx(0.5, abs=1e-6)
    # an own fit holds at its case only; its crossing along the R_d = 1.5 row is the zero of
    # the line through its two cases' offsets (the case without a fit has none)
    a, b = (own.loc[i, "xbar_l_model"] - 0.5 for i in ids[:2])
    assert a > 0 > b
    cross = pd.read_csv(tmp_path / "val" / "crossings.csv").set_index("model")
    assert set(cross.index) == {"granmix-chute-v2, linear", f"{OWN_FIT}, linear"}
    assert cross.loc[f"{OWN_FIT}, linear", "R_rho_model"] == pytest.approx(1.0 + 2.0 * a / (a - b), rel=1e-4)
    assert set(pd.read_csv(tmp_path / "val" / "rms.csv")["model"]) == {"granmix-chute-v2, linear", f"{OWN_FIT}, linear"}
    # one case's bins in two tables: which fit is meant is not clear, so it is refused
    write_table(bins, tmp_path / "again.csv")
    assert main(["validate", *map(str, runs), "--own-fit", str(tmp_path / "bins.csv"), "--own-fit",
                 str(tmp_path / "again.csv"), "-o", str(tmp_path / "val2")]) == 2
    assert re.search(rf"--own-fit \S*again.csv: case {ids[0]} is also in \S*bins.csv", capsys.readouterr().err)
    assert not (tmp_path / "val2").exists()
    # with the feed region kept, the same case has its two bins
    assert main(["validate", *map(str, runs), "--coefficients", "granmix-chute-v2", "--own-fit",
                 str(tmp_path / "bins.csv"), "--own-fit-x-min", "0", "-o", str(tmp_path / "val3")]) == 0
    assert f"(--own-fit-x-min): case {ids[2]}: 2 bin(s) pass the selection" in capsys.readouterr().err
    # weighted by the flux too, noise-free bins still give their exact coefficients
    assert main(["validate", *map(str, runs), "--coefficients", "granmix-chute-v2", "--own-fit",
                 str(tmp_path / "bins.csv"), "--own-fit-flux-weights", "-o", str(tmp_path / "val5")]) == 0
    flux = pd.read_csv(tmp_path / "val5" / "cases.csv", dtype={"case": str})
    flux = flux[flux["coefficients"] == OWN_FIT].set_index("case")
    assert flux.loc[ids[0], "xbar_l_model"] == pytest.approx(own.loc[ids[0], "xbar_l_model"], abs=1e-6)
    # a selection outside the schema's range is refused before anything is predicted
    assert main(["validate", *map(str, runs), "--own-fit", str(tmp_path / "bins.csv"), "--own-fit-min-shear-rate", "2",
                 "-o", str(tmp_path / "val4")]) == 2
    assert "--own-fit-min-shear-rate 2.0: a fraction of the run's largest shear rate, allowed 0 to 1" in \
        capsys.readouterr().err
    assert not (tmp_path / "val4").exists()


def test_a_set_read_from_a_file_is_named_by_its_own_name_in_every_table(tmp_path: Path) -> None:
    """A set given as a path (a fit not yet shipped) carries its own name into the tables and
    the crossings, which are the shipped set's own where the file holds the same surfaces."""
    from granmix.cli import main
    from granmix.model.coefficients import SHIPPED_DIR

    text = (SHIPPED_DIR / "granmix-chute-v2.yaml").read_text()
    mine = tmp_path / "fit.yaml"
    mine.write_text(text.replace("name: granmix-chute-v2", "name: my-heap-fit", 1))
    runs = [analysed(tmp_path, f"r{k}", x, 0.015, R_rho=r) for k, (x, r) in enumerate([(0.6, 1.0), (0.45, 3.0)])]
    assert main(["validate", *map(str, runs), "--coefficients", str(mine), "--coefficients", "granmix-chute-v2",
                 "-o", str(tmp_path / "val")]) == 0
    cases = pd.read_csv(tmp_path / "val" / "cases.csv")
    assert set(cases["coefficients"]) == {"my-heap-fit", "granmix-chute-v2"}
    cross = pd.read_csv(tmp_path / "val" / "crossings.csv").set_index("model")
    mine_row, shipped_row = cross.loc["my-heap-fit, linear"], cross.loc["granmix-chute-v2, linear"]
    assert mine_row["R_rho_model"] == pytest.approx(shipped_row["R_rho_model"])
    assert 1.0 < mine_row["R_rho_dem"] < 3.0  # rising at 1, sinking at 3
