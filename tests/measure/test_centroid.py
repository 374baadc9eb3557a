"""Tests of granmix.measure.centroid on synthetic deposits with closed-form answers."""

from __future__ import annotations

import numpy as np
import pytest

from granmix.core.errors import AnalysisError
from granmix.measure.centroid import (
    centroid_offset,
    deposit_profile,
    deposition_steps,
    jackknife_centroid,
    xbar_from_volumes,
)

from tests import synthetic
from tests.synthetic import banded_deposit, ramp_deposit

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


def test_particles_outside_heap_and_on_end_wall():
    prof = deposit_profile(np.array([-0.1, 0.0, 1.0, 1.2]), np.array([True, True, True, True]),
                           np.ones(4), 1.0, bins=4)
    assert prof.n_large.tolist() == [1, 0, 0, 1]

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


def test_xbar_from_volumes_is_the_centroid_of_the_binned_concentration():
    centres = np.array([0.25, 0.75])
    # c_l = 0.5 and 1.0: (0.25 * 0.5 + 0.75 * 1.0) / 1.5
    assert xbar_from_volumes(np.array([1.0, 2.0]), np.array([2.0, 2.0]), centres, 1.0) == pytest.approx(0.875 / 1.5)
    # an empty bin counts as c_l = 0; no large particles at all: NaN
    assert xbar_from_volumes(np.array([0.0, 1.0]), np.array([0.0, 1.0]), centres, 1.0) == 0.75
    assert np.isnan(xbar_from_volumes(np.zeros(2), np.ones(2), centres, 1.0))
