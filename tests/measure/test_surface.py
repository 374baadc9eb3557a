"""Tests of granmix.measure.surface: the geometry of one frame, on synthetic data with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from granmix.core.errors import AnalysisError
from granmix.measure.surface import (
    bin_edges,
    bin_index,
    check_1d,
    flowing_layer_bottom,
    free_surface,
    kth_of_flagged,
)


def lattice_heap(heights: list[float], bin_width: float = 1.0, columns: int = 4, dz: float = 0.1,
                 volume: float = 0.01) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A heap of equal particles on a regular lattice: in bin p, ``columns`` columns of
    centres every ``dz`` from ``dz/2`` up to height ``heights[p]`` (a multiple of dz).
    At uniform packing the equivalent solid height of bin p is ``heights[p]`` exactly."""
    xs, zs = [], []
    for p, height in enumerate(heights):
        n = round(height / dz)
        z = (np.arange(n) + 0.5) * dz
        for c in range(columns):
            xs.append(np.full(n, (p + (c + 0.5) / columns) * bin_width))
            zs.append(z)
    x, z = np.concatenate(xs), np.concatenate(zs)
    edges = np.arange(len(heights) + 1) * bin_width
    return x, z, np.full(x.size, volume), edges


# --------------------------------------------------------------------------- bins


def test_bin_edges_cover_the_heap_uniformly():
    np.testing.assert_allclose(bin_edges(0.5, 4), [0, 0.125, 0.25, 0.375, 0.5])
    with pytest.raises(AnalysisError, match="bins"):
        bin_edges(1.0, 0)
    with pytest.raises(AnalysisError, match="heap_length"):
        bin_edges(0.0, 4)


def test_bin_index_puts_the_end_wall_in_the_last_bin_and_leaves_out_the_rest():
    edges = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    x = np.array([-1e-9, 0.0, 0.2499, 0.25, 0.99, 1.0, 1.0 + 1e-9])
    assert bin_index(x, edges).tolist() == [-1, 0, 0, 1, 3, 3, -1]


def test_check_1d_names_the_offending_array():
    assert check_1d("x", [1.0, 2.0], 2).shape == (2,)
    with pytest.raises(AnalysisError, match="z must be an"):
        check_1d("z", np.zeros((2, 2)))
    with pytest.raises(AnalysisError, match="volume must have length N = 3"):
        check_1d("volume", np.zeros(2), 3)


# --------------------------------------------------------------------------- free surface


def test_free_surface_of_a_lattice_heap_is_its_height():
    heights = [5.3, 4.7, 3.2, 2.6, 2.0]  # a few slices tall: the bulk value needs full slices
    x, z, vol, edges = lattice_heap(heights)
    zs = free_surface(x, z, vol, edges, slice_thickness=1.0)
    np.testing.assert_allclose(zs, heights, atol=1e-9)
    # the slice grid does not matter for a uniform packing
    np.testing.assert_allclose(free_surface(x, z, vol, edges, slice_thickness=0.7), heights, atol=1e-9)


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


def test_a_packed_clump_above_a_gap_is_not_part_of_the_column():
    # particles packed in the feed insertion region, two empty slices above the heap
    x, z, vol, edges = lattice_heap([4.0])
    clump = (np.arange(10) + 0.5) * 0.1 + 6.0
    x2 = np.concatenate([x, np.full(clump.size * 4, 0.5)])
    z2 = np.concatenate([z, np.tile(clump, 4)])
    zs = free_surface(x2, z2, np.full(x2.size, 0.01), edges, slice_thickness=1.0)
    assert zs[0] == pytest.approx(4.0, abs=1e-9)


def test_one_thin_slice_inside_the_column_does_not_end_it():
    # one slice of the column holds a third of the bulk volume (counting noise in a
    # real frame): the column, and its surface, go on above it
    x, z, vol, edges = lattice_heap([6.0])
    thin = (z > 3.0) & (z < 4.0) & (np.arange(z.size) % 3 != 0)
    zs = free_surface(x[~thin], z[~thin], vol[~thin], edges, slice_thickness=1.0)
    assert zs[0] == pytest.approx(6.0, abs=1e-9)
    # two consecutive thin slices do end it
    thin2 = (z > 3.0) & (z < 5.0) & (np.arange(z.size) % 3 != 0)
    zs2 = free_surface(x[~thin2], z[~thin2], vol[~thin2], edges, slice_thickness=1.0)
    assert zs2[0] < 4.0


def test_free_surface_ignores_particles_outside_the_heap_and_checks_its_arguments():
    x, z, vol, edges = lattice_heap([2.0, 1.0])
    xo = np.concatenate([x, [-0.5, 2.5]])
    zo = np.concatenate([z, [9.0, 9.0]])
    vo = np.concatenate([vol, [1.0, 1.0]])
    np.testing.assert_allclose(free_surface(xo, zo, vo, edges, 1.0), [2.0, 1.0], atol=1e-9)
    assert np.isnan(free_surface(np.array([5.0]), np.array([0.0]), np.array([1.0]), edges, 1.0)).all()
    with pytest.raises(AnalysisError, match="slice_thickness"):
        free_surface(x, z, vol, edges, 0.0)
    with pytest.raises(AnalysisError, match="fraction"):
        free_surface(x, z, vol, edges, 1.0, fraction=1.0)
    with pytest.raises(AnalysisError, match="length"):
        free_surface(x, z[:-1], vol, edges, 1.0)


# --------------------------------------------------------------------------- flowing layer


def test_flowing_bottom():
    edges = np.array([0.0, 1.0, 2.0])
    z = np.linspace(0, 1, 101)
    fl = z >= 0.6
    zb = flowing_layer_bottom(np.full(101, 0.5), z, fl, edges)
    assert zb[0] == pytest.approx(0.62)
    assert np.isnan(zb[1])


def test_flowing_bottom_per_bin_quantile_and_minimum_count():
    # bin 0: flowing from 0.3 up; bin 1: only two flowing particles (too few);
    # bin 2: flowing from 0.8 up, in shuffled order
    rng = np.random.default_rng(1)
    z0 = np.linspace(0, 1, 11)
    z2 = rng.permutation(np.linspace(0, 1, 11))
    x = np.concatenate([np.full(11, 0.5), [1.5, 1.5, 1.5], np.full(11, 2.5)])
    z = np.concatenate([z0, [0.1, 0.9, 1.0], z2])
    fl = np.concatenate([z0 >= 0.3 - 1e-12, [False, True, True], z2 >= 0.8 - 1e-12])
    edges = np.array([0.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(flowing_layer_bottom(x, z, fl, edges, quantile=0.0), [0.3, np.nan, 0.8])
    # the median of the 8 flowing heights 0.3 .. 1.0 of bin 0 is the 4th (floor(0.5 * 7) = 3)
    assert flowing_layer_bottom(x, z, fl, edges, quantile=0.5)[0] == pytest.approx(0.6)
    assert flowing_layer_bottom(x, z, fl, edges, quantile=0.0, min_count=2)[1] == pytest.approx(0.9)
    with pytest.raises(AnalysisError, match="quantile"):
        flowing_layer_bottom(x, z, fl, edges, quantile=1.0)


def test_kth_of_flagged_on_sorted_particles():
    z = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    b = np.array([-1, 0, 0, 0, 2, 2])
    flag = np.array([True, True, False, True, True, True])
    out = kth_of_flagged(z, b, flag, 3, quantile=0.99, min_count=1)
    np.testing.assert_allclose(out, [0.2, np.nan, 0.5])   # floor(0.99 * 1) = 0: the lower one
    assert np.isnan(kth_of_flagged(z, b, np.zeros(6, bool), 3, 0.0, 1)).all()
