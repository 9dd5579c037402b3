"""Skin weights: learnt from the poses (SSDR-like on a fixed skeleton) or diffused from the
bones on one pose (bone heat).

``"poses"``: for every vertex, the weights on a few candidate joints (its own bone's, the
parent's and the children's: never another limb's) that best reproduce its matched positions
in all poses under the poses' fitted joint transforms — a least-squares problem with
``w >= 0``, ``sum w = 1`` and at most ``max_influences`` non-zeros, solved exactly by
enumerating the candidate subsets (KKT system per subset, batched over the vertices).

``"heat"``: Baran & Popović's bone heat on our cotangent Laplacian: ``(L + M H) w_j =
M H p_j`` with ``H_ii = 1 / d_i^2`` (``d_i``: distance to the vertex's own bone) and ``p_j``
the indicator of bone ``j``'s vertices; then the ``max_influences`` largest, renormalized.
"""

from __future__ import annotations

import itertools

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

__all__ = ["candidate_joints", "heat_weights", "solve_weights"]

#: Tikhonov pull of every vertex's weights towards its own bone, as a distance (fraction of
#: the bounding-box diagonal) squared per pose: only breaks ties (a vertex whose candidate
#: bones moved alike in every pose), far below the fitting error.
RIDGE = 1e-3

#: Weights below this are dropped (and the row renormalized).
MIN_WEIGHT = 1e-4


def candidate_joints(
    parents: np.ndarray, label: np.ndarray, vertices: np.ndarray, faces: np.ndarray
) -> np.ndarray:
    """(n, 3) int64: each vertex's own joint, its parent, and the one child of its own joint
    whose vertices are geodesically nearest (along the mesh's edges); -1 pads (the root's
    parent, a leaf's child). Only the nearest child: at a branch point (hips, shoulders) a
    vertex of the parent bone must not blend with the limb on the other side."""
    from scipy.sparse.csgraph import dijkstra

    n = label.shape[0]
    nj = parents.shape[0]
    out = np.full((n, 3), -1, dtype=np.int64)
    out[:, 0] = label
    out[:, 1] = parents[label]
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    length = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    graph = sps.csr_matrix((length, (e[:, 0], e[:, 1])), shape=(n, n))
    graph = graph.maximum(graph.T)
    dist = np.full((n, nj), np.inf)
    has_children = np.zeros(nj, dtype=bool)
    has_children[parents[parents >= 0]] = True
    for j in range(nj):
        if parents[j] >= 0 and has_children[parents[j]] and np.any(label == j):
            dist[:, j] = dijkstra(graph, indices=np.flatnonzero(label == j), min_only=True)
    is_child = parents[None, :] == label[:, None]  # (n, J)
    dist = np.where(is_child, dist, np.inf)
    best = np.argmin(dist, axis=1)
    has = np.isfinite(dist[np.arange(n), best])
    out[has, 2] = best[has]
    return out


def solve_weights(
    rest: np.ndarray,
    targets: np.ndarray,
    rotations: np.ndarray,
    translations: np.ndarray,
    candidates: np.ndarray,
    robust: np.ndarray,
    *,
    max_influences: int,
    diagonal: float,
) -> sps.csr_matrix:
    """Per-vertex non-negative, sum-to-one weights on the candidate joints.

    Parameters
    ----------
    rest : (n, 3) float64
    targets : (P, n, 3) float64
        Each vertex's position in every pose.
    rotations, translations : (P, J, 3, 3), (P, J, 3) float64
        Every joint's skinning transform in every pose.
    candidates : (n, C) int64
        Candidate joints per vertex (-1 pads); column 0 is the vertex's own.
    robust : (P, n) float64
        Per-pose confidence of each vertex's target (down-weights wrong matches).
    max_influences : int
    diagonal : float

    Returns
    -------
    (n, J) float64 csr_matrix
    """
    n, width = candidates.shape
    nj = rotations.shape[1]
    valid = candidates >= 0
    cand = np.where(valid, candidates, 0)
    # e[p, i, c] = position of vertex i under candidate c in pose p, minus the target
    e = np.einsum("picab,ib->pica", rotations[:, cand], rest) + translations[:, cand]
    e -= targets[:, :, None, :]
    d = np.einsum("pica,pida,pi->icd", e, e, robust)  # (n, C, C)
    mu = (RIDGE * diagonal) ** 2 * robust.sum(axis=0)  # (n,)
    best_obj = np.full(n, np.inf)
    best_w = np.zeros((n, width))
    for size in range(1, min(max_influences, width) + 1):
        for subset in itertools.combinations(range(width), size):
            s = np.array(subset, dtype=np.int64)
            own = subset.index(0) if 0 in subset else -1
            ok = valid[:, s].all(axis=1)
            if not ok.any():
                continue
            idx = np.flatnonzero(ok)
            dd = d[np.ix_(idx, s, s)] + mu[idx, None, None] * np.eye(size)
            kkt = np.zeros((idx.size, size + 1, size + 1))
            kkt[:, :size, :size] = 2 * dd
            kkt[:, :size, size] = 1
            kkt[:, size, :size] = 1
            rhs = np.zeros((idx.size, size + 1))
            rhs[:, size] = 1
            if own >= 0:
                rhs[:, own] = 2 * mu[idx]
            sol = np.linalg.solve(kkt, rhs[..., None])[..., 0]
            w = sol[:, :size]
            feasible = np.all(w >= -1e-12, axis=1)
            pull = np.zeros((idx.size, size))
            if own >= 0:
                pull[:, own] = 1
            dss = d[np.ix_(idx, s, s)]
            quad = np.sum(w[:, :, None] * dss * w[:, None, :], axis=(1, 2))
            obj = quad + mu[idx] * np.sum((w - pull) ** 2, axis=1)
            if own < 0:
                obj += mu[idx]
            better = feasible & (obj < best_obj[idx])
            rows = idx[better]
            best_obj[rows] = obj[better]
            best_w[rows] = 0
            best_w[np.ix_(rows, s)] = np.maximum(w[better], 0)
    return _csr(best_w, cand, valid, nj)


def _csr(w: np.ndarray, cand: np.ndarray, valid: np.ndarray, nj: int) -> sps.csr_matrix:
    w = np.where(valid & (w >= MIN_WEIGHT), w, 0.0)
    w /= w.sum(axis=1, keepdims=True)
    n = w.shape[0]
    rows = np.repeat(np.arange(n), w.shape[1])
    keep = w.ravel() > 0
    m = sps.csr_matrix(
        (w.ravel()[keep], (rows[keep], cand.ravel()[keep])), shape=(n, nj), dtype=np.float64
    )
    m.sum_duplicates()
    m.sort_indices()
    return m


def one_hot(label: np.ndarray, nj: int) -> sps.csr_matrix:
    n = label.shape[0]
    return sps.csr_matrix((np.ones(n), (np.arange(n), label)), shape=(n, nj))


def _segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(np.sum((x - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-300), 0, 1)
    return np.linalg.norm(x - (a + t[:, None] * ab), axis=1)


def heat_weights(
    vertices: np.ndarray,
    faces: np.ndarray,
    heads: np.ndarray,
    tails: np.ndarray,
    label: np.ndarray,
    *,
    max_influences: int,
    parents: np.ndarray | None = None,
) -> sps.csr_matrix:
    """Bone-heat weights (module docstring), (n, J) float64 csr_matrix.

    With ``parents`` (the joints' hierarchy), a vertex takes heat only from its
    :func:`candidate_joints` (its own joint, the parent, the nearest child), as the weights
    learnt from the poses: heat diffuses across a gap between touching limbs, a skin weight
    must not (measured on the procedural quadrupeds: 3.6-6.6% of the limb vertices took more
    than 1% of their weight from another limb without this, benchmarks/RESULTS.md, "Rig")."""
    from .. import _igl

    n = vertices.shape[0]
    nj = heads.shape[0]
    stiff = _igl.cotangent_stiffness(vertices, faces)
    mass = _igl.voronoi_mass(vertices, faces)
    dist = _segment_distance(vertices, heads[label], tails[label])
    floor = 1e-3 * float(np.linalg.norm(np.ptp(vertices, axis=0)))
    h = 1.0 / np.maximum(dist, floor) ** 2
    a = (stiff + sps.diags(mass * h)).tocsc()
    solve = spla.factorized(a)
    rhs = np.zeros((n, nj))
    rhs[np.arange(n), label] = mass * h
    w = np.stack([solve(rhs[:, j]) for j in range(nj)], axis=1)
    w = np.maximum(w, 0)
    if parents is not None:
        cand = candidate_joints(parents, label, vertices, faces)
        ok = cand >= 0
        c = np.where(ok, cand, label[:, None])
        wc = np.where(ok, np.take_along_axis(w, c, axis=1), 0.0)
        wc[wc.sum(axis=1) <= 0, 0] = 1.0  # no heat reached it: its own joint's
        k = min(max_influences, c.shape[1])
        order = np.argsort(-wc, axis=1)[:, :k]
        wt = np.take_along_axis(wc, order, axis=1)
        top = np.take_along_axis(c, order, axis=1)
        return _csr(wt / wt.sum(axis=1, keepdims=True), top, wt > 0, nj)
    k = min(max_influences, nj)
    top = np.argsort(-w, axis=1)[:, :k]
    wt = np.take_along_axis(w, top, axis=1)
    # the vertex's own bone always stays among its influences
    own = (top == label[:, None]).any(axis=1)
    top[~own, -1] = label[~own]
    wt[~own, -1] = w[~own, label[~own]]
    wt = np.maximum(wt, 0)
    wt[wt.sum(axis=1) == 0, 0] = 1
    return _csr(wt / wt.sum(axis=1, keepdims=True), top, np.ones_like(top, dtype=bool), nj)
