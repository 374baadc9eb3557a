"""Calibration fits on synthetic data with known answers, surfaces, configuration checks and the shipped set."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from granmix.core.errors import AnalysisError, ConfigError
from granmix.core.ids import case_id
from granmix.measure.layer import TABLE_COLUMNS, select_bins
from granmix.model.coefficients import CoefficientSet, load_coefficients
from granmix.studies.calibration.build import analyse_table, build_set
from granmix.studies.calibration.config import cases, load_calibration, plan, runtime_minutes
from granmix.studies.calibration.fit import fit_point, fit_surface_poly, fit_table
from granmix.studies.calibration.runs import measure_cases, read_table, render_cases, run_cases, run_costs, write_table

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "granmix" / "data" / "coefficients" / "granmix-chute-v1.yaml"
QUICK = REPO / "workflow" / "config" / "calibration-quick.yaml"


def _synthetic_bins(C_1: float, C_2: float, rng: np.random.Generator, n: int = 40, sigma: float = 0.01,
                    cubic: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    c = rng.uniform(0.1, 0.9, n)
    se = sigma * rng.uniform(0.5, 1.5, n)
    y = (1 - c) * (C_1 + C_2 * c + cubic * c**2) + rng.normal(0.0, se)
    return c, y, se


def test_fit_recovers_known_coefficients_within_errors() -> None:
    rng = np.random.default_rng(3)
    c, y, se = _synthetic_bins(0.12, -0.3, rng)
    f = fit_point(c, y, se)
    assert abs(f.C_1 - 0.12) < 3 * f.C_1_se and abs(f.C_2 + 0.3) < 3 * f.C_2_se
    assert f.dof == 38 and 0.5 < f.chi2_dof < 1.6
    y_hat, err = f.predict(np.array([0.0, 1.0]))
    assert y_hat[0] == pytest.approx(f.C_1) and y_hat[1] == 0.0 and err[1] == 0.0


def test_errors_are_honest_over_many_seeds() -> None:
    """Like repeating the calibration with other seeds: about 68 % of fits fall within one error."""
    inside_1 = inside_2 = 0
    chi = []
    trials = 400
    for seed in range(trials):
        rng = np.random.default_rng(seed)
        c, y, se = _synthetic_bins(0.1, 0.2, rng, n=25)
        f = fit_point(c, y, se)
        inside_1 += abs(f.C_1 - 0.1) < f.C_1_se
        inside_2 += abs(f.C_2 - 0.2) < f.C_2_se
        chi.append(f.chi2_dof)
    # Binomial spread of the fraction over 400 trials is 0.023; allow about three of it.
    assert 0.60 < inside_1 / trials < 0.76
    assert 0.60 < inside_2 / trials < 0.76
    assert np.mean(chi) == pytest.approx(1.0, abs=0.05)


def test_understated_bin_errors_are_caught_by_the_chi2_scale() -> None:
    """Bin errors stated at half their size: chi2/dof near 4 and the scaled errors cover again."""
    inside = 0
    trials = 300
    for seed in range(trials):
        rng = np.random.default_rng(1000 + seed)
        c, y, se = _synthetic_bins(0.1, 0.2, rng, n=30)
        f = fit_point(c, y, se / 2)
        assert f.scale > 1
        inside += abs(f.C_1 - 0.1) < f.C_1_se
    assert 0.58 < inside / trials < 0.78


def test_cubic_term_flags_a_non_quadratic_curve() -> None:
    rng = np.random.default_rng(5)
    c, y, se = _synthetic_bins(0.1, -0.4, rng, n=60, sigma=0.004, cubic=0.6)
    f = fit_point(c, y, se)
    assert abs(f.cubic_C_3 - 0.6) < 3 * f.cubic_C_3_se
    assert abs(f.cubic_C_3) / f.cubic_C_3_se > 5 and f.chi2_dof > 1.5
    c, y, se = _synthetic_bins(0.1, -0.4, rng, n=60, sigma=0.004)
    g = fit_point(c, y, se)
    assert abs(g.cubic_C_3) / g.cubic_C_3_se < 3.5


def test_concentration_errors_widen_the_weights() -> None:
    rng = np.random.default_rng(8)
    c, y, se = _synthetic_bins(0.1, -0.3, rng)
    plain = fit_point(c, y, se)
    wide = fit_point(c, y, se, c_l_se=np.full(c.size, 0.05))
    assert wide.cov[0, 0] > plain.cov[0, 0]


def test_fit_refuses_bad_input() -> None:
    with pytest.raises(AnalysisError, match="at least 2 bins"):
        fit_point(np.array([0.5]), np.array([0.1]), np.array([0.01]))
    with pytest.raises(AnalysisError, match="positive finite error"):
        fit_point(np.array([0.2, 0.5]), np.array([0.1, 0.1]), np.array([0.01, 0.0]))


def test_polynomial_surface_reproduces_a_plane_in_the_logarithms() -> None:
    Rd, Rr = np.meshgrid([1.5, 2.0, 2.5], [1.0, 2.0, 3.0], indexing="ij")
    Rd, Rr = Rd.ravel(), Rr.ravel()
    true = 0.3 * np.log(Rd) - 0.2 * np.log(Rr) + 0.05 * np.log(Rd) * np.log(Rr)
    s = fit_surface_poly(Rd, Rr, true, np.full(Rd.size, 0.01), degree_R_d=1, degree_R_rho=1)
    np.testing.assert_allclose(s.a, [[0.0, -0.2], [0.3, 0.05]], atol=1e-12)
    val, err = s.predict(1.75, 1.5)
    assert float(val) == pytest.approx(0.3 * math.log(1.75) - 0.2 * math.log(1.5) + 0.05 * math.log(1.75) * math.log(1.5))
    assert float(err) > 0
    with pytest.raises(ConfigError, match="degree_R_d = 3"):
        fit_surface_poly(Rd, Rr, true, np.full(Rd.size, 0.01), degree_R_d=3, degree_R_rho=1)


def _table_from_model(rng: np.random.Generator, points: list | None = None) -> pd.DataFrame:
    """A measurement table from C = a ln R_d + b ln R_rho: by default a 2 x 2 grid, one held-out point and one repeat."""
    rows = []

    def coeffs(R_d: float, R_rho: float) -> tuple[float, float]:
        return 0.3 * math.log(R_d) - 0.15 * math.log(R_rho), 0.1 * math.log(R_rho)

    points = points or [("fit", 1.5, 1.0, 1), ("fit", 1.5, 3.0, 1), ("fit", 2.0, 1.0, 1), ("fit", 2.0, 3.0, 1),
                        ("held_out", 1.75, 2.0, 1), ("repeat", 1.5, 1.0, 2)]
    for role, R_d, R_rho, seed in points:
        C_1, C_2 = coeffs(R_d, R_rho)
        for k, c in enumerate(rng.uniform(0.15, 0.85, 30)):
            se = 0.01
            y = (1 - c) * (C_1 + C_2 * c) + rng.normal(0, se)
            rows.append({"case": f"{role}{R_d}{R_rho}{seed}{k // 10}", "role": role, "R_d": R_d, "R_rho": R_rho, "c_l0": 0.5,
                         "seed": seed, "t_lo": 0.5, "t_hi": 1.0, "z_d_l": 5.0, "n_blocks": 10, "n_large": 500, "n_small": 500,
                         "solid_fraction": 0.55, "c_l": c, "c_l_se": 0.002, "shear_rate": 10.0, "shear_rate_se": 0.3,
                         "w_l": y * 10 * 0.002, "w_l_se": se * 0.02, "dcdz": 0.0, "y": y, "y_se": se, "y_diffusion": 0.0})
    return pd.DataFrame(rows, columns=list(TABLE_COLUMNS))


def test_analysis_of_a_synthetic_table_recovers_the_surfaces_and_passes_its_checks(tmp_path: Path) -> None:
    cfg = load_calibration({"name": "synthetic", "fit": {"R_d": [1.5, 2.0], "R_rho": [1.0, 3.0]},
                            "held_out": [[1.75, 2.0]], "seed_repeat": {"points": [[1.5, 1.0]], "seeds": [2]}})
    table = _table_from_model(np.random.default_rng(11))
    path = write_table(table, tmp_path / "bins.csv")
    result = analyse_table(cfg, read_table(path))
    s1, s2 = result["surfaces"]
    assert s1.a[1, 0] == pytest.approx(0.3, abs=0.05) and s1.a[0, 1] == pytest.approx(-0.15, abs=0.05)
    held = result["checks"][result["checks"]["role"] == "held_out"].iloc[0]
    assert abs(held["z_1"]) < 3 and abs(held["z_2"]) < 3 and held["bins_chi2_n"] < 2
    assert abs(result["seeds"].iloc[0]["z_1"]) < 3
    cset = build_set(cfg, result, config_name="synthetic.yaml", date="2026-01-02")
    # An absolute path inside the working directory is recorded relative to it.
    inside = build_set(cfg, result, config_name=str(Path.cwd() / "cfg" / "synthetic.yaml"), date="2026-01-02")
    assert "(cfg/synthetic.yaml)" in inside.provenance["source"] and str(Path.cwd()) not in inside.provenance["notes"]
    again = CoefficientSet.from_dict(cset.to_dict())
    assert again.validity.R_d == (1.5, 2.0) and again.validity.R_rho == (1.0, 3.0)
    assert "synthetic.yaml" in again.provenance["notes"]
    C_1, _ = again.evaluate(1.5, 1.0)
    assert float(C_1) == pytest.approx(0.3 * math.log(1.5), abs=0.02)


def test_excluded_corner_is_not_run_and_caps_the_validity() -> None:
    from granmix.core.errors import ValidityRangeWarning

    cfg = load_calibration({"name": "corner", "fit": {"R_d": [1.5, 1.75, 2.0], "R_rho": [1.0, 3.0],
                                                      "exclude": [[2.0, 3.0]]},
                            "held_out": [[1.75, 2.0]], "seed_repeat": {"points": [[1.5, 1.0]], "seeds": [2]}})
    assert (2.0, 3.0) not in {(c.R_d, c.R_rho) for c in cases(cfg)}
    assert len([c for c in cases(cfg) if c.role == "fit"]) == 5 * len(cfg["c_l"])
    points = [("fit", a, b, 1) for a in (1.5, 1.75, 2.0) for b in (1.0, 3.0) if (a, b) != (2.0, 3.0)]
    table = _table_from_model(np.random.default_rng(5), points + [("held_out", 1.75, 2.0, 1), ("repeat", 1.5, 1.0, 2)])
    cset = build_set(cfg, analyse_table(cfg, table), config_name="corner.yaml", date="2026-01-02")
    again = CoefficientSet.from_dict(cset.to_dict())
    # The heaviest fitted point is (1.75, 3): 3 x 1.75^3.
    assert again.validity.mass_ratio == pytest.approx(3.0 * 1.75**3)
    assert "without [[2.0, 3.0]]" in again.provenance["notes"]
    assert "R_rho R_d^3 <= 16.0781" in again.validity.describe()
    with pytest.warns(ValidityRangeWarning):
        again.evaluate(2.0, 3.0)
    with pytest.raises(ConfigError, match=r"fit.exclude point \[2.5, 1.0\] is not on the grid"):
        load_calibration({"name": "x", "fit": {"R_d": [1.5, 2.0], "R_rho": [1.0, 3.0], "exclude": [[2.5, 1.0]]}})


def test_selection_drops_dilute_and_creeping_bins() -> None:
    t = _table_from_model(np.random.default_rng(2)).iloc[:10].copy()
    t.loc[t.index[0], "solid_fraction"] = 0.3
    t.loc[t.index[1], "shear_rate"] = 0.5
    t.loc[t.index[2], "n_blocks"] = 2
    t.loc[t.index[3], "y_diffusion"] = 0.5
    sel = select_bins(t)
    assert len(sel) == 7 and sel.loc[t.index[3], "y_fit"] == pytest.approx(t.loc[t.index[3], "y"] + 0.5)
    assert select_bins(t, diffusion_correction=False).loc[t.index[3], "y_fit"] == t.loc[t.index[3], "y"]


def test_configuration_checks_name_the_problem() -> None:
    base = {"name": "x", "fit": {"R_d": [1.5, 2.0], "R_rho": [1.0, 2.0]}}
    with pytest.raises(ConfigError, match="held_out point \\[1.5, 2.0\\] is on the fit grid"):
        load_calibration({**base, "held_out": [[1.5, 2.0]]})
    with pytest.raises(ConfigError, match="scene.species.R_d is set by the calibration grid"):
        load_calibration({**base, "scene": {"species": {"R_d": 2.0}}})
    with pytest.raises(ConfigError, match="strictly increasing"):
        load_calibration({**base, "fit": {"R_d": [2.0, 1.5], "R_rho": [1.0]}})
    with pytest.raises(ConfigError, match="seed_repeat point"):
        load_calibration({**base, "seed_repeat": {"points": [[3.0, 1.0]], "seeds": [5]}})


def test_cases_have_stable_ids_and_the_planned_count() -> None:
    cfg = load_calibration(QUICK)
    cs = cases(cfg)
    n_fit = len(cfg["fit"]["R_d"]) * len(cfg["fit"]["R_rho"]) * len(cfg["c_l"])
    assert len(cs) == n_fit + (len(cfg["held_out"]) + len(cfg["seed_repeat"]["points"])) * len(cfg["c_l"])
    assert len({c.id for c in cs}) == len(cs)
    assert [c.role for c in cs[:n_fit]] == ["fit"] * n_fit and cs[-1].role == "repeat"
    assert case_id(cs[0].scene, numbers="as-written") == cs[0].id


@pytest.mark.parametrize("name, config", [("granmix-chute-v1", "calibration-quick.yaml"),
                                          ("granmix-chute-v2", "calibration.yaml"),
                                          ("granmix-chute-v3", "calibration-v3.yaml")])
def test_case_ids_are_the_ones_the_shipped_tables_are_keyed_on(name: str, config: str) -> None:
    """The ids of ``cases()`` must not change: the shipped bins and costs tables name them."""
    cs = {c.id: c for c in cases(load_calibration(REPO / "workflow" / "config" / config))}
    costs = pd.read_csv(SHIPPED.with_name(f"{name}.costs.csv"), dtype={"case": str})
    assert set(costs["case"]) == set(cs)
    first = costs.iloc[0]
    case = cs[first["case"]]
    assert (case.role, case.R_d, case.R_rho, case.c_l, case.seed) == (
        first["role"], first["R_d"], first["R_rho"], first["c_l0"], first["seed"])
    bins = pd.read_csv(SHIPPED.with_name(f"{name}.bins.csv"), dtype={"case": str}, usecols=["case"])
    assert set(bins["case"]) <= set(cs)


def test_render_cases_writes_chute_run_directories_with_their_case_record(tmp_path: Path) -> None:
    from granmix.runs.rundir import read_case_record, read_scene_doc

    cfg = load_calibration(QUICK)
    case = cases(cfg)[1]
    dirs = render_cases(cfg, tmp_path, only=[case.id])
    assert dirs == [tmp_path / case.id]
    assert read_case_record(dirs[0]) == case.record()
    doc = read_scene_doc(dirs[0])
    assert doc["scene_type"] == "chute" and doc["scene"] == case.scene and doc["derived"]["kind"] == "chute"
    # Nothing has run: no costs, nothing to measure; an unknown id is refused before anything runs.
    assert run_costs(cfg, tmp_path).empty
    with pytest.raises(AnalysisError, match="no finished calibration run"):
        measure_cases(cfg, tmp_path)
    with pytest.raises(ConfigError, match=r"case id\(s\) \['nope'\] are not in this calibration"):
        run_cases(cfg, tmp_path, only=["nope"])
    with pytest.raises(ConfigError, match="shard = 2/2"):
        run_cases(cfg, tmp_path, shard=(2, 2))


def test_run_time_and_plan_come_from_the_one_cost_model() -> None:
    """runtime_minutes is estimate_cost's chute limit: the old attempt * (2 work / 5e6 / 60 + 5), rounded up."""
    from granmix.scenes.chute import work

    cfg = load_calibration(QUICK)
    cs = cases(cfg)
    for case in (cs[0], cs[-1]):
        w = work(case.scene)
        for attempt in (1, 2):
            assert runtime_minutes(case, attempt) == math.ceil(attempt * (2 * w.particle_steps / 5e6 / 60 + 5))
    p = plan(cfg, throughput=5.5e6, jobs=2)
    assert p["runs"] == len(cs) and p["largest_run"] == max(work(c.scene).particles for c in cs)
    assert p["particle_steps"] == sum(work(c.scene).particle_steps for c in cs)
    assert p["hours"] == pytest.approx(p["particle_steps"] / 1.1e7 / 3600)


@pytest.mark.parametrize("name", ["calibration.yaml", "calibration-v3.yaml", "calibration-cluster.yaml",
                                  "calibration-quick.yaml"])
def test_shipped_configurations_are_valid(name: str) -> None:
    cfg = load_calibration(REPO / "workflow" / "config" / name)
    assert len(cases(cfg)) > 0
    # Two 1-rank runs side by side: Open MPI's default binding would put both on core 0.
    assert "--bind-to none" in cfg["mpi"]


@pytest.mark.parametrize("name, config", [("granmix-chute-v1", "calibration-quick.yaml"),
                                          ("granmix-chute-v2", "calibration.yaml"),
                                          ("granmix-chute-v3", "calibration-v3.yaml")])
def test_shipped_set_loads_and_refits_from_its_bins_table(name: str, config: str) -> None:
    shipped = SHIPPED.with_name(f"{name}.yaml")
    cset = load_coefficients(shipped)
    cfg = load_calibration(REPO / "workflow" / "config" / config)
    assert cset.name == cfg["name"] == name
    assert cset.validity.R_d == (min(cfg["fit"]["R_d"]), max(cfg["fit"]["R_d"]))
    assert cset.validity.R_rho == (min(cfg["fit"]["R_rho"]), max(cfg["fit"]["R_rho"]))
    for key in ("LIGGGHTS-PUBLIC 3.8.0",):
        assert key in cset.provenance["engine"]
    assert "granmix calibrate" in cset.provenance["notes"] and "chute.liggghts.j2" in cset.provenance["scene"]
    assert config in cset.provenance["source"] and "seeds" in cset.provenance["notes"]
    result = analyse_table(cfg, read_table(shipped.with_name(f"{name}.bins.csv")))
    refit = build_set(cfg, result, config_name="x", date=cset.provenance["date"])
    for key in ("C_1", "C_2", "C_1_cov", "C_2_cov"):  # the surfaces and their fit's covariance
        np.testing.assert_allclose(refit.surface[key], cset.surface[key], rtol=1e-6, atol=1e-12)


def test_shear_trend_finds_a_dependence_on_the_shear_rate() -> None:
    rng = np.random.default_rng(4)
    t = _table_from_model(rng)
    t = t[t["role"] == "fit"].copy()
    t["shear_rate"] = np.exp(rng.uniform(0.5, 3.0, len(t)))
    flat = fit_table(select_bins(t, min_shear_rate=0.0))
    assert np.all(np.abs(flat["shear_trend"] / flat["shear_trend_se"]) < 3.5)
    t["y"] = t["y"] - 0.02 * (np.log(t["shear_rate"]) - 1.75)
    tilted = fit_table(select_bins(t, min_shear_rate=0.0))
    assert np.all(tilted["shear_trend"] / tilted["shear_trend_se"] < -3)
    assert np.allclose(tilted["shear_trend"], -0.02, atol=4 * tilted["shear_trend_se"])


def test_the_inertial_term_is_found_where_the_layer_has_it_and_only_there() -> None:
    """A heap table carries the inertial number: ``C_I`` comes back as put in, and is
    nought within its error where ``y`` does not depend on ``I``. A chute table has no
    such column and no such test."""
    rng = np.random.default_rng(7)
    t = _table_from_model(rng)
    t = t[t["role"] == "fit"].copy()
    assert "C_I" not in fit_table(select_bins(t, min_shear_rate=0.0)).columns
    t["inertial_number"] = 0.2  # one I everywhere: nothing to test, no fit
    assert fit_table(select_bins(t, min_shear_rate=0.0))["C_I"].isna().all()
    t["inertial_number"] = np.exp(rng.uniform(np.log(0.02), np.log(0.5), len(t)))
    flat = fit_table(select_bins(t, min_shear_rate=0.0))
    assert np.all(np.abs(flat["C_I"] / flat["C_I_se"]) < 3.5)
    t["y"] = t["y"] - 0.03 * (1 - t["c_l"]) * np.log(t["inertial_number"] / 0.1)
    tilted = fit_table(select_bins(t, min_shear_rate=0.0))
    assert np.all(tilted["C_I"] / tilted["C_I_se"] < -3) and np.all(tilted["delta_chi2_I"] > 9)
    assert np.allclose(tilted["C_I"], -0.03, atol=4 * tilted["C_I_se"])
    # the quadratic part is the model's still
    assert np.allclose(tilted["C_1"], flat["C_1"], atol=0.05)


def test_an_extended_calibration_keeps_the_earlier_tables_rows_of_cases_not_measured_again() -> None:
    from granmix.studies.calibration.runs import keep_previous

    v2 = load_calibration(REPO / "workflow" / "config" / "calibration.yaml")
    v3 = load_calibration(REPO / "workflow" / "config" / "calibration-v3.yaml")
    old_ids, new_ids = {c.id for c in cases(v2)}, {c.id for c in cases(v3)}
    assert old_ids < new_ids  # v3 is v2 plus the c_l = 0.1 cases, with v2's ids
    assert {c.c_l for c in cases(v3) if c.id not in old_ids} == {0.1}
    bins = read_table(SHIPPED.with_name("granmix-chute-v2.bins.csv"))
    a, b = sorted(bins["case"].unique())[:2]
    fresh = bins[bins["case"] == b].head(3).copy()
    fresh["y"] = 9.0  # measured again: these rows replace the earlier ones of b
    merged = keep_previous(v3, fresh, bins, source="v2.bins.csv")
    assert len(merged) == len(bins) - (bins["case"] == b).sum() + 3
    assert (merged.loc[merged["case"] == b, "y"] == 9.0).all()
    pd.testing.assert_frame_equal(merged[merged["case"] == a].reset_index(drop=True),
                                  bins[bins["case"] == a].reset_index(drop=True))
    with pytest.raises(ConfigError, match=r"v2.bins.csv: case '.+' is not a case of calibration granmix-chute-v1; "
                                          r"allowed: the cases of `granmix calibrate plan CONFIG --list`"):
        keep_previous(load_calibration(QUICK), fresh, bins, source="v2.bins.csv")


def test_measure_refuses_earlier_tables_before_measuring(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from granmix.cli import main

    cfg = str(REPO / "workflow" / "config" / "calibration-v3.yaml")
    bad = tmp_path / "costs.csv"
    bad.write_text("case,wall_time_s\nabc,1.0\n")
    assert main(["calibrate", "measure", cfg, "-w", str(tmp_path), "-o", str(tmp_path / "b.csv"),
                 "--previous-costs", str(bad)]) == 2
    assert "--previous-costs needs --previous and --costs" in capsys.readouterr().err
    assert main(["calibrate", "measure", cfg, "-w", str(tmp_path), "-o", str(tmp_path / "b.csv"), "--costs",
                 str(tmp_path / "c.csv"), "--previous", str(SHIPPED.with_name("granmix-chute-v2.bins.csv")),
                 "--previous-costs", str(bad)]) == 2
    assert "costs.csv: column(s) ['role', 'R_d'" in capsys.readouterr().err
    assert not (tmp_path / "b.csv").exists() and not (tmp_path / "c.csv").exists()
