"""Deposit analysis of a real (tiny) LIGGGHTS heap: the acceptance claims of the analysis.

One run is shared by the tests of this module: the ``tiny`` preset filled for 1.5 s
of simulated time with a dump every 0.05 s (about 30 s of wall time on one core).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from granmix.core.constants import MIXED_BAND
from granmix.measure.deposit import analyse_run

pytestmark = pytest.mark.liggghts

C_FEED = 0.3


@pytest.fixture(scope="module")
def heap(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import shutil

    from granmix.runs.runner import run
    from granmix.runs.rundir import render

    exe = shutil.which("liggghts")
    if exe is None:
        pytest.fail("liggghts is not installed: run `make setup` (the tests need the real engine)")
    out = render("tiny", tmp_path_factory.mktemp("heap") / "run",
                 {"run": {"duration": 1.5, "dump_interval": 0.05, "restart_interval": 1.0},
                  "feed": {"c_l": C_FEED}})
    run(out, ranks=1, liggghts=exe, progress=False)
    return Path(out)


@pytest.fixture(scope="module")
def metrics(heap: Path) -> dict:
    from granmix.cli import main

    assert main(["analyse", str(heap), "--kinematics"]) == 0
    return json.loads((heap / "metrics.json").read_text())


def test_mass_balance_within_uncertainty(metrics: dict) -> None:
    """The deposit's mean volume concentration equals the feed's (physics brief §6)."""
    dep = metrics["deposit"]
    assert dep["c_feed"] == pytest.approx(C_FEED)
    se = dep["c_deposit_se"]
    assert se is not None and 0 < se < 0.1
    assert abs(dep["c_deposit"] - C_FEED) <= 3 * se, dep


def test_xbar_l_has_a_finite_uncertainty(metrics: dict) -> None:
    se = metrics["xbar_l_se"]
    assert se is not None and math.isfinite(se) and 0 < se < 0.1
    assert metrics["uncertainty"]["blocks"] >= 4
    assert 0 < metrics["xbar_l"] < 1
    assert metrics["simulated_time_s"] == pytest.approx(1.5)
    assert metrics["run_wall_time_s"] > 0


def test_transient_flowing_layer_and_threshold_sensitivity(metrics: dict) -> None:
    sel = metrics["selection"]
    assert sel["steady"] is True and sel["windows_excluded"] >= 1
    fl = metrics["flowing_layer"]
    # a flowing layer a few large diameters deep (physics brief §4: about 5 d_l)
    assert 1 <= fl["delta_over_d_l"] <= 10
    assert 15 <= fl["surface_angle_deg"] <= 50
    # doubling or halving the speed threshold moves xbar_l by far less than the band
    # that separates mixed from segregated
    for key in ("dxbar_l_half", "dxbar_l_double"):
        assert abs(fl["sensitivity"][key]) < MIXED_BAND, fl["sensitivity"]


def test_equal_densities_large_particles_rise(metrics: dict) -> None:
    """Physics brief §3 anchor: R_d = 1.5, R_rho = 1, large particles rise (run out downstream)."""
    assert metrics["offset"] > 2 * metrics["xbar_l_se"]


def test_profile_and_kinematics_tables(heap: Path, metrics: dict) -> None:
    import pandas as pd

    prof = pd.read_csv(heap / "profile.csv")
    assert len(prof) == 20
    assert int(prof["n_small"].sum() + prof["n_large"].sum()) == metrics["deposit"]["n_particles"]
    kin = pd.read_csv(heap / "kinematics.csv")
    assert kin["n_large"].sum() > 0 and kin["shear_rate_1_s"].notna().any()


def test_python_api_matches_the_command(heap: Path, metrics: dict) -> None:
    res = analyse_run(heap)
    assert res is not None
    assert res.metrics["xbar_l"] == metrics["xbar_l"]
    assert res.metrics["xbar_l_se"] == metrics["xbar_l_se"]


def test_the_conventions_study_measures_the_same_dumps_its_baseline_as_analyse(heap: Path, metrics: dict,
                                                                               tmp_path: Path) -> None:
    """`granmix sensitivity conventions` on a real heap: one row per convention, the baseline is `analyse`'s."""
    import pandas as pd

    from granmix.cli import main

    assert main(["sensitivity", "conventions", str(heap), "-o", str(tmp_path)]) == 0
    t = pd.read_csv(tmp_path / "conventions.csv").set_index("convention")
    assert len(t) == 7 and (tmp_path / "conventions.md").exists()
    assert t.loc["baseline", "xbar_l"] == pytest.approx(metrics["xbar_l"], abs=1e-6)
    assert t.loc["baseline", "dxbar_l"] == 0
    feed = json.loads((heap / "scene.json").read_text())["scene"]["geometry"]["feed_length"]
    assert t.loc["past the feed zone", "x_start_m"] >= feed - 1e-12
    assert t.loc["past twice the feed zone", "x_start_m"] >= 2 * feed - 1e-12
    t0 = t.loc["baseline", "t_start_s"]
    span = t.loc["baseline", "t_end_s"] - t0
    assert t.loc["start a quarter later", "t_start_s"] >= t0 + 0.25 * span - 1e-9
    assert t.loc["start half later", "t_start_s"] >= t0 + 0.5 * span - 1e-9
    assert t.loc["start half later", "n_deposited"] < t.loc["baseline", "n_deposited"]
