"""Tests of granmix.measure.kinematics on synthetic flowing layers with prescribed kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from granmix.core.errors import AnalysisError
from granmix.measure.kinematics import combine_kinematics, fit_surface, frame_kinematics

from tests.synthetic import flowing_layer_frames

LENGTH = 0.1
DEPTH = 0.02


def measure(frames, along=3, normal=8):
    along_edges = np.linspace(0.0, LENGTH, along + 1)
    normal_edges = np.linspace(-DEPTH, 0.0, normal + 1)
    edges_x = np.linspace(0.0, LENGTH, 11)
    per = []
    for k, f in enumerate(frames):
        surface = fit_surface(f.x, f.z, f.volume, edges_x, 0.003)
        per.append(frame_kinematics(f.x, f.z, f.vx, f.vz, f.is_large, f.volume, surface,
                                    along_edges, normal_edges, timestep=k))
    return combine_kinematics(per, along_edges, normal_edges)


def interior(a):
    """Bins clear of the free surface.  Centres of large particles cannot come as close
    to the surface as those of small ones, so the top bin (2.5 mm here) is reachable by
    large centres over its lower 1 mm only: it has a genuinely lower c_l than the layer,
    and so few large particles per frame that some frames have none."""
    return a[:, :-1]


def test_surface_fit_recovers_the_line():
    f = flowing_layer_frames(n_frames=1, n_particles=20000, seed=1)[0]
    a, b = fit_surface(f.x, f.z, f.volume, np.linspace(0, 0.09, 10), 0.003)
    assert b == pytest.approx(-np.tan(np.radians(25)), abs=0.02)
    # particle centres stop a radius below the surface line
    assert a == pytest.approx(0.05, abs=0.0025)


@pytest.mark.parametrize("w_l", [0.004, -0.003, 0.0])
def test_linear_shear_and_segregation_velocity_recovered(w_l):
    gamma = 20.0
    frames = flowing_layer_frames(n_frames=40, n_particles=4000, c_l=0.4, shear_rate=gamma,
                                  w_l=w_l, depth=DEPTH, length=LENGTH, seed=11)
    k = measure(frames)
    # every bin below the top one within 3.5 standard errors (a 21-bin family; a
    # 3.5-sigma excursion has probability ~1e-2 over the family)
    for est, se, truth in ((k.shear_rate, k.shear_rate_se, gamma), (k.w_l, k.w_l_se, w_l),
                           (k.c_l, k.c_l_se, 0.4)):
        est, se = interior(est), interior(se)
        assert np.all(np.isfinite(est)) and np.all(se > 0)
        z = (est - truth) / se
        assert np.all(np.abs(z) < 3.5), z
    # the standard errors are honest: the scatter of the z-scores is about 1
    zw = ((interior(k.w_l) - w_l) / interior(k.w_l_se)).ravel()
    assert 0.6 < zw.std() < 1.5
    # and the pooled estimate is right to a few percent of the prescribed value
    assert np.mean(k.shear_rate) == pytest.approx(gamma, rel=0.03)  # top bin included
    assert k.n_large.sum() > 0 and k.n_small.sum() > 0
    assert np.all(interior(k.n_frames) == 40)


def test_segregation_velocity_is_volume_weighted():
    # Mixture velocity weighted by counts instead of volumes would shift w_l by
    # w_l * (volume fraction - count fraction) / (1 - c): detectable here.
    w_l = 0.01
    frames = flowing_layer_frames(n_frames=40, n_particles=4000, c_l=0.5, w_l=w_l, noise=0.005,
                                  d_l=0.004, seed=3)
    k = measure(frames)
    est = np.nanmean(interior(k.w_l))
    assert est == pytest.approx(w_l, rel=0.05)


@pytest.mark.parametrize("u_slip", [0.0, 0.01])
def test_large_species_along_surface_velocity_recovered(u_slip):
    # large particles faster than the profile by u_slip: their own mean is the profile's
    # plus u_slip, the volume-weighted mixture's the profile's plus c_l u_slip
    c_l = 0.4
    frames = flowing_layer_frames(n_frames=40, n_particles=4000, c_l=c_l, u_slip=u_slip, noise=0.01, seed=5)
    k = measure(frames)
    diff, se = interior(k.u_large - k.u), interior(np.hypot(k.u_large_se, k.u_se))
    assert np.all(np.isfinite(diff)) and np.all(se > 0)
    assert np.all(np.abs((diff - (1 - c_l) * u_slip) / se) < 3.5)
    assert np.mean(diff) == pytest.approx((1 - c_l) * u_slip, abs=0.1 * 0.01)
    assert {"u_large_m_s", "u_large_se_m_s"} <= set(k.to_pandas())


def test_table_and_errors():
    frames = flowing_layer_frames(n_frames=3, n_particles=500, seed=2)
    k = measure(frames, along=2, normal=4)
    df = k.to_pandas()
    assert len(df) == 8
    assert {"x_surface_m", "n_m", "c_l", "c_l_se", "shear_rate_1_s", "w_l_m_s", "w_l_se_m_s", "n_large"} <= set(df)
    with pytest.raises(AnalysisError, match="at least one frame"):
        combine_kinematics([], np.array([0, 1.0]), np.array([-1.0, 0]))
    f = frames[0]
    with pytest.raises(AnalysisError, match="length"):
        frame_kinematics(f.x, f.z[:-1], f.vx, f.vz, f.is_large, f.volume, (0.0, 0.0),
                         np.array([0, 1.0]), np.array([-1.0, 0]))
    with pytest.raises(AnalysisError, match="increasing"):
        frame_kinematics(f.x, f.z, f.vx, f.vz, f.is_large, f.volume, (0.0, 0.0),
                         np.array([1.0, 0]), np.array([-1.0, 0]))
    with pytest.raises(AnalysisError, match="at least 2"):
        fit_surface(np.array([0.01]), np.array([0.0]), np.array([1e-9]), np.linspace(0, 0.1, 5), 0.003)
