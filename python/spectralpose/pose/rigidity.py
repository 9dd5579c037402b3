"""Rigid / articulated classification and part segmentation on the reference pose (Section 5).

Two articulation signals, both per reference vertex and computed through the registration-free
correspondence:

* ``curvature_range`` — the paper's: range over the poses of the (smoothed) mean curvature at the
  matched vertex;
* ``rigidity_residual`` — spectralpose's: for every vertex, the RMS residual of the best rigid
  motion (Kabsch) taking its geodesic-ish neighbourhood (k nearest surface neighbours) on the
  reference to the matched points on each pose, divided by the neighbourhood radius; the maximum
  over poses. Rigid parts move rigidly, so their residual is ~0; bending regions do not.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..mesh.gate import Mesh

__all__ = ["otsu_threshold", "rigid_fit_residuals", "segment_parts"]


def otsu_threshold(
    values: np.ndarray, *, weights: np.ndarray | None = None, bins: int = 256
) -> float:
    """Two-class split of a distribution maximizing the between-class variance (Otsu 1979).

    Computed on ``log1p(values / median)`` so heavy right tails do not dominate; ``weights``
    (e.g. vertex areas) make it a split of the surface rather than of the vertex count.
    """
    x = np.asarray(values, dtype=np.float64)
    w = np.ones_like(x) if weights is None else np.asarray(weights, dtype=np.float64)
    med = float(np.median(x[x > 0])) if np.any(x > 0) else 1.0
    t = np.log1p(np.maximum(x, 0.0) / med)
    hist, edges = np.histogram(t, bins=bins, weights=w)
    p = hist / hist.sum()
    centers = 0.5 * (edges[1:] + edges[:-1])
    w0 = np.cumsum(p)
    m0 = np.cumsum(p * centers)
    mt = m0[-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        between = (mt * w0 - m0) ** 2 / (w0 * (1.0 - w0))
    between[~np.isfinite(between)] = -1.0
    cut = edges[int(np.argmax(between)) + 1]
    return float(np.expm1(cut) * med)


def _neighbourhoods(mesh: Mesh, size: int) -> np.ndarray:
    """(n, size) indices of each vertex's nearest vertices on the same surface patch.

    Euclidean nearest neighbours, kept only if their normals agree (> 0) so neighbourhoods do not
    jump across thin gaps (legs touching); rejected slots repeat the vertex itself.
    """
    from ..mesh.geometry import vertex_normals

    tree = cKDTree(mesh.vertices)
    _, idx = tree.query(mesh.vertices, k=min(size, mesh.n_vertices))
    normals = vertex_normals(mesh)
    ok = np.einsum("ij,ikj->ik", normals, normals[idx]) > 0.0
    return np.where(ok, idx, idx[:, :1])


def rigid_fit_residuals(reference: Mesh, poses: list[np.ndarray], *, size: int = 24) -> np.ndarray:
    """Per-vertex non-rigidity: max over poses of the relative Kabsch residual of a neighbourhood.

    Parameters
    ----------
    reference : Mesh
    poses : list of (n_ref, 3) float64 ndarray
        Positions of the matched point on each other pose (``pose.vertices[match]``), already
        scaled to the reference's size.
    size : int
        Neighbourhood size (nearest vertices).

    Returns
    -------
    (P, n_ref) float64 ndarray, RMS residual / RMS neighbourhood radius (0 = perfectly rigid)
    for each pose.
    """
    nbr = _neighbourhoods(reference, size)
    x = reference.vertices[nbr]  # (n, s, 3)
    xc = x - x.mean(axis=1, keepdims=True)
    x2 = np.sum(xc**2, axis=(1, 2))
    radius = np.sqrt(x2 / nbr.shape[1]) + 1e-300  # RMS distance to the centroid
    out = np.zeros((len(poses), reference.n_vertices))
    for p, y_all in enumerate(poses):
        y = y_all[nbr]
        yc = y - y.mean(axis=1, keepdims=True)
        h = np.einsum("nsi,nsj->nij", xc, yc)
        # orthogonal Procrustes over O(3): reflections allowed, since an intrinsically
        # symmetric model may be matched to its mirror image (a consistent, valid map). The
        # best rotation-or-reflection R maximises tr(R hᵀ) = Σ σ(h), so the residual
        # ‖yc − xc R‖² = ‖xc‖² + ‖yc‖² − 2 Σ σ(h) needs the singular values only.
        sigma = np.linalg.svd(h, compute_uv=False).sum(axis=1)
        sq = np.maximum(x2 + np.sum(yc**2, axis=(1, 2)) - 2.0 * sigma, 0.0)
        out[p] = np.sqrt(sq / nbr.shape[1]) / radius
    return out


def _vertex_graph(mesh: Mesh, mask: np.ndarray) -> sp.csr_matrix:
    f = mesh.faces
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    keep = mask[e[:, 0]] & mask[e[:, 1]]
    e = e[keep]
    n = mesh.n_vertices
    return sp.coo_matrix((np.ones(e.shape[0]), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()


def segment_parts(
    mesh: Mesh, articulated: np.ndarray, mass: np.ndarray, *, min_part_fraction: float = 0.01
) -> tuple[np.ndarray, np.ndarray]:
    """Connected rigid regions of the reference mesh, articulated bands between them.

    Rigid islands smaller than ``min_part_fraction`` of the area become articulated; articulated
    islands smaller than that inside one rigid part become rigid.

    Returns
    -------
    parts : (n,) int64 ndarray
        ``0 .. P-1`` for rigid parts ordered by decreasing area, ``-1`` on articulated vertices.
    articulated : (n,) bool ndarray
        The cleaned articulated mask.
    """
    art = np.asarray(articulated, dtype=bool).copy()
    total = float(mass.sum())
    # small articulated islands become rigid
    n_a, lab_a = connected_components(_vertex_graph(mesh, art), directed=False)
    area_a = np.bincount(lab_a, weights=mass * art, minlength=n_a)
    small = (area_a < min_part_fraction * total) & (area_a > 0)
    art[art & small[lab_a]] = False
    # small rigid islands become articulated
    n_r, lab_r = connected_components(_vertex_graph(mesh, ~art), directed=False)
    area_r = np.bincount(lab_r, weights=mass * ~art, minlength=n_r)
    tiny = area_r < min_part_fraction * total
    art[~art & tiny[lab_r]] = True
    n_r, lab_r = connected_components(_vertex_graph(mesh, ~art), directed=False)
    area_r = np.bincount(lab_r, weights=mass * ~art, minlength=n_r)
    real = np.flatnonzero(area_r > 0)
    order = real[np.lexsort((real, -area_r[real]))]
    remap = np.full(n_r, -1, dtype=np.int64)
    remap[order] = np.arange(order.size)
    parts = np.where(art, -1, remap[lab_r])
    return parts.astype(np.int64), art
