"""Tests of granmix.measure.heap_balance: the large species' mass balance in a heap's layer.

Two synthetic layers with known kinematics: one that conserves each species' volume while
it slows along the surface (:func:`tests.synthetic.balanced_layer_frames`), where the
balance must find the relative velocity its construction gives and the direct estimate
measures; and one whose large particles drift upward at a constant speed through a layer
that does not change along the surface (:func:`tests.synthetic.flowing_layer_frames`),
which no steady layer can do: the balance must find no relative transport there and
report the disagreement.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from granmix.core.errors import AnalysisError
from granmix.measure.heap_balance import BINS_COLUMNS, SUMMARY_COLUMNS, layer_balance

from tests.synthetic import D_LARGE, D_SMALL, balanced_layer_frames, flowing_layer_frames, write_layer_run

LENGTH = 0.1        # m, heap length
DEPTH = 0.02        # m, layer depth
GAMMA = 20.0        # 1/s, shear rate at the feed end
DECAY = 0.15        # m, along-surface length over which the layer's speed would fall to zero
GAP = 0.01          # m, plate distance
NORMAL_BINS = 6     # one large diameter each: 18 mm of the 20 mm layer
# m, the first along bin (2 cm of 5) left out as a heap's feed region is: there the deepest
# centres of the synthetic layer, whose feet on the surface line lie in it, are at x < 0,
# outside the heap the analysis reads
FEED = 0.02


def relative_velocity() -> float:
    """``w_L - w_S`` of the balanced layer (m/s), from its construction."""
    rl, rs = D_LARGE / 2, D_SMALL / 2
    return GAMMA / DECAY * (DEPTH * (rl - rs) - (rl ** 2 - rs ** 2) / 2)


@pytest.fixture(scope="module")
def balanced(tmp_path_factory: pytest.TempPathFactory) -> Path:
    frames = balanced_layer_frames(n_frames=48, n_particles=8000, c_l=0.4, shear_rate=GAMMA, depth=DEPTH,
                                   length=LENGTH, decay_length=DECAY, seed=3)
    return write_layer_run(tmp_path_factory.mktemp("layers") / "balanced", frames, c_feed=0.4, gap=GAP, length=LENGTH,
                           feed_length=FEED)


@pytest.fixture(scope="module")
def faster(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The balanced layer with its large particles 20 % faster along the surface (and so faster down)."""
    frames = balanced_layer_frames(n_frames=48, n_particles=8000, c_l=0.4, shear_rate=GAMMA, depth=DEPTH,
                                   length=LENGTH, decay_length=DECAY, large_speedup=0.2, seed=5)
    return write_layer_run(tmp_path_factory.mktemp("layers") / "faster", frames, c_feed=0.4, gap=GAP, length=LENGTH,
                           feed_length=FEED)


@pytest.fixture(scope="module")
def drifting(tmp_path_factory: pytest.TempPathFactory) -> Path:
    frames = flowing_layer_frames(n_frames=48, n_particles=8000, c_l=0.4, shear_rate=GAMMA, w_l=0.004,
                                  depth=DEPTH, length=LENGTH, seed=4)
    return write_layer_run(tmp_path_factory.mktemp("layers") / "drifting", frames, c_feed=0.4, gap=GAP, length=LENGTH,
                           feed_length=FEED)


def test_a_balanced_layer_gives_the_relative_velocity_of_its_construction(balanced: Path) -> None:
    bins, summary = layer_balance(balanced, t_start=0.0, along_bins=5, normal_bins=NORMAL_BINS)
    assert list(bins.columns) == list(BINS_COLUMNS) and list(summary) == list(SUMMARY_COLUMNS)
    # interior bins (both bands' tops are in the top bin): w_L - w_mix = (1 - c) (w_L - w_S)
    inner = bins[bins["used"] & (bins["z_d_l"] > -NORMAL_BINS + 0.5)]
    truth = (1 - inner["c_l"]) * relative_velocity()
    for col in ("w_l", "w_l_balance"):
        z = (inner[col] - truth) / inner[col + "_se"]
        assert np.all(np.abs(z) < 4), (col, z.round(2).tolist())
    # the two estimates agree in the summary, and the large particles move with the mixture
    assert abs(summary["z"]) < 2
    assert summary["y_balance"] == pytest.approx(summary["y"], abs=2 * math.hypot(summary["y_se"], summary["y_balance_se"]))
    assert summary["y"] > 0 and summary["u_l_over_u"] == pytest.approx(1.0, abs=0.02)


def test_large_particles_running_ahead_are_balanced_with_their_own_along_speed(faster: Path) -> None:
    # their own along flux, not the mixture's, feeds the balance: with the mixture's the
    # balance would miss the relative velocity their faster descent gives
    bins, summary = layer_balance(faster, t_start=0.0, along_bins=5, normal_bins=NORMAL_BINS)
    inner = bins[bins["used"]]
    z = (inner["w_l_balance"] - inner["w_l"]) / np.hypot(inner["w_l_balance_se"], inner["w_l_se"])
    assert np.all(np.abs(z) < 4), z.round(2).tolist()
    assert abs(summary["z"]) < 3
    assert summary["u_l_over_u"] == pytest.approx(1.2 / (1 + 0.4 * 0.2), rel=0.03)
    assert summary["y"] < 0  # descending faster than the mixture: the relative velocity is downward


def test_a_drift_no_steady_layer_can_have_is_found_out(drifting: Path) -> None:
    bins, summary = layer_balance(drifting, t_start=0.0, along_bins=5, normal_bins=NORMAL_BINS)
    inner = bins[bins["used"] & (bins["z_d_l"] > -NORMAL_BINS + 0.5)]
    # the direct estimate sees the drift, the balance sees a layer that does not change along x
    assert np.nanmean(inner["w_l"]) == pytest.approx(0.004, rel=0.15)
    assert abs(np.nanmean(inner["w_l_balance"])) < 0.2 * 0.004
    assert summary["z"] < -4


def test_the_feed_region_is_left_out_and_refused_when_it_leaves_no_pair(tmp_path: Path) -> None:
    frames = balanced_layer_frames(n_frames=6, n_particles=2000, seed=1)
    run = write_layer_run(tmp_path / "run", frames, c_feed=0.4, gap=GAP, length=LENGTH, feed_length=0.03)
    bins, _ = layer_balance(run, t_start=0.0, along_bins=5, normal_bins=NORMAL_BINS)
    # along bins of 2 cm: the pairs whose upstream bin starts before 3 cm are not used
    assert not bins.loc[bins["x_m"] < 0.05, "used"].any() and bins.loc[bins["x_m"] >= 0.06, "used"].any()
    wide = write_layer_run(tmp_path / "wide", frames, c_feed=0.4, gap=GAP, length=LENGTH, feed_length=0.05)
    with pytest.raises(AnalysisError, match=r"along_bins = 3: no pair of along bins starts beyond the feed region "
                                            r"\(geometry.feed_length = 0.05 m of 0.1 m\); allowed >= 4"):
        layer_balance(wide, t_start=0.0, along_bins=3, normal_bins=NORMAL_BINS)


@pytest.mark.parametrize("kwargs, message", [
    ({"along_bins": 2}, r"along_bins = 2: allowed an integer >= 3"),
    ({"min_shear_rate": 0.0}, r"min_shear_rate = 0.0: allowed 0 < f <= 1"),
    ({"normal_bins": 1}, r"normal_bins = 1: allowed an integer >= 2"),
])
def test_parameters_out_of_range_are_refused(balanced: Path, kwargs: dict, message: str) -> None:
    with pytest.raises(AnalysisError, match=message):
        layer_balance(balanced, t_start=0.0, **kwargs)


def test_the_command_writes_both_tables_and_keeps_an_earlier_summary(balanced: Path, drifting: Path, tmp_path: Path,
                                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """`granmix calibrate balance-heap`: a summary row per run, the bins on request, `--previous` keeps past runs."""
    import pandas as pd

    from granmix.cli import main

    one, both, bins = tmp_path / "one.csv", tmp_path / "both.csv", tmp_path / "bins.csv"
    args = ["--t-start", "0", "--along-bins", "5", "--normal-bins", str(NORMAL_BINS)]
    assert main(["calibrate", "balance-heap", str(balanced), *args, "-o", str(one), "--bins", str(bins)]) == 0
    first = pd.read_csv(one, dtype={"case": str})
    _, summary = layer_balance(balanced, t_start=0.0, along_bins=5, normal_bins=NORMAL_BINS)
    assert list(first.columns) == list(SUMMARY_COLUMNS) and len(first) == 1
    assert first["y_balance"].iloc[0] == pytest.approx(summary["y_balance"], rel=1e-5)
    assert list(pd.read_csv(bins).columns) == list(BINS_COLUMNS)
    assert main(["calibrate", "balance-heap", str(drifting), *args, "--previous", str(one), "-o", str(both)]) == 0
    table = pd.read_csv(both, dtype={"case": str})
    assert len(table) == 2 and table["case"].iloc[0] == first["case"].iloc[0]
    assert "from the balance" in capsys.readouterr().out
    bad = tmp_path / "bad.csv"
    bad.write_text("case,y\na,1\n")
    assert main(["calibrate", "balance-heap", str(drifting), *args, "--previous", str(bad), "-o", str(both)]) != 0
    assert "bad.csv" in capsys.readouterr().err


def test_the_balance_of_exact_fields_is_the_closed_form() -> None:
    """Fields without noise: the mixture's along flux falls linearly along the surface and the
    large particles carry (1 + k) times their share of it, so their relative normal velocity
    at depth h below the top is ``-k F0 h / (lambda phi)`` (from the two balances). The along
    bins are foot ranges, so their centres lie dx / cos(theta) apart along the surface."""
    from granmix.measure.heap_balance import _pair_balance

    angle, lam, F0, phi, c0, k = math.radians(30.0), 0.5, 0.2, 0.6, 0.3, 0.25
    along = np.array([0.0, 0.1, 0.2])
    dn = np.full((1, 5), 0.003)
    s = 0.5 * (along[1:] + along[:-1]) / math.cos(angle)
    flux = np.repeat((F0 * (1 - s / lam))[:, None], 5, axis=1)   # phi u per unit depth, m/s
    fields = {"flux": flux, "flux_l": c0 * (1 + k) * flux, "phi": np.full_like(flux, phi),
              "phi_c": np.full_like(flux, phi * c0), "c": np.full_like(flux, c0),
              "w_l": np.zeros_like(flux), "shear": np.ones_like(flux)}
    out = _pair_balance(fields, along, dn, angle)
    h = 0.003 * (5 - np.arange(5) - 0.5)  # from the top of the highest bin down to each bin's centre
    np.testing.assert_allclose(out["w_l_balance"][0], -k * F0 * h / (lam * phi), rtol=1e-12)
    np.testing.assert_allclose(out["flux_l"] / out["flux_mix"], 1 + k, rtol=1e-12)
