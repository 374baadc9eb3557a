"""Tests of granmix.measure.deposit.analyse_run on synthetic heap runs with known answers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from granmix.core.errors import AnalysisError
from granmix.measure.deposit import analyse_run
from granmix.measure.heap_input import load_scene

from tests import synthetic
from tests.synthetic import rising_heap_run


def test_analyse_run_recovers_steady_deposit_and_excludes_transient(tmp_path):
    h = rising_heap_run(tmp_path / "run", seed=2)
    res = analyse_run(h.run_dir)
    m = res.metrics
    assert m["xbar_l"] == pytest.approx(h.xbar_steady, abs=0.006)
    # the transient (mixed deposit in the downstream half) was detected and left out
    assert m["selection"]["method"] == "transient excluded automatically"
    assert m["selection"]["t_start_s"] == pytest.approx(h.t_transient, abs=0.26)
    assert m["xbar_l_whole_deposit"] < m["xbar_l"] - 0.01
    # flowing-layer thickness: layer of 10 mm; measured between the 5th percentile of
    # flowing heights and the third-highest top, within a particle diameter
    assert m["flowing_layer"]["delta_m"] == pytest.approx(h.delta, abs=synthetic.D_LARGE)
    # no particle is near the threshold: doubling or halving it changes nothing
    assert m["flowing_layer"]["sensitivity"]["dxbar_l_half"] == 0
    assert m["flowing_layer"]["sensitivity"]["dxbar_l_double"] == 0
    assert m["simulated_time_s"] == pytest.approx(4.0)
    assert m["run_wall_time_s"] == 12.5
    prof = res.profile.to_pandas()
    assert len(prof) == 20 and prof["n_small"].sum() + prof["n_large"].sum() == m["deposit"]["n_particles"]
    # deposited particles are exactly those with t_dep at or before the last frame
    # and after the excluded windows
    t0 = m["selection"]["t_start_s"]
    assert m["deposit"]["n_particles"] == int(np.sum((h.deposit_time > t0) & (h.deposit_time <= 4.0)))


def test_mixed_heap_gives_one_half_within_uncertainty(tmp_path):
    # Mixed steady deposit: large and small land anywhere; xbar_l = 0.5, with a
    # finite uncertainty from the particle noise.
    h = rising_heap_run(tmp_path / "run", c_feed=0.5, t_transient=0.0, n_particles=4000, seed=5,
                        radius_column=False, mode="mixed")
    res = analyse_run(h.run_dir, t_start=0.0)
    m = res.metrics
    assert np.isfinite(m["xbar_l_se"]) and m["xbar_l_se"] > 0
    assert abs(m["xbar_l"] - 0.5) <= 3 * m["xbar_l_se"]
    assert m["deposit"]["c_feed"] == pytest.approx(0.5)
    # mass balance: deposited mean concentration equals the feed within uncertainty
    assert abs(m["deposit"]["c_deposit"] - 0.5) <= 3 * m["deposit"]["c_deposit_se"]


def test_radius_column_and_type_diameters_agree(tmp_path):
    a = rising_heap_run(tmp_path / "a", radius_column=True, seed=4)
    b = rising_heap_run(tmp_path / "b", radius_column=False, seed=4)
    ma, mb = analyse_run(a.run_dir).metrics, analyse_run(b.run_dir).metrics
    assert ma["xbar_l"] == pytest.approx(mb["xbar_l"], abs=1e-9)
    assert ma["deposit"]["volume_m3"] == pytest.approx(mb["deposit"]["volume_m3"], rel=1e-5)


def test_one_multi_frame_gz_file_equals_many_files(tmp_path):
    a = rising_heap_run(tmp_path / "a", seed=6)
    b = rising_heap_run(tmp_path / "b", seed=6, one_file=True, gz=True)
    ma, mb = analyse_run(a.run_dir).metrics, analyse_run(b.run_dir).metrics
    for key in ("xbar_l", "xbar_l_se", "deposit", "windows", "flowing_layer"):
        assert ma[key] == mb[key]


def test_time_range_and_errors(tmp_path):
    h = rising_heap_run(tmp_path / "run", seed=2)
    m = analyse_run(h.run_dir, t_start=2.0, t_end=3.0).metrics
    assert m["selection"]["method"] == "time range given"
    assert m["deposit"]["n_particles"] == int(np.sum((h.deposit_time > 1.75) & (h.deposit_time <= 3.0)))
    with pytest.raises(AnalysisError, match="no dump frame"):
        analyse_run(h.run_dir, t_start=10.0, t_end=11.0)
    with pytest.raises(AnalysisError, match="after"):
        analyse_run(h.run_dir, t_start=3.0, t_end=2.0)
    (h.run_dir / "run.json").unlink()
    with pytest.raises(AnalysisError, match="run.json"):
        analyse_run(h.run_dir)
    assert analyse_run(h.run_dir, require_finished=False) is not None
    (tmp_path / "empty").mkdir()
    with pytest.raises(AnalysisError, match="scene.json"):
        load_scene(tmp_path / "empty")


def test_pure_small_feed_has_an_undefined_centroid(tmp_path):
    h = rising_heap_run(tmp_path / "run", c_feed=0.0, seed=3, mode="mixed", t_transient=0.0)
    m = analyse_run(h.run_dir, t_start=0.0).metrics
    assert np.isnan(m["xbar_l"]) and m["class"].startswith("undefined")
    assert m["deposit"]["n_large"] == 0 and m["deposit"]["c_deposit"] == 0


def test_analyse_command_writes_atomically(tmp_path, capsys):
    from granmix.cli import main

    h = rising_heap_run(tmp_path / "run", seed=2)
    assert main(["analyse", str(h.run_dir), "--kinematics"]) == 0
    assert "xbar_l = 0.85" in capsys.readouterr().out
    names = sorted(p.name for p in h.run_dir.iterdir())
    assert "metrics.json" in names and "profile.csv" in names and "kinematics.csv" in names
    assert not [n for n in names if n.endswith(".in_progress")]
    m = json.loads((h.run_dir / "metrics.json").read_text())  # strict JSON: NaN became null
    assert m["bins"] == 20
    # a defect is reported, exit code 2, and no output is replaced
    (h.run_dir / "post" / "dump.40000.liggghts").write_text("ITEM: TIMESTEP\n40000\n")
    before = (h.run_dir / "metrics.json").read_text()
    assert main(["analyse", str(h.run_dir)]) == 2
    err = capsys.readouterr().err
    assert "dump.40000.liggghts" in err and "line 3" in err
    assert (h.run_dir / "metrics.json").read_text() == before


def test_dump_without_a_needed_column_is_refused(tmp_path):
    from granmix.core.errors import DumpFormatError

    h = rising_heap_run(tmp_path / "run", n_particles=300, n_frames=3, seed=1)
    last = sorted((h.run_dir / "post").iterdir(), key=lambda p: int(p.name.split(".")[1]))[-1]
    last.write_text(last.read_text().replace(" vz ", " omega ", 1))
    with pytest.raises(DumpFormatError, match=rf"{last.name}: line 9: column\(s\) \['vz'\] missing"):
        analyse_run(h.run_dir)


def test_variants_read_the_frames_once_and_equal_separate_analyses(tmp_path, monkeypatch):
    from granmix.measure import deposit

    h = rising_heap_run(tmp_path / "run", seed=2)
    calls = []
    real = deposit.track_frames
    monkeypatch.setattr(deposit, "track_frames", lambda *a, **k: calls.append(1) or real(*a, **k))
    out = deposit.analyse_variants(h.run_dir, [{}, {"t_start": 2.0, "t_end": 3.0}, {"steady_tol": 0.3}])
    assert len(calls) == 1 and len(out) == 3
    monkeypatch.setattr(deposit, "track_frames", real)
    base, ranged = analyse_run(h.run_dir).metrics, analyse_run(h.run_dir, t_start=2.0, t_end=3.0).metrics
    for key in ("xbar_l", "xbar_l_se", "deposit", "windows", "selection"):
        assert out[0].metrics[key] == base[key]
    for key in ("xbar_l", "xbar_l_se", "deposit"):
        assert out[1].metrics[key] == ranged[key]
    # a looser steadiness tolerance never excludes more of the start-up transient
    assert out[2].metrics["selection"]["windows_excluded"] <= base["selection"]["windows_excluded"]
    assert out[2].metrics["selection"]["steady_tol"] == 0.3


def test_x_start_measures_the_rest_of_the_heap_on_its_own_length(tmp_path):
    h = rising_heap_run(tmp_path / "run", seed=7)
    whole = analyse_run(h.run_dir, t_start=1.0)
    L = whole.metrics["heap_length_m"]
    edges = whole.profile.edges
    # 0.12 L is not a bin edge: the measurement starts at the next one, 0.15 L
    part = analyse_run(h.run_dir, t_start=1.0, x_start=0.12 * L)
    p0 = 3
    assert part.metrics["measured_from_m"] == pytest.approx(edges[p0])
    assert part.metrics["bins"] == 17 and part.profile.edges[0] == pytest.approx(edges[p0])
    c = whole.profile.c_l[p0:]
    x = whole.profile.centres[p0:] - edges[p0]
    assert part.metrics["xbar_l"] == pytest.approx(np.sum(x * c) / np.sum(c) / (L - edges[p0]), rel=1e-12)
    assert part.metrics["deposit"]["n_particles"] == (whole.profile.n_small[p0:].sum()
                                                      + whole.profile.n_large[p0:].sum())
    # the flowing layer is measured over the whole heap either way
    assert part.metrics["flowing_layer"]["delta_m"] == whole.metrics["flowing_layer"]["delta_m"]
    prof = part.profile.to_pandas()
    assert prof["x_over_L"].iloc[0] == pytest.approx(0.5 / 17)


@pytest.mark.parametrize("variant, match", [
    ({"x_start": -0.01}, "x_start = -0.01 m: allowed 0 <= x_start"),
    ({"x_start": 10.0}, "at least 2 of the 20 streamwise bins"),
    ({"steady_tol": 0.0}, "steady_tol = 0.0: allowed 0 < steady_tol <= 0.5"),
    ({"steady_tol": 0.7}, "steady_tol = 0.7"),
    ({"t_begin": 1.0}, r"unknown analysis convention\(s\) \['t_begin'\]"),
    ({"t_delay_fraction": 1.0}, "t_delay_fraction = 1.0: allowed 0 <= t_delay_fraction < 1"),
    ({"t_delay": -1.0}, "t_delay = -1.0 s: allowed >= 0 s"),
])
def test_bad_conventions_are_refused_before_any_frame_is_read(tmp_path, monkeypatch, variant, match):
    from granmix.measure import deposit

    h = rising_heap_run(tmp_path / "run", seed=2)
    monkeypatch.setattr(deposit, "track_frames", lambda *a, **k: pytest.fail("frames were read"))
    with pytest.raises(AnalysisError, match=match):
        deposit.analyse_variants(h.run_dir, [{}, variant])


def test_a_later_start_drops_the_first_steady_windows(tmp_path):
    from granmix.measure.deposit import analyse_variants

    h = rising_heap_run(tmp_path / "run", seed=2)
    base, later = (r.metrics for r in analyse_variants(h.run_dir, [{}, {"t_delay": 1.0}]))
    t0 = base["selection"]["t_start_s"]
    assert later["selection"]["t_start_s"] == pytest.approx(t0 + 1.0, abs=1e-9)
    assert later["deposit"]["n_particles"] == int(np.sum((h.deposit_time > t0 + 1.0) & (h.deposit_time <= 4.0)))
    with pytest.raises(AnalysisError, match="leaves no frame"):
        analyse_variants(h.run_dir, [{"t_delay": 50.0}])
    with pytest.raises(AnalysisError, match="only with the transient detected"):
        analyse_variants(h.run_dir, [{"t_delay": 1.0, "t_start": 0.5}])
