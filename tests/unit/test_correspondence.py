"""Nearest neighbours and refinement schedules of the spectral correspondence."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from spectralpose.pose.correspondence import KDTREE_MAX_DIM, _schedule_ks, nearest_neighbors

#: float32 GEMM: a near-tie may resolve to the other point; its distance stays this close
NN_DISTANCE_RTOL = 1e-4


@pytest.mark.parametrize("dim", [3, KDTREE_MAX_DIM + 1, 20, 61])
def test_nearest_neighbors_matches_a_kdtree(dim):
    rng = np.random.default_rng(dim)
    points = rng.standard_normal((3000, dim))
    queries = rng.standard_normal((700, dim))
    idx, dist = nearest_neighbors(queries, points, chunk=64)
    true_dist, true_idx = cKDTree(points).query(queries)
    assert idx.dtype == np.int64 and idx.shape == (700,)
    np.testing.assert_allclose(dist, np.linalg.norm(queries - points[idx], axis=1), rtol=1e-12)
    np.testing.assert_allclose(dist, true_dist, rtol=NN_DISTANCE_RTOL)
    assert np.mean(idx == true_idx) > 0.99


def test_schedule_steps_are_fine_only_at_low_k():
    assert _schedule_ks(5, 60, 4) == list(range(9, 58, 4)) + [60]
    ks = _schedule_ks(5, 40, 2)
    assert ks[:8] == list(range(7, 22, 2)) and ks[-1] == 40
    assert np.all(np.diff(ks)[8:] <= 4) and np.all(np.diff(ks) > 0)
    assert _schedule_ks(5, 5, 2) == []


def test_two_schedules_return_the_winners_own_map():
    """The schedules are compared on a subsample; the winner then runs on the whole sample
    from the same start, so its map is exactly the one that schedule alone gives."""
    from spectralpose import laplace_spectrum
    from spectralpose.pose.correspondence import spectral_correspondence
    from spectralpose.samples import figure_poses

    figs = figure_poses(2, kind="quadruped", seed=0, resolution=32)
    meshes = [f.mesh for f in figs]
    spectra = [laplace_spectrum(m, 61) for m in meshes]
    schedules = ((60, 4), (40, 2))
    both = spectral_correspondence(*spectra, reference_mesh=meshes[0], pose_mesh=meshes[1])
    k_final = both.functional_map.shape[0]
    winner = next(s for s in schedules if s[0] == k_final)
    alone = spectral_correspondence(
        *spectra, reference_mesh=meshes[0], pose_mesh=meshes[1], schedules=(winner,)
    )
    np.testing.assert_array_equal(both.match, alone.match)
    np.testing.assert_array_equal(both.functional_map, alone.functional_map)
    assert both.distortion == alone.distortion
