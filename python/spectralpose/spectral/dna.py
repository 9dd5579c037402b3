"""Shape-DNA: normalized Laplace–Beltrami eigenvalues as a shape descriptor (Table 1).

Two normalizations:

* ``"lambda1"`` — the paper's Table 1 form ``λ_i / λ_1`` (``λ_0 = 0``, ``λ_1 = 1``); invariant to
  scale, but measured here to retrieve pose families worst (NN 0.89 with 10 values, NOTES.md);
* ``"area"`` — Reuter et al.'s ``λ_i · area`` (scale invariant, since ``λ`` scales as
  ``1/s²`` and the area as ``s²``); with the index weighting of :func:`shape_dna_distance` it is
  the form to use for retrieval.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .spectrum import Spectrum

__all__ = [
    "RetrievalScores",
    "retrieval_scores",
    "shape_dna",
    "shape_dna_distance",
    "shape_dna_distances",
]

Normalization = Literal["lambda1", "area"]
Weighting = Literal["index", "none"]


def shape_dna(
    spectrum: Spectrum, n: int = 10, *, normalization: Normalization = "lambda1"
) -> np.ndarray:
    """The first ``n`` normalized eigenvalues ``λ_0 … λ_{n-1}``.

    Parameters
    ----------
    spectrum : Spectrum
        With at least ``n`` eigenvalues (and at least 2 for ``"lambda1"``).
    n : int
        Number of values, counting ``λ_0``.
    normalization : {"lambda1", "area"}

    Returns
    -------
    (n,) float64 ndarray
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n: expected a positive int (got {n!r})")
    if n > spectrum.k:
        raise ValueError(
            f"n: asks for {n} eigenvalues but the spectrum has {spectrum.k}; "
            f"compute laplace_spectrum(mesh, k={n}) or more"
        )
    lam = np.asarray(spectrum.eigenvalues[:n], dtype=np.float64).copy()
    lam[: spectrum.n_zero] = 0.0  # exact zeros: one per component
    if normalization == "lambda1":
        if spectrum.k < 2:
            raise ValueError("spectrum: needs at least 2 eigenvalues for the lambda1 normalization")
        if spectrum.n_zero > 1:
            raise ValueError(
                f"spectrum: {spectrum.n_zero} zero eigenvalues (several components) make λ_1 = 0;"
                " use the largest component or normalization='area'"
            )
        return lam / float(spectrum.eigenvalues[1])
    if normalization == "area":
        return lam * spectrum.area
    raise ValueError(f"normalization: unknown {normalization!r}; use 'lambda1' or 'area'")


def _weights(n: int, weighting: Weighting) -> np.ndarray:
    if weighting == "index":
        w = np.ones(n)
        w[1:] = 1.0 / np.arange(1, n)
        return w
    if weighting == "none":
        return np.ones(n)
    raise ValueError(f"weighting: unknown {weighting!r}; use 'index' or 'none'")


def shape_dna_distance(a: np.ndarray, b: np.ndarray, *, weighting: Weighting = "index") -> float:
    """Euclidean distance between two Shape-DNA vectors of equal length.

    ``weighting="index"`` divides entry ``i ≥ 1`` by ``i`` (Reuter's reweighting: eigenvalues grow
    linearly with their index on surfaces, so unweighted distances are dominated by the tail).
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(
            f"a, b: expected two 1-D vectors of equal length (got {a.shape} and {b.shape}); "
            "compute both with the same n"
        )
    w = _weights(a.shape[0], weighting)
    return float(np.linalg.norm((a - b) * w))


def shape_dna_distances(dnas: np.ndarray, *, weighting: Weighting = "index") -> np.ndarray:
    """Pairwise distance matrix, (p, p) float64, for stacked Shape-DNA rows (p, n)."""
    d = np.asarray(dnas, dtype=np.float64)
    if d.ndim != 2:
        raise ValueError(f"dnas: expected a (p, n) array (got shape {d.shape})")
    x = d * _weights(d.shape[1], weighting)
    diff = x[:, None, :] - x[None, :, :]
    return np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))


@dataclass(frozen=True)
class RetrievalScores:
    """Leave-one-out retrieval over a labelled set.

    Attributes
    ----------
    nearest_neighbor : float
        Fraction of items whose nearest other item has the same label.
    first_tier, second_tier : float
        Mean recall of the same-label items within the ``c - 1`` (``2(c - 1)``) nearest others,
        ``c`` being the size of the item's class (Princeton Shape Benchmark convention).
    n_items : int
    """

    nearest_neighbor: float
    first_tier: float
    second_tier: float
    n_items: int


def retrieval_scores(distances: np.ndarray, labels: Sequence[object]) -> RetrievalScores:
    """Nearest-neighbour, first- and second-tier scores of a (p, p) distance matrix."""
    d = np.asarray(distances, dtype=np.float64)
    lab = np.asarray([str(x) for x in labels])
    p = lab.shape[0]
    if d.shape != (p, p):
        raise ValueError(f"distances: expected shape ({p}, {p}) for {p} labels (got {d.shape})")
    if p < 2:
        raise ValueError("labels: retrieval needs at least two items")
    nn_hits, ft, st = 0, [], []
    for i in range(p):
        others = np.delete(np.arange(p), i)
        order = others[np.lexsort((others, d[i, others]))]  # ties: lower index first
        same = lab[order] == lab[i]
        nn_hits += bool(same[0])
        c = int(same.sum())
        if c:
            ft.append(same[:c].sum() / c)
            st.append(same[: 2 * c].sum() / c)
    return RetrievalScores(
        nearest_neighbor=nn_hits / p,
        first_tier=float(np.mean(ft)) if ft else 0.0,
        second_tier=float(np.mean(st)) if st else 0.0,
        n_items=p,
    )
