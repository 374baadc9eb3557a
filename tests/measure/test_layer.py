"""The chute's flowing-layer measurement (granmix.measure.layer) on synthetic run directories with known kinematics."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from granmix.core.errors import AnalysisError
from granmix.measure.kinematics import mean_se as _block_mean_se
from granmix.measure.layer import TABLE_COLUMNS, _window_stats, measure_run, select_bins
from granmix.runs.rundir import load_run, render, write_case_record, write_run_record

#: A small chute: R_d = 1.5, equal densities, 1 s of flow dumped every 0.01 s.
CHUTE = {
    "species": {"R_d": 1.5, "R_rho": 1.0},
    "mixture": {"c_l": 0.5},
    "geometry": {"length": 10},
    "run": {"duration": 1.0, "dump_interval": 0.01},
}
SHEAR_RATE = 20.0  # 1/s
W_LARGE = 0.01  # m/s: normal velocity of every large particle (the small ones have none)
BED_BINS = 8  # bins of 1 d_l filled with particles above the base


def _dump(path: Path, step: int, rows: np.ndarray, box: list[float]) -> None:
    head = (f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{len(rows)}\nITEM: BOX BOUNDS pp ff ff\n"
            f"0 {box[0]:g}\n0 {box[1]:g}\n0 {box[2]:g}\nITEM: ATOMS id type x y z vx vz \n")
    body = "".join(" ".join(f"{v:g}" for v in r) + " \n" for r in rows)
    path.write_text(head + body)


def _synthetic_run(root: Path, *, noise: float = 0.02, seed: int = 0, finished: bool = True) -> Path:
    """A chute run directory whose dumps hold a linear shear ``u = SHEAR_RATE (z - top)`` and
    large particles moving off the base at ``W_LARGE`` (plus noise), from t = 0.5 s on.

    Base particles (the wall type) sit inside the first bin with a large normal velocity:
    the measurement must leave them out.
    """
    out = render(CHUTE, root / "run", scene_type="chute")
    scene, d = load_run(out)
    rng = np.random.default_rng(seed)
    length, gap, z0 = d["geometry"]["length"], d["geometry"]["gap"], d["base"]["top"]
    d_l = scene["species"]["R_d"] * scene["species"]["d_s"]
    vol = {int(t): math.pi / 6 * v["diameter"] ** 3 for t, v in d["types"].items()}
    bed = BED_BINS * d_l * length * gap * 0.55
    n_large, n_small = round(0.5 * bed / vol[2]), round(0.5 * bed / vol[1])
    typ = np.r_[np.full(n_large, 2), np.full(n_small, 1), np.full(10, d["wall_type"])]
    n = typ.size
    for step in range(d["steps_total"] // 2, d["steps_total"] + 1, d["dump_every"]):
        x, y = rng.uniform(0, length, n), rng.uniform(0, gap, n)
        z = np.where(typ == d["wall_type"], z0 + 0.5 * d_l, z0 + rng.uniform(0, BED_BINS * d_l, n))
        vx = SHEAR_RATE * (z - z0) + rng.normal(0, noise * 0.1, n)
        vz = np.where(typ == 2, W_LARGE, 0.0) + rng.normal(0, noise, n)
        vz[typ == d["wall_type"]] = 5.0
        _dump(out / "post" / f"dump.{step}.liggghts", step, np.column_stack([np.arange(1, n + 1), typ, x, y, z, vx, vz]),
              d["geometry"]["box_hi"])
    write_case_record(out, {"id": "abc", "role": "fit", "R_d": 1.5, "R_rho": 1.0, "c_l": 0.5, "seed": 1})
    if finished:
        write_run_record(out, {"steps": d["steps_total"], "particles": int(n), "ranks": 1, "wall_time_s": 1.0})
    return out


def test_window_stats_is_the_delta_method_of_the_block_means() -> None:
    rng = np.random.default_rng(1)
    w = rng.normal(0.01, 0.002, (12, 3))
    g = rng.normal(10.0, 1.0, (12, 3))
    g[:, 2] = 10.0  # no shear-rate scatter: the error is the one of w alone
    y, se = _window_stats(w, g, 0.002)
    np.testing.assert_allclose(y, w.mean(0) / (g.mean(0) * 0.002))
    np.testing.assert_allclose(se[2], w[:, 2].std(ddof=1) / math.sqrt(12) / (10.0 * 0.002))
    # the covariance enters: y = w / (g d_s) with w proportional to g has no error at all
    y, se = _window_stats(0.001 * g, g, 0.002)
    np.testing.assert_allclose(y, 0.5)
    np.testing.assert_allclose(se, 0.0, atol=1e-8)


def test_window_stats_and_block_means_need_two_blocks() -> None:
    w = np.array([[0.01, np.nan], [0.02, 0.03]])
    y, se = _window_stats(w, np.ones_like(w), 1.0)
    assert np.isfinite(y[0]) and np.isnan(y[1]) and np.isnan(se[1])
    m, s, n = _block_mean_se(w)
    np.testing.assert_allclose(m, [0.015, 0.03])
    assert s[0] == pytest.approx(np.std([0.01, 0.02], ddof=1) / math.sqrt(2)) and np.isnan(s[1])
    assert n.tolist() == [2, 1]


def test_measure_run_recovers_the_shear_rate_and_the_segregation_velocity(tmp_path: Path) -> None:
    run = _synthetic_run(tmp_path)
    t = measure_run(run, t_start=0.5, window=0.25, block=0.05)
    assert list(t.columns) == list(TABLE_COLUMNS)
    assert set(t["case"]) == {"abc"} and set(t["role"]) == {"fit"} and set(t["t_lo"]) == {0.5, 0.75}
    assert (t["n_blocks"] == 5).all() and t["z_d_l"].max() < BED_BINS
    assert t["solid_fraction"].between(0.4, 0.7).all()
    inner = t[(t["z_d_l"] > 1) & (t["z_d_l"] < BED_BINS - 1)]
    z_g = (inner["shear_rate"] - SHEAR_RATE) / inner["shear_rate_se"]
    assert (np.abs(z_g) < 4).all(), z_g.tolist()
    # w_l = w_L - w_mix = (1 - c_l) W_LARGE by volume; the base particles (vz = 5 m/s) are left out.
    z_w = (t["w_l"] - (1 - t["c_l"]) * W_LARGE) / t["w_l_se"]
    assert (np.abs(z_w) < 4).all(), z_w.tolist()
    d_s = 0.002
    np.testing.assert_allclose(t["y"], t["w_l"] / (t["shear_rate"] * d_s), rtol=1e-9)
    used = select_bins(t)
    assert 0 < len(used) <= len(t) and "y_fit" in used


def test_measure_run_refuses_unfinished_and_non_chute_runs(tmp_path: Path) -> None:
    run = _synthetic_run(tmp_path, finished=False)
    with pytest.raises(AnalysisError, match="no run.json"):
        measure_run(run)
    heap = render("tiny", tmp_path / "heap")
    write_run_record(heap, {"steps": 1})
    with pytest.raises(AnalysisError, match="not a chute run directory"):
        measure_run(heap)


def test_measure_run_needs_frames_after_the_start(tmp_path: Path) -> None:
    run = _synthetic_run(tmp_path)
    with pytest.raises(AnalysisError, match="no frame after t_start = 2.0 s"):
        measure_run(run, t_start=2.0)
