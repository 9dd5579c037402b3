"""Nearest neighbours and refinement schedules of the spectral correspondence."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from spectralpose.correspondence import KDTREE_MAX_DIM, _schedule_ks, nearest_neighbors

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
