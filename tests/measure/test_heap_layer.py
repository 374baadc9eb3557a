"""Tests of granmix.measure.heap_layer: the heap's flowing layer as a calibration table.

Synthetic heap runs (frames of :func:`tests.synthetic.flowing_layer_frames` written as a
run directory) have a known linear velocity profile, ``c_l`` and large-particle normal
drift; one real LIGGGHTS run of the ``tiny`` preset checks the table on a real heap.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from granmix.core.errors import AnalysisError
from granmix.measure.heap_layer import HEAP_TABLE_COLUMNS, measure_heap_run
from granmix.measure.layer import TABLE_COLUMNS, select_bins
from granmix.studies.calibration.fit import fit_table

from tests.synthetic import D_LARGE, D_SMALL, flowing_layer_frames, sphere_volume, write_layer_run

LENGTH = 0.1      # m, heap length and along-surface extent of the layer
DEPTH = 0.02      # m, flowing-layer depth normal to the surface
GAMMA = 20.0      # 1/s, du/dn
ANGLE = 25.0      # deg
N_PART = 4000
N_FRAMES = 40
FRAME_DT = 0.05   # s between frames
DT = 1e-4         # s, time step
NORMAL_BINS = 6   # 6 d_l = 18 mm: every bin inside the 20 mm layer
C1, C2 = 0.1, 0.4  # the model the synthetic drift is built from


def interior_c(c: float) -> float:
    """Large volume concentration below the top bin: a species' centres fill ``[-DEPTH, -r]``
    uniformly, so the large volume is spread over a thinner band than the small."""
    rl, rs = D_LARGE / 2, D_SMALL / 2
    return (c / (DEPTH - rl)) / (c / (DEPTH - rl) + (1 - c) / (DEPTH - rs))


def interior_w_l(c: float, w_in: float) -> float:
    """``w_L - w_mix`` below the top bin when large particles drift at ``w_in`` and small ones at
    ``-c w_in / (1 - c)`` (zero mixture drift at the layer's mean ``c``)."""
    return (1 - interior_c(c)) * w_in / (1 - c)


def gap_for(c: float, phi: float = 0.6) -> float:
    """Plate distance that makes the interior solid fraction ``phi``."""
    v_s, v_l = sphere_volume(D_SMALL), sphere_volume(D_LARGE)
    p_l = (c / v_l) / (c / v_l + (1 - c) / v_s)
    g = math.hypot(1.0, math.tan(math.radians(ANGLE)))
    dens = N_PART * (p_l * v_l / (DEPTH - D_LARGE / 2) + (1 - p_l) * v_s / (DEPTH - D_SMALL / 2))
    return float(dens / (LENGTH * g * phi))


def synthetic_heap(run_dir: Path, c: float, w_in: float, seed: int = 0) -> Path:
    """A finished heap run directory whose frames are independent draws of one flowing layer."""
    frames = flowing_layer_frames(n_frames=N_FRAMES, n_particles=N_PART, c_l=c, shear_rate=GAMMA, w_l=w_in,
                                  depth=DEPTH, length=LENGTH, angle_deg=ANGLE, seed=seed)
    return write_layer_run(run_dir, frames, c_feed=c, gap=gap_for(c), length=LENGTH, frame_dt=FRAME_DT, dt=DT,
                           seed=seed)


def w_for(c: float) -> float:
    """Drift that puts the interior bins on ``y = (1 - c)(C1 + C2 c)``."""
    ci = interior_c(c)
    y = (1 - ci) * (C1 + C2 * ci)
    return y * GAMMA * D_SMALL * (1 - c) / (1 - ci)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[float, Path]:
    base = tmp_path_factory.mktemp("heap_layer")
    return {c: synthetic_heap(base / f"c{c}", c, w_for(c), seed=i) for i, c in enumerate((0.25, 0.7))}


@pytest.fixture(scope="module")
def tables(runs: dict[float, Path]) -> dict:
    return {c: measure_heap_run(d, t_start=0.0, normal_bins=NORMAL_BINS) for c, d in runs.items()}


def interior(table):
    """Bins below the top one (whose concentration the particle radii make differ)."""
    return table[table["z_d_l"] < -0.5]


# --------------------------------------------------------------------------- known answers


def test_columns_are_the_chute_table_then_the_heap_ones(tables: dict) -> None:
    t = tables[0.25]
    assert list(t.columns) == list(HEAP_TABLE_COLUMNS)
    assert list(t.columns[:len(TABLE_COLUMNS)]) == list(TABLE_COLUMNS)
    assert len(t) == 4 * NORMAL_BINS
    assert set(t["role"]) == {"heap"} and set(t["c_l0"]) == {0.25} and set(t["R_d"]) == {1.5}
    assert t["t_lo"].iloc[0] == 0.0 and t["t_hi"].iloc[0] == pytest.approx(N_FRAMES * FRAME_DT)
    assert sorted(set(t["z_d_l"])) == pytest.approx([-5.5, -4.5, -3.5, -2.5, -1.5, -0.5])
    assert sorted(set(t["x_lo_m"])) == pytest.approx([0.0, 0.025, 0.05, 0.075])
    assert (t["n_blocks"] == 8).all()


@pytest.mark.parametrize("c", [0.25, 0.7])
def test_shear_rate_c_l_and_w_l_recovered_within_their_errors(tables: dict, c: float) -> None:
    t = interior(tables[c])
    truth = {"shear_rate": GAMMA, "c_l": interior_c(c), "w_l": interior_w_l(c, w_for(c)),
             "y": interior_w_l(c, w_for(c)) / (GAMMA * D_SMALL)}
    for col, value in truth.items():
        se = t[f"{col}_se"].to_numpy()
        assert np.all(se > 0), col
        z = (t[col].to_numpy() - value) / se
        # 20 bins per quantity: a 3.5-sigma excursion has probability ~1e-2 over the family
        assert np.all(np.abs(z) < 3.5), (col, z)
    # the block errors are honest: z-scores of w_l scatter by about 1
    zw = (t["w_l"] - truth["w_l"]) / t["w_l_se"]
    assert 0.5 < zw.std() < 1.6
    assert t["solid_fraction"].to_numpy() == pytest.approx(0.6, rel=0.05)


def test_velocity_profile_delta_and_inertial_number(tables: dict) -> None:
    t = tables[0.25]
    # u = GAMMA (n + DEPTH) about the true surface line; the fitted surface (the dense column's
    # top) lies up to a radius below it, which shifts the profile but not its slope
    n = t["z_d_l"].to_numpy() * D_LARGE
    deep = (t["z_d_l"] < -0.5).to_numpy()
    slope, u0 = np.polyfit(n[deep], t["u_m_s"].to_numpy()[deep], 1)
    assert slope == pytest.approx(GAMMA, rel=0.02)
    assert 0.0 <= DEPTH - u0 / GAMMA <= D_LARGE / 2
    # every particle flows (noise 0.02 m/s > v_th = 0.014 m/s): the layer is the whole band, its
    # bottom the 5th percentile of the heights, its top the dense column's top
    assert t["delta_m"].to_numpy() == pytest.approx(DEPTH, rel=0.15)
    dbar = t["c_l"] * D_LARGE + (1 - t["c_l"]) * D_SMALL
    expect = GAMMA * dbar / np.sqrt(0.6 * 9.81 * math.cos(math.radians(ANGLE)) * (-n))
    assert t["inertial_number"].to_numpy() == pytest.approx(expect.to_numpy(), rel=0.1)


def test_the_table_is_fitted_by_the_calibration_unchanged(tables: dict) -> None:
    import pandas as pd

    both = pd.concat(list(tables.values()), ignore_index=True)
    fits = fit_table(select_bins(both))
    assert len(fits) == 1 and fits["role"].iloc[0] == "heap" and np.isfinite(fits[["C_1", "C_2"]]).all(axis=None)
    inner = fit_table(select_bins(interior(both))).iloc[0]
    assert abs(inner["C_1"] - C1) < 3 * inner["C_1_se"], inner
    assert abs(inner["C_2"] - C2) < 3 * inner["C_2_se"], inner


def test_default_start_is_the_deposit_analysis_steady_start(runs: dict[float, Path]) -> None:
    from granmix.runs.rundir import write_metrics

    d = runs[0.25]
    write_metrics(d, {"selection": {"method": "transient excluded automatically", "t_start_s": 0.5}})
    try:
        t = measure_heap_run(d, normal_bins=NORMAL_BINS, block=0.25)
    finally:
        (d / "metrics.json").unlink()
    assert t["t_lo"].iloc[0] == 0.5
    # the frames after the steady start, 0.55 to 2.0 s, in blocks of 0.25 s from 0.5 s
    assert t["n_blocks"].max() == 6
    same = measure_heap_run(d, t_start=0.55, normal_bins=NORMAL_BINS)
    assert (t["n_large"] + t["n_small"]).sum() == (same["n_large"] + same["n_small"]).sum()


# --------------------------------------------------------------------------- refusals


def test_a_directory_that_is_not_a_heap_run_is_refused(tmp_path: Path, runs: dict[float, Path]) -> None:
    with pytest.raises(AnalysisError, match=r"not a heap run directory.*scene.json"):
        measure_heap_run(tmp_path)
    chute = tmp_path / "chute"
    chute.mkdir()
    (chute / "scene.json").write_text(json.dumps({"scene": {}, "derived": {"template": "chute.liggghts.j2"}}))
    with pytest.raises(AnalysisError, match=r"chute.*scene_type = 'chute'; allowed: 'heap'"):
        measure_heap_run(chute)


def test_a_run_without_a_steady_start_is_refused_without_t_start(runs: dict[float, Path]) -> None:
    from granmix.runs.rundir import write_metrics

    d = runs[0.7]
    write_metrics(d, {"selection": {"method": "no steady window found: all deposit used", "steady": False,
                                    "t_start_s": 0.0}})
    try:
        with pytest.raises(AnalysisError, match=r"c0\.7.*no steady start.*give t_start, allowed 0\.05 s <= t_start"):
            measure_heap_run(d)
        assert len(measure_heap_run(d, t_start=0.5, normal_bins=NORMAL_BINS)) > 0
    finally:
        (d / "metrics.json").unlink()


def test_a_time_range_of_fewer_than_three_blocks_is_refused(runs: dict[float, Path]) -> None:
    d = runs[0.25]
    with pytest.raises(AnalysisError, match=r"c0\.25.*t_start = 1\.95 s.*2 frame\(s\).*allowed: t_start <= 1\.9 s"):
        measure_heap_run(d, t_start=1.95)
    with pytest.raises(AnalysisError, match=r"2 time block\(s\) \(block = 0\.75 s\).*block <= .*0\.666667 s"):
        measure_heap_run(d, t_start=0.0, block=0.75)


@pytest.mark.parametrize("kwargs, message", [
    ({"along_bins": 0}, r"along_bins = 0: allowed an integer >= 1"),
    ({"normal_bins": 1}, r"normal_bins = 1: allowed an integer >= 2"),
    ({"threshold_factor": 0.0}, r"threshold_factor = 0\.0: allowed > 0"),
    ({"block": -0.1}, r"block = -0\.1 s: allowed > 0 s"),
    ({"t_start": 1.0, "t_end": 0.5}, r"t_end = 0\.5 s: allowed > t_start \(1\.0 s\)"),
])
def test_parameters_out_of_range_are_refused(runs: dict[float, Path], kwargs: dict, message: str) -> None:
    with pytest.raises(AnalysisError, match=message):
        measure_heap_run(runs[0.25], **kwargs)


# --------------------------------------------------------------------------- a real heap


@pytest.fixture(scope="module")
def real_heap(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import shutil

    from granmix.runs.rundir import render
    from granmix.runs.runner import run

    exe = shutil.which("liggghts")
    if exe is None:
        pytest.fail("liggghts is not installed: run `make setup` (the tests need the real engine)")
    out = render("tiny", tmp_path_factory.mktemp("heap_layer_real") / "run",
                 {"run": {"duration": 1.5, "dump_interval": 0.05}})
    run(out, ranks=1, liggghts=exe, progress=False)
    return Path(out)


@pytest.mark.liggghts
def test_real_heap_is_sheared_in_its_flowing_layer_fastest_at_the_surface(real_heap: Path) -> None:
    from granmix.measure.deposit import analyse_run

    t = measure_heap_run(real_heap)
    res = analyse_run(real_heap)
    assert res is not None
    assert t["t_lo"].iloc[0] == pytest.approx(res.metrics["selection"]["t_start_s"], abs=1e-6)
    types = json.loads((real_heap / "scene.json").read_text())["derived"]["types"]
    d = {v["species"]: v["diameter"] for v in types.values()}
    depth = -t["z_d_l"] * d["large"]
    layer = t[(depth < t["delta_m"]) & (t["n_blocks"] >= 3)]
    assert len(layer) >= 3
    assert (layer["shear_rate"] > 0).all(), layer[["x_lo_m", "z_d_l", "shear_rate"]]
    volume = t["n_small"] * sphere_volume(d["small"]) + t["n_large"] * sphere_volume(d["large"])
    u = (t["u_m_s"] * volume).groupby(t["z_d_l"]).sum() / volume.groupby(t["z_d_l"]).sum()
    assert u.idxmax() == pytest.approx(-0.5), u
    assert np.isfinite(layer["inertial_number"]).all() and (layer["inertial_number"] > 0).all()
    # along one bin the layer depth is the analysis' delta, from the same frames
    one = measure_heap_run(real_heap, along_bins=1)
    assert one["delta_m"].iloc[0] == pytest.approx(res.metrics["flowing_layer"]["delta_m"], rel=1e-12)
    fit_table(select_bins(t))


@pytest.mark.liggghts
def test_the_mass_balance_reads_a_real_heap_and_measures_its_bins_as_the_table_does(real_heap: Path) -> None:
    """granmix.measure.heap_balance on an engine-written heap: its direct w_l is the heap table's
    (same frames, blocks and bins, with the shear rate's neighbour above the surface added), and
    the large particles (equal density, R_rho = 1) move along the surface with the mixture."""
    from granmix.measure.heap_balance import layer_balance

    bins, summary = layer_balance(real_heap, along_bins=4)
    table = measure_heap_run(real_heap, along_bins=4)
    assert summary["t_lo"] == pytest.approx(table["t_lo"].iloc[0]) and summary["bins"] >= 2
    # a pair's direct w_l is the mean of its two along bins' in the heap table
    # (a bin with a value in every block, so that the mean of the pair is the pair of the means)
    full = table[table["n_blocks"] == summary["n_blocks"]].set_index(["x_hi_m", "z_d_l"])["w_l"]
    width = float(table["x_hi_m"].iloc[0] - table["x_lo_m"].iloc[0])
    pairs = [(r, full[(r["x_m"], r["z_d_l"])], full[(r["x_m"] + width, r["z_d_l"])]) for _, r in bins.iterrows()
             if (r["x_m"], r["z_d_l"]) in full.index and (r["x_m"] + width, r["z_d_l"]) in full.index]
    assert pairs
    for r, upstream, downstream in pairs:
        assert r["w_l"] == pytest.approx(0.5 * (upstream + downstream), rel=1e-9)
    assert np.isfinite([summary["y"], summary["y_se"], summary["y_balance"], summary["y_balance_se"]]).all()
    assert 0.85 < summary["u_l_over_u"] < 1.15


@pytest.mark.liggghts
def test_the_cost_table_records_the_real_runs_core_seconds_and_the_estimate(real_heap: Path, tmp_path: Path,
                                                                           capsys: pytest.CaptureFixture[str]) -> None:
    """`measure-heap --costs`: the run's own segments' wall times, the scene's estimate; earlier rows kept."""
    import shutil
    import warnings

    import pandas as pd

    from granmix.cli import main
    from granmix.runs.rundir import read_run_record
    from granmix.scenes.cost import estimate_cost

    record = read_run_record(real_heap)
    scene = json.loads((real_heap / "scene.json").read_text())["scene"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        estimate = estimate_cost(scene).core_seconds
    # the same run under a second name, as a past session's row of the earlier table
    other = tmp_path / "other"
    shutil.copytree(real_heap, other)
    (other / "case.json").unlink(missing_ok=True)
    first, both = tmp_path / "costs-1.csv", tmp_path / "costs-2.csv"
    assert main(["calibrate", "measure-heap", str(other), "-o", str(tmp_path / "b1.csv"), "--costs", str(first)]) == 0
    assert main(["calibrate", "measure-heap", str(real_heap), "-o", str(tmp_path / "b2.csv"), "--costs", str(both),
                 "--previous-costs", str(first)]) == 0
    assert "2 run(s)" in capsys.readouterr().out
    costs = pd.read_csv(both, dtype={"case": str})
    assert costs["case"].tolist()[0] == "other"
    row = costs.iloc[1]
    segments = record["segments"]
    assert row["core_s"] == pytest.approx(sum(s["wall_s"] * s["ranks"] for s in segments), rel=1e-5)
    assert 0 < row["core_s"] <= record["wall_time_s"] * record["ranks"] * (1 + 1e-5)
    # the engine's CPU seconds, segment by segment: positive, and no more than its processes could use
    assert all(s["cpu_s"] > 0 for s in segments)
    assert row["cpu_s"] == pytest.approx(sum(s["cpu_s"] for s in segments), rel=1e-5)
    assert 0 < row["cpu_s"] <= 2 * row["core_s"]  # one rank and its launcher
    assert row["core_s_estimate"] == pytest.approx(estimate, rel=1e-5) and row["steps"] == record["steps"]
    assert row["duration_s"] == scene["run"]["duration"] and row["width_m"] == scene["geometry"]["width"]
    # --previous-costs alone, and a run that has not finished, are refused before anything is written
    (other / "run.json").unlink()
    for args, message in ((["--previous-costs", str(first)], "--previous-costs needs --costs"),
                          (["--costs", str(tmp_path / "c3.csv")], "no run.json; the run has not finished")):
        assert main(["calibrate", "measure-heap", str(real_heap if "--previous" in args[0] else other),
                     "-o", str(tmp_path / "b3.csv"), *args]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "b3.csv").exists() and not (tmp_path / "c3.csv").exists()


def test_the_command_writes_the_calibration_table_of_several_heaps(runs: dict[float, Path], tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """`granmix calibrate measure-heap` writes what measure_heap_run gives, for every run, readable by read_table."""
    from granmix.cli import main
    from granmix.studies.calibration.runs import read_table

    out = tmp_path / "bins.csv"
    assert main(["calibrate", "measure-heap", *map(str, runs.values()), "--t-start", "0", "-o", str(out)]) == 0
    table = read_table(out)
    assert len(table) == sum(len(measure_heap_run(d, t_start=0.0)) for d in runs.values())
    assert sorted(table["c_l0"].unique()) == sorted(runs)
    assert "dense and sheared" in capsys.readouterr().out


def test_an_earlier_table_keeps_the_bins_of_runs_not_measured_again(runs: dict[float, Path], tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """`measure-heap --previous`: a past session's runs keep their bins, a run measured again replaces its own."""
    import pandas as pd

    from granmix.cli import main
    from granmix.studies.calibration.runs import read_table

    first, second = runs[0.25], runs[0.7]
    one, both, again = tmp_path / "one.csv", tmp_path / "both.csv", tmp_path / "again.csv"
    assert main(["calibrate", "measure-heap", str(first), "--t-start", "0", "-o", str(one)]) == 0
    assert main(["calibrate", "measure-heap", str(second), "--t-start", "0", "--previous", str(one), "-o", str(both)]) == 0
    a, b = read_table(one), read_table(both)
    assert b["case"].nunique() == 2 and len(b) == len(a) + len(measure_heap_run(second, t_start=0.0))
    pd.testing.assert_frame_equal(b.iloc[:len(a)].reset_index(drop=True), a)  # the earlier rows first, unchanged
    # measured again with another start: its rows are replaced, the other run's kept
    assert main(["calibrate", "measure-heap", str(first), "--t-start", "0.5", "--previous", str(both),
                 "-o", str(again)]) == 0
    c = read_table(again)
    case_a = a["case"].iloc[0]
    assert set(c.loc[c["case"] == case_a, "t_lo"]) == {0.5}
    pd.testing.assert_frame_equal(c[c["case"] != case_a].reset_index(drop=True),
                                  b[b["case"] != case_a].reset_index(drop=True), check_dtype=False)
    # nothing measured now: the earlier table alone
    assert main(["calibrate", "measure-heap", "--previous", str(both), "-o", str(again)]) == 0
    pd.testing.assert_frame_equal(read_table(again), b)
    capsys.readouterr()


def test_an_earlier_table_that_is_not_a_heap_bins_table_is_refused(runs: dict[float, Path], tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from granmix.cli import main

    one = tmp_path / "one.csv"
    assert main(["calibrate", "measure-heap", str(runs[0.25]), "--t-start", "0", "-o", str(one)]) == 0
    chute = tmp_path / "chute.csv"
    chute.write_text(one.read_text().replace(",heap,", ",chute,"))
    short = tmp_path / "short.csv"
    short.write_text("case,role\nx,heap\n")
    out = tmp_path / "out.csv"
    capsys.readouterr()
    for earlier, message in ((chute, "role 'chute' in column role; allowed: 'heap'"),
                             (short, "missing; allowed: a table `granmix calibrate measure-heap` wrote"),
                             (tmp_path / "absent.csv", "cannot read the earlier heap bins table")):
        assert main(["calibrate", "measure-heap", "--previous", str(earlier), "-o", str(out)]) == 2
        err = capsys.readouterr().err
        assert str(earlier) in err and message in err, err
    assert main(["calibrate", "measure-heap", "-o", str(out)]) == 2
    assert "nothing to measure" in capsys.readouterr().err
    assert not out.exists()
