"""Shape-DNA: the paper's and Reuter's forms, distances, retrieval scores."""

from __future__ import annotations

import numpy as np
import pytest

from spectralpose import (
    laplace_spectrum,
    retrieval_scores,
    shape_dna,
    shape_dna_distance,
    shape_dna_distances,
)
from spectralpose.samples import torus


@pytest.fixture(scope="module")
def torus_spectrum():
    return laplace_spectrum(torus(40, 20), 12)


def test_shape_dna_forms(torus_spectrum):
    d = shape_dna(torus_spectrum, 10)
    assert d.shape == (10,) and d[0] == 0.0 and d[1] == 1.0
    assert np.all(np.diff(d) >= 0)
    a = shape_dna(torus_spectrum, 10, normalization="area")
    np.testing.assert_allclose(a, torus_spectrum.eigenvalues[:10] * torus_spectrum.area)
    assert a[0] == 0.0


def test_area_form_is_scale_invariant(torus_spectrum):
    big = torus(40, 20, major=3.0, minor=1.05)  # the same torus scaled by 3
    b = shape_dna(laplace_spectrum(big, 12), 10, normalization="area")
    a = shape_dna(torus_spectrum, 10, normalization="area")
    np.testing.assert_allclose(b, a, rtol=1e-8, atol=1e-9)


def test_shape_dna_errors(torus_spectrum):
    with pytest.raises(ValueError, match="has 12"):
        shape_dna(torus_spectrum, 20)
    with pytest.raises(ValueError, match="positive int"):
        shape_dna(torus_spectrum, 0)
    with pytest.raises(ValueError, match="normalization: unknown"):
        shape_dna(torus_spectrum, 5, normalization="max")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="equal length"):
        shape_dna_distance(np.zeros(3), np.zeros(4))


def test_distance_is_a_metric():
    rng = np.random.default_rng(0)
    x = np.sort(rng.random((6, 8)), axis=1)
    d = shape_dna_distances(x)
    assert np.all(np.diag(d) == 0) and np.allclose(d, d.T)
    assert d[0, 1] == pytest.approx(shape_dna_distance(x[0], x[1]))
    assert np.all(d[:, :, None] <= d[:, None, :] + d.T[None, :, :] + 1e-12)  # triangle


def test_retrieval_scores_toy():
    d = np.array([[0, 1, 5, 5], [1, 0, 5, 5], [5, 5, 0, 1], [5, 5, 1, 0]], dtype=float)
    s = retrieval_scores(d, ["a", "a", "b", "b"])
    assert (s.nearest_neighbor, s.first_tier, s.second_tier) == (1.0, 1.0, 1.0)
    s = retrieval_scores(d, ["a", "b", "a", "b"])
    assert s.nearest_neighbor == 0.0
