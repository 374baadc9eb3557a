"""Tests of granmix.measure.deposit on synthetic deposits with closed-form answers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from granmix.measure.deposit import (
    analyse_run,
    bin_edges,
    centroid_offset,
    deposit_profile,
    deposition_steps,
    flowing_layer_bottom,
    free_surface,
    jackknife_centroid,
    load_scene,
)
from granmix.core.errors import AnalysisError

from tests import synthetic
from tests.synthetic import banded_deposit, ramp_deposit, rising_heap_run

P = 20


def binned_banded_answer(c_l: float, mode: str, bins: int = P) -> float:
    """xbar_l a P-bin analysis gives for an ideal banded deposit (continuous density).

    The large band covers a fraction f_p of bin p's length, and the deposited volume per
    unit length is the same everywhere, so c_l,p = f_p exactly.
    """
    edges = np.linspace(0, 1, bins + 1)
    lo, hi = {"downstream": (1 - c_l, 1.0), "upstream": (0.0, c_l), "uniform": (0.0, 1.0)}[mode]
    if mode == "uniform":
        f = np.full(bins, c_l)
    else:
        f = np.clip(np.minimum(edges[1:], hi) - np.maximum(edges[:-1], lo), 0, None) * bins
    centres = 0.5 * (edges[1:] + edges[:-1])
    return float(np.sum(centres * f) / np.sum(f))


def sampling_tolerance(dep, bins: int = P) -> float:
    """Bound on xbar_l error from whole particles: stratified placement puts each bin's
    count within one particle of its share, so c_l,p moves by at most about
    2 v_max / V_p."""
    prof = deposit_profile(dep.x, dep.is_large, dep.volume, 1.0, bins)
    v_bin = prof.v_small + prof.v_large
    dc = 2 * dep.volume.max() / v_bin
    c = np.nan_to_num(prof.c_l)
    xbar = np.sum(prof.centres * c) / c.sum()
    return float(np.sum(np.abs(prof.centres - xbar) * dc) / c.sum())


@pytest.mark.parametrize("c_l", [0.3, 0.33, 0.1, 0.6])
@pytest.mark.parametrize("mode,closed_form", [
    ("uniform", lambda c: 0.5),
    ("downstream", lambda c: 1 - c / 2),
    ("upstream", lambda c: c / 2),
])
def test_closed_form_deposits(c_l, mode, closed_form):
    dep = banded_deposit(c_l, mode, seed=3)
    prof = deposit_profile(dep.x, dep.is_large, dep.volume, heap_length=1.0, bins=P)
    got = centroid_offset(prof.c_l, prof.centres, 1.0)
    binned = binned_banded_answer(c_l, mode)
    binning_error = abs(binned - closed_form(c_l))
    # A band edge inside a bin smears the band over that bin: the error is at most
    # the bin's share of the centroid, below 1 / (2 P).
    assert binning_error <= 1 / (2 * P)
    if mode == "uniform" or abs(c_l * P - round(c_l * P)) < 1e-9:
        assert binning_error < 1e-12  # band edge on a bin edge
    tol = sampling_tolerance(dep)
    assert abs(got.xbar_l - closed_form(c_l)) <= binning_error + tol, (got, binned, tol)
    assert abs(got.xbar_l - binned) <= tol
    assert got.offset == pytest.approx(got.xbar_l - 0.5)


def test_volume_weighting_not_count_weighting():
    dep, c_exact = ramp_deposit(seed=1)
    prof = deposit_profile(dep.x, dep.is_large, dep.volume, 1.0, P)
    np.testing.assert_allclose(prof.c_l, c_exact, rtol=1e-12)
    centres = prof.centres
    expected = np.sum(centres * c_exact) / np.sum(c_exact)
    got = centroid_offset(prof.c_l, centres, 1.0).xbar_l
    assert got == pytest.approx(expected, abs=1e-12)
    # What a count-weighted analysis would report: far outside the agreement above.
    n_frac = prof.n_large / (prof.n_large + prof.n_small)
    count_based = np.sum(centres * n_frac) / np.sum(n_frac)
    assert abs(count_based - expected) > 0.01
    # equal volumes per particle would make the two agree: the test has teeth only
    # because the species differ in size
    assert synthetic.sphere_volume(0.004) / synthetic.sphere_volume(0.002) == pytest.approx(8)


def test_centroid_errors_and_empty_bins():
    with pytest.raises(AnalysisError, match="no large particles"):
        centroid_offset(np.zeros(20), np.arange(20) + 0.5, 20.0)
    c = np.full(4, np.nan)
    c[3] = 1.0
    assert centroid_offset(c, np.array([0.5, 1.5, 2.5, 3.5]), 4.0).xbar_l == pytest.approx(3.5 / 4)
    with pytest.raises(AnalysisError, match="shape"):
        centroid_offset(np.zeros((2, 2)), np.zeros(2), 1.0)
    with pytest.raises(AnalysisError, match="length"):
        deposit_profile(np.zeros(3), np.zeros(2, bool), np.ones(3), 1.0)
    with pytest.raises(AnalysisError, match="volumes"):
        deposit_profile(np.zeros(2), np.zeros(2, bool), np.array([1.0, 0.0]), 1.0)
    with pytest.raises(AnalysisError, match="bins"):
        bin_edges(1.0, 0)


def test_particles_outside_heap_and_on_end_wall():
    prof = deposit_profile(np.array([-0.1, 0.0, 1.0, 1.2]), np.array([True, True, True, True]),
                           np.ones(4), 1.0, bins=4)
    assert prof.n_large.tolist() == [1, 0, 0, 1]


def test_free_surface_of_a_packed_column_with_dilute_material_above():
    # bin 0: a column of unit cubes packed to H = 10.4 (by centre), plus a dilute
    # "feed stream" far above; bin 1: nothing
    rng = np.random.default_rng(0)
    h = 1.0
    zc = np.concatenate([np.arange(0.05, 10.4, 0.1), 15 + 5 * rng.random(5)])
    x = np.full(zc.size, 0.5)
    zs = free_surface(x, zc, np.full(zc.size, 0.1), np.array([0.0, 1.0, 2.0]), h)
    # exact for a uniform density of centres; whole centres every 0.1 leave an error
    # of up to half their spacing
    assert zs[0] == pytest.approx(10.4, abs=0.051)
    assert np.isnan(zs[1])


def test_flowing_bottom():
    edges = np.array([0.0, 1.0, 2.0])
    z = np.linspace(0, 1, 101)
    fl = z >= 0.6
    zb = flowing_layer_bottom(np.full(101, 0.5), z, fl, edges)
    assert zb[0] == pytest.approx(0.62)
    assert np.isnan(zb[1])


def test_deposition_steps():
    steps = np.array([10, 20, 30, 40])
    first_seen = np.array([10, 10, 30, 40, np.iinfo(np.int64).max, 20])
    last_flow = np.array([-1, 20, 30, 40, -1, -1])
    got = deposition_steps(first_seen, last_flow, steps)
    assert got.tolist() == [10, 30, 40, -1, -1, 20]


def test_jackknife_matches_known_block_statistics():
    # identical blocks: no spread, zero uncertainty; the pooled value is the block value
    vl = np.tile(np.linspace(0, 1, 20), (5, 1))
    va = np.ones((5, 20))
    out = jackknife_centroid(vl, va, (np.arange(20) + 0.5) / 20, 1.0)
    assert out["xbar_l_se"] == pytest.approx(0.0, abs=1e-15)
    assert out["xbar_l"] == pytest.approx(out["xbar_l_blocks"][0])
    one = jackknife_centroid(vl[:1], va[:1], (np.arange(20) + 0.5) / 20, 1.0)
    assert np.isnan(one["xbar_l_se"])


def test_jackknife_coverage_on_synthetic_blocks():
    """The uncertainty method is calibrated: +-2 SE covers the truth about 9 times in 10.

    Each of 300 deposits consists of 8 time blocks; each block deposits particles at
    random x with a volume concentration rising linearly along the heap (so xbar_l is
    known in closed form) and with block-to-block fluctuations of the whole profile
    (the correlated part a particle bootstrap would miss).
    """
    rng = np.random.default_rng(7)
    bins, nb = 20, 8
    centres = (np.arange(bins) + 0.5) / bins
    c_mean = 0.2 + 0.4 * centres
    truth = np.sum(centres * c_mean) / np.sum(c_mean)
    inside = 0
    n_rep = 300
    for _ in range(n_rep):
        tilt = rng.normal(0, 0.1, nb)  # per-block tilt of the profile
        vl = np.empty((nb, bins))
        va = np.empty((nb, bins))
        for b in range(nb):
            c_b = np.clip(c_mean + tilt[b] * (centres - 0.5), 0, 1)
            n = rng.poisson(60, bins)
            large = rng.binomial(n, c_b)
            vl[b], va[b] = large, n
        out = jackknife_centroid(vl, va, centres, 1.0)
        inside += abs(out["xbar_l"] - truth) <= 2 * out["xbar_l_se"]
    coverage = inside / n_rep
    # Student t with 7 degrees of freedom gives 0.915 for +-2 SE
    assert 0.85 <= coverage <= 0.97, coverage


# --------------------------------------------------------------------------- whole runs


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


def test_mpi4py_is_not_needed_to_import_or_run_serially():
    import subprocess
    import sys

    code = ("import sys, os\n"
            "for v in ('OMPI_COMM_WORLD_SIZE', 'PMI_SIZE', 'PMIX_RANK', 'MPI_LOCALNRANKS'):\n"
            "    os.environ.pop(v, None)\n"
            "import granmix, granmix.cli, granmix.measure.dumps, granmix.measure.deposit, granmix.measure.kinematics\n"
            "from granmix.measure.parallel import world\n"
            "c = world()\n"
            "print(c.rank, c.size, 'mpi4py' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["0", "1", "False"]


def test_serial_communicator():
    from granmix.measure.parallel import Communicator

    c = Communicator(None)
    assert (c.rank, c.size, c.is_root, c.owns(5)) == (0, 1, True, True)
    assert c.gather(3) == [3] and c.bcast(4) == 4 and c.allreduce_int(7, "max") == 7
    np.testing.assert_array_equal(c.reduce_array(np.array([1, 2]), "min"), [1, 2])
    with pytest.raises(ValueError):
        c.reduce_array(np.array([1.5]), "max")
    with pytest.raises(KeyError):
        c.agree(KeyError("x"))
    c.agree(None)
