"""Registration-free correspondence between poses (paper Sections 3–4, refined).

The paper matches vertices by nearest neighbours in the absolute spectral embedding (Eq. 10).
Measured on Sumner's horse that alone matches ~16% of the vertices within 0.05·√area (NOTES.md), so
spectralpose refines it:

1. **Eigenfunction alignment** (Section 3's sign flips and switches): candidate sign patterns of
   the first few eigenfunctions, each scored by how well the two embeddings overlap; then an
   assignment over ``|⟨φ_i^ref, φ_j^p ∘ π⟩_M|`` reorders and re-signs eigenfunctions within a
   window of nearby eigenvalues.
2. **Spectral upsampling** (ZoomOut, Melzi et al. 2019): alternate between the functional map
   ``C = Φ_refᵀ M_ref Φ_p[π]`` and the point map ``π(i) = argmin_y ‖Φ_p[y] Cᵀ − Φ_ref[i]‖`` while
   the number of eigenfunctions grows, on a farthest-point sample of the surface, then one
   full-resolution pass.

Intrinsic symmetries (left/right) cannot be told apart intrinsically (Reuter): the map may come
out mirrored; that is expected.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from .embedding import spectral_embedding, unit_area_basis
from .spectrum import Spectrum

__all__ = [
    "Correspondence",
    "align_eigenfunctions",
    "farthest_point_sample",
    "nearest_neighbors",
    "spectral_correspondence",
]


#: Up to this dimension a k-d tree beats brute force (measured: 5–16 dims, 2k–8k points).
KDTREE_MAX_DIM = 16


def nearest_neighbors(queries: np.ndarray, points: np.ndarray, *, chunk: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """Exact Euclidean nearest neighbour of every query row among ``points`` rows.

    Brute force with BLAS in chunks (k-d trees degrade to it in the 10–100 dimensions used here).

    Returns
    -------
    index : (q,) int64 ndarray
    distance : (q,) float64 ndarray
    """
    q = np.ascontiguousarray(queries, dtype=np.float64)
    p = np.ascontiguousarray(points, dtype=np.float64)
    if q.shape[1] <= KDTREE_MAX_DIM:
        dist, idx = cKDTree(p).query(q)
        return idx.astype(np.int64), dist
    p2 = np.einsum("ij,ij->i", p, p)
    pt = np.ascontiguousarray(p.T)
    idx = np.empty(q.shape[0], dtype=np.int64)
    dist = np.empty(q.shape[0])
    for s in range(0, q.shape[0], chunk):
        block = q[s : s + chunk]
        d2 = p2[None, :] - 2.0 * (block @ pt)
        j = np.argmin(d2, axis=1)
        idx[s : s + chunk] = j
        best = d2[np.arange(j.size), j] + np.einsum("ij,ij->i", block, block)
        dist[s : s + chunk] = np.sqrt(np.maximum(best, 0.0))
    return idx, dist


def farthest_point_sample(points: np.ndarray, n: int, *, start: int = 0) -> np.ndarray:
    """Indices of ``n`` points chosen greedily farthest from the chosen ones (deterministic)."""
    pts = np.asarray(points, dtype=np.float64)
    n = min(int(n), pts.shape[0])
    chosen = np.empty(n, dtype=np.int64)
    chosen[0] = start
    d = np.linalg.norm(pts - pts[start], axis=1)
    for i in range(1, n):
        chosen[i] = int(np.argmax(d))
        d = np.minimum(d, np.linalg.norm(pts - pts[chosen[i]], axis=1))
    return chosen


@dataclass(frozen=True)
class Correspondence:
    """A point map from a reference pose to another pose.

    Attributes
    ----------
    match : (n_ref,) int64 ndarray
        ``match[i]`` is the vertex of the other pose matched to reference vertex ``i``.
    functional_map : (k, k) float64 ndarray
        ``C`` with ``Φ_ref C ≈ Φ_p ∘ match`` in the unit-area bases.
    signs : (d,) float64 ndarray
        Sign pattern of the first ``d`` non-constant eigenfunctions chosen at initialization.
    residual : float
        Mean embedding distance of the final point map (unit-area basis; lower is better).
    """

    match: np.ndarray
    functional_map: np.ndarray
    signs: np.ndarray
    residual: float


def align_eigenfunctions(
    reference: Spectrum, pose: Spectrum, match: np.ndarray, d: int, *, window: int = 3
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reorder and re-sign the pose's eigenfunctions to agree with the reference's.

    Solves an assignment over ``|⟨φ_i^ref, φ_j^p ∘ match⟩_M|`` for the first ``d`` non-constant
    eigenfunctions, allowing ``j`` only within ``window`` indices of ``i`` (switches happen between
    neighbouring eigenvalues).

    Returns
    -------
    order : (d,) int64 — pose eigenfunction (non-constant index) assigned to each reference one
    signs : (d,) float64 — ±1
    overlap : (d,) float64 — ``|⟨φ_i^ref, φ_order[i]^p ∘ match⟩_M|`` (1 for a perfect match)
    """
    lo_r, lo_p = reference.n_zero, pose.n_zero
    a = unit_area_basis(reference)[:, lo_r : lo_r + d]
    b = unit_area_basis(pose)[match][:, lo_p : lo_p + d]
    w = reference.mass / reference.area
    c = a.T @ (w[:, None] * b)
    cost = -np.abs(c)
    i, j = np.indices(c.shape)
    cost[np.abs(i - j) > window] = 1e6
    rows, cols = linear_sum_assignment(cost)
    order = cols[np.argsort(rows)]
    signs = np.sign(c[np.arange(d), order])
    signs[signs == 0] = 1.0
    return order.astype(np.int64), signs, np.abs(c[np.arange(d), order])


def _zoomout(
    phi_r: np.ndarray, phi_p: np.ndarray, w_r: np.ndarray, match: np.ndarray, ks: list[int]
) -> tuple[np.ndarray, np.ndarray, float]:
    c = np.eye(ks[0])
    res = np.inf
    for k in ks:
        a = phi_r[:, :k]
        c = a.T @ (w_r[:, None] * phi_p[match, :k])
        match, dist = nearest_neighbors(a, phi_p[:, :k] @ c.T)
        res = float(dist.mean())
    return match, c, res


def _sample(spectrum: Spectrum, n: int, seed: int) -> np.ndarray:
    """Sorted random vertex sample, probability proportional to the Voronoi area (deterministic)."""
    if n >= spectrum.n_vertices:
        return np.arange(spectrum.n_vertices)
    rng = np.random.default_rng(seed)
    p = spectrum.mass / spectrum.area
    return np.sort(rng.choice(spectrum.n_vertices, size=n, replace=False, p=p))


def spectral_correspondence(
    reference: Spectrum,
    pose: Spectrum,
    *,
    d_init: int = 4,
    k_final: int = 60,
    n_samples: int = 5000,
    n_probe: int = 1000,
    step: int = 4,
    full_iterations: int = 3,
) -> Correspondence:
    """Point map from the reference pose to another pose without registration.

    Parameters
    ----------
    reference, pose : Spectrum
        With at least ``k_final`` eigenpairs each (one component each).
    d_init : int
        Non-constant eigenfunctions whose ``2**d_init`` sign patterns are tried.
    k_final : int
        Eigenfunctions of the final functional map.
    n_samples, n_probe : int
        Area-weighted vertex samples for the refinement and for the sign search; the last
        ``full_iterations`` passes run at full resolution. Measured on Sumner's horse: 2000
        refinement samples leave 74–89% of vertices within 0.05·√area, 5000 give 97%.
    step : int
        Growth of the basis per refinement iteration.

    Returns
    -------
    Correspondence
    """
    k_final = min(k_final, reference.k, pose.k)
    k0 = d_init + 1
    if k_final < k0:
        raise ValueError(f"k_final: must be at least d_init + 1 = {k0} (got {k_final})")
    phi_r = unit_area_basis(reference)[:, :k_final]
    phi_p = unit_area_basis(pose)[:, :k_final]

    def weights(idx: np.ndarray) -> np.ndarray:
        w = reference.mass[idx]
        return w / w.sum()

    # 1. sign patterns of the first d_init eigenfunctions, scored after a short refinement
    r1, p1 = _sample(reference, n_probe, 1), _sample(pose, n_probe, 2)
    ks_probe = list(range(k0, min(k0 + 3 * step, k_final) + 1, step))
    best: tuple[float, np.ndarray] | None = None
    for bits in itertools.product((1.0, -1.0), repeat=d_init):
        signs = np.array((1.0, *bits))  # the constant function keeps its sign
        init, _ = nearest_neighbors(phi_r[r1, :k0], phi_p[p1, :k0] * signs)
        _, _, res = _zoomout(phi_r[r1], phi_p[p1], weights(r1), init, ks_probe)
        if best is None or res < best[0]:
            best = (res, signs)
    assert best is not None
    signs = best[1]
    # 2. spectral upsampling on a larger sample
    r2, p2 = _sample(reference, n_samples, 3), _sample(pose, n_samples, 4)
    init, _ = nearest_neighbors(phi_r[r2, :k0], phi_p[p2, :k0] * signs)
    ks = list(range(k0, k_final + 1, step))
    if ks[-1] != k_final:
        ks.append(k_final)
    _, c, _ = _zoomout(phi_r[r2], phi_p[p2], weights(r2), init, ks)
    # 3. full resolution
    w_full = reference.mass / reference.area
    full, dist = nearest_neighbors(phi_r, phi_p @ c.T)
    for _ in range(full_iterations):
        c = phi_r.T @ (w_full[:, None] * phi_p[full])
        full, dist = nearest_neighbors(phi_r, phi_p @ c.T)
    return Correspondence(full, c, signs[1:], float(dist.mean()))
