"""Tests of granmix.measure.heap_uptake: what a heap's bed takes from its flowing layer.

Synthetic heaps (:func:`tests.synthetic.growing_heap_frames`) whose layer is
``c_lower`` in its lowest 6 mm and ``c_upper`` above, laying down a bed of a chosen
concentration: one whose bed takes the layer's bottom (the continuum model's rule), one
whose bed takes 0.15 fewer large particles than the bottom holds (a sorting bed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from granmix.cli import main
from granmix.core.errors import AnalysisError
from granmix.measure.heap_uptake import UPTAKE_COLUMNS, deposit_uptake

from tests.synthetic import D_LARGE, D_SMALL, growing_heap_frames, sphere_volume, write_layer_run

LENGTH = 0.1      # m
DEPTH = 0.02      # m, the layer's normal depth
LOWER = 0.006     # m, the bottom zone of the layer (two large diameters)
SPEED, SHEAR = 0.05, 10.0  # m/s at the bottom, 1/s
C_UPPER, C_LOWER = 0.4, 0.2


def layer_flux_concentration() -> float:
    """``int c V u dn / int V u dn`` over the centres' band ``[-DEPTH, -r_l]`` (``V`` the mean particle
    volume at ``n``; centres are uniform by count): the layer's flux concentration."""
    n = np.linspace(-DEPTH, -D_LARGE / 2, 200001)
    u = SPEED + SHEAR * (n + DEPTH)
    c = np.where(n < -DEPTH + LOWER, C_LOWER, C_UPPER)
    v_s, v_l = sphere_volume(D_SMALL), sphere_volume(D_LARGE)
    p_large = (c / v_l) / (c / v_l + (1 - c) / v_s)
    vol = p_large * v_l + (1 - p_large) * v_s
    return float(np.trapezoid(c * vol * u, n) / np.trapezoid(vol * u, n))


def heap(path: Path, c_deposit: float, seed: int) -> Path:
    frames = growing_heap_frames(n_frames=24, n_layer=6000, c_upper=C_UPPER, c_lower=C_LOWER, c_deposit=c_deposit,
                                 lower=LOWER, depth=DEPTH, length=LENGTH, speed=SPEED, shear_rate=SHEAR, seed=seed)
    return write_layer_run(path, frames, c_feed=0.3, gap=0.01, length=LENGTH)


@pytest.fixture(scope="module")
def faithful(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return heap(tmp_path_factory.mktemp("uptake") / "faithful", C_LOWER, seed=11)


@pytest.fixture(scope="module")
def sorting(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return heap(tmp_path_factory.mktemp("uptake") / "sorting", C_LOWER - 0.15, seed=12)


def test_a_bed_that_takes_the_layers_bottom_is_found_faithful(faithful: Path) -> None:
    t = deposit_uptake(faithful, t_start=0.1, along_bins=4)
    assert list(t.columns) == list(UPTAKE_COLUMNS) and len(t) == 4
    assert (t["n_deposited"] > 500).all() and (t["n_blocks"] >= 3).all()
    for col, truth in (("c_deposit", C_LOWER), ("c_bottom", C_LOWER), ("c_layer", layer_flux_concentration())):
        z = (t[col] - truth) / t[col + "_se"]
        assert np.all(np.abs(z) < 4), (col, t[col].round(4).tolist(), z.round(2).tolist())
    assert np.all(np.abs(t["z"]) < 4), t["z"].round(2).tolist()
    # the layer's depth as `granmix analyse` measures it, within two large diameters of the construction's
    assert np.all(np.abs(t["delta_m"] - DEPTH) < 2 * D_LARGE), t["delta_m"].tolist()


def test_a_bed_that_sorts_is_found_out_and_the_layers_mean_is_not_its_bottom(sorting: Path) -> None:
    t = deposit_uptake(sorting, t_start=0.1, along_bins=4)
    assert np.all(np.abs(t["diff"] - (-0.15)) < 4 * t["diff_se"]), t["diff"].round(4).tolist()
    assert np.all(t["z"] < -5)
    # the contrast: the layer carries more large particles than its bottom holds
    assert np.all(t["c_layer"] - t["c_bottom"] > 0.1)


def test_each_block_pairs_its_deposit_with_its_own_layer(tmp_path: Path) -> None:
    # the bottom zone and the bed change together from 0.05 to 0.35 halfway through: paired
    # block by block they agree; a deposit paired with the neighbouring block's layer would
    # differ by 0.3 in the block of the change
    frames = growing_heap_frames(n_frames=24, n_layer=6000, c_upper=0.5, c_lower=0.05, c_deposit=0.05,
                                 lower=LOWER, depth=DEPTH, length=LENGTH, speed=SPEED, shear_rate=SHEAR,
                                 switch=(0.6 + 1e-6, 0.35, 0.35), seed=31)
    run = write_layer_run(tmp_path / "switch", frames, c_feed=0.3, gap=0.01, length=LENGTH)
    t = deposit_uptake(run, t_start=0.0, along_bins=2)
    assert np.all(t["c_deposit_se"] > 0.05)  # the change is in the blocks' scatter
    assert np.all(np.abs(t["diff"]) < 4 * t["diff_se"]) and np.all(t["diff_se"] < 0.02), \
        (t["diff"].round(4).tolist(), t["diff_se"].round(4).tolist())


def test_the_band_follows_the_bottom_along_a_long_heap(tmp_path: Path) -> None:
    # 40 cm: a surface bin is 2 cm long, across which the bottom falls by 9 mm; a band
    # measured from one bottom height per bin would reach 3 large diameters into the layer
    frames = growing_heap_frames(n_frames=16, n_layer=16000, c_upper=0.6, c_lower=C_LOWER, c_deposit=C_LOWER,
                                 lower=D_LARGE, depth=DEPTH, length=0.4, speed=SPEED, shear_rate=SHEAR, seed=21)
    run = write_layer_run(tmp_path / "long", frames, c_feed=0.3, gap=0.01, length=0.4)
    t = deposit_uptake(run, t_start=0.05, along_bins=4, band=0.25)
    z = (t["c_bottom"] - C_LOWER) / t["c_bottom_se"]
    assert np.all(np.abs(z) < 4), (t["c_bottom"].round(4).tolist(), z.round(2).tolist())
    assert np.all(np.abs(t["z"]) < 4), t["z"].round(2).tolist()


def test_a_band_thicker_than_the_bottom_zone_takes_in_the_richer_layer_above(faithful: Path) -> None:
    thin = deposit_uptake(faithful, t_start=0.1, along_bins=2)
    thick = deposit_uptake(faithful, t_start=0.1, along_bins=2, band=4.0)
    # 4 large diameters (12 mm) reach 6 mm into the c_upper part: the band's c rises
    assert np.all(thick["c_bottom"] > thin["c_bottom"] + 0.05)
    assert np.all(thick["diff"] < -0.05)


@pytest.mark.parametrize("kwargs, message", [
    ({"band": 0.0}, r"band = 0.0: allowed a number > 0 \(large diameters\)"),
    ({"band": float("nan")}, r"band = nan: allowed a number > 0"),
    ({"along_bins": 0}, r"along_bins = 0: allowed an integer >= 1"),
    ({"t_start": 0.5, "t_end": 0.4}, r"t_end = 0.4 s: allowed > t_start \(0.5 s\)"),
    ({"t_end": float("nan")}, r"t_end = nan s: allowed a number > 0 s"),
    ({"t_start": "1"}, r"t_start = '1' s: allowed a number >= 0 s"),
    ({"along_bins": True}, r"along_bins = True: allowed an integer >= 1"),
])
def test_settings_out_of_range_are_refused(faithful: Path, kwargs: dict, message: str) -> None:
    with pytest.raises(AnalysisError, match=message):
        deposit_uptake(faithful, **kwargs)


def test_a_range_too_short_or_without_deposit_is_refused(faithful: Path, tmp_path: Path) -> None:
    with pytest.raises(AnalysisError, match=r"at least 3 blocks are needed"):
        deposit_uptake(faithful, t_start=1.12)  # two frames left
    frames = growing_heap_frames(n_frames=8, n_layer=3000, rise=0.0, length=LENGTH, seed=2)
    still = write_layer_run(tmp_path / "still", frames, c_feed=0.3, gap=0.01, length=LENGTH)
    with pytest.raises(AnalysisError, match=r"no particle was deposited in the time range 0 to 0.4 s"):
        deposit_uptake(still, t_start=0.0)


def test_the_command_writes_one_row_per_along_bin_and_keeps_earlier_runs(faithful: Path, sorting: Path,
                                                                         tmp_path: Path,
                                                                         capsys: pytest.CaptureFixture[str]) -> None:
    import pandas as pd

    one, both = tmp_path / "one.csv", tmp_path / "both.csv"
    assert main(["calibrate", "uptake-heap", str(faithful), "--t-start", "0.1", "--along-bins", "3", "-o", str(one)]) == 0
    assert len(pd.read_csv(one)) == 3
    assert main(["calibrate", "uptake-heap", str(sorting), "--t-start", "0.1", "--along-bins", "3",
                 "--previous", str(one), "-o", str(both)]) == 0
    t = pd.read_csv(both, dtype={"case": str})
    assert len(t) == 6 and t["case"].nunique() == 2
    out = capsys.readouterr().out
    assert "deposit minus layer bottom" in out and "1 run(s) measured now" in out
    assert main(["calibrate", "uptake-heap", "-o", str(tmp_path / "none.csv")]) != 0
    assert "nothing to measure" in capsys.readouterr().err
