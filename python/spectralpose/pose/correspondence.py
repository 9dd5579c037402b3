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
   the number of eigenfunctions grows, on an area-weighted vertex sample of the surface, then
   a few full-resolution passes.

Intrinsic symmetries (left/right) cannot be told apart intrinsically (Reuter): the map may come
out mirrored; that is expected.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from ..mesh.gate import Mesh
from ..spectral.embedding import unit_area_basis
from ..spectral.spectrum import Spectrum

__all__ = [
    "Correspondence",
    "GeodesicLandmarks",
    "align_eigenfunctions",
    "descriptor_correspondence",
    "descriptor_error",
    "descriptor_functional_map",
    "geodesic_landmarks",
    "intrinsic_symmetry",
    "map_confidence",
    "map_distortion",
    "map_orientation",
    "mirror_symmetry",
    "near_symmetries",
    "nearest_neighbors",
    "refine_correspondence",
    "spectral_correspondence",
    "two_level_nearest",
    "wave_kernel_signature",
]


#: Up to this dimension a k-d tree (exact) is used; above, a float32 GEMM. Measured on horse
#: spectral embeddings (1,000–8,431 points): the GEMM is already as fast at 5 dimensions and 5–20×
#: faster at 9–60 dimensions, where the k-d tree degrades toward brute force.
KDTREE_MAX_DIM = 4

#: Query rows per GEMM block: the (chunk, n_points) float32 block stays near the L2 cache.
NN_CHUNK = 128


def nearest_neighbors(
    queries: np.ndarray, points: np.ndarray, *, chunk: int = NN_CHUNK
) -> tuple[np.ndarray, np.ndarray]:
    """Euclidean nearest neighbour of every query row among ``points`` rows.

    A k-d tree up to :data:`KDTREE_MAX_DIM` dimensions (exact); above, brute force as a float32
    GEMM: ``argmax_j (q·p_j − ½‖p_j‖²)``, the bias folded into the product by one extra column so
    that each (chunk, n_points) block is written once and read once by the argmax. Measured on
    8,431 horse vertices in 60 dimensions: 0.09 s, against 0.2 s for the distance-matrix form
    and 3 s for a k-d tree. Float32 near-ties (relative distance differences below ~1e-4) may
    pick either point, which a point map allows.

    Returns
    -------
    index : (q,) int64 ndarray
    distance : (q,) float64 ndarray
    """
    q = np.asarray(queries, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    d = q.shape[1]
    if d <= KDTREE_MAX_DIM:
        dist, idx = cKDTree(p).query(q)
        return idx.astype(np.int64), dist
    pa = np.empty((d + 1, p.shape[0]), dtype=np.float32)
    pa[:d] = p.T
    pa[d] = -0.5 * np.einsum("ij,ij->j", pa[:d], pa[:d])
    qa = np.empty((q.shape[0], d + 1), dtype=np.float32)
    qa[:, :d] = q
    qa[:, d] = 1.0
    idx = np.empty(q.shape[0], dtype=np.int64)
    for s in range(0, q.shape[0], chunk):
        idx[s : s + chunk] = np.argmax(qa[s : s + chunk] @ pa, axis=1)
    dist = np.linalg.norm(q - p[idx], axis=1)
    return idx, dist


#: Candidates per coarse hit (and per guess) of :func:`two_level_nearest`: a pose vertex's
#: this-many nearest pose vertices (3-D, itself first). Measured on one map each of TOSCA
#: victoria (0 → 2, 45k vertices) and cat (0 → 2, 28k), against the exact search: matched
#: within 0.05·√area 0.861 → 0.865, 0.605 → 0.604 at 32 (16 and 64 the same within 0.001),
#: the map's time 13.7 → 5.2 s and 7.8 → 3.8 s (64: 8.6 s, 5.9 s).
LOCAL_CANDIDATES = 32

#: The full-resolution passes search in two levels (:func:`two_level_nearest`) on a pose of
#: at least this many times the refinement samples' vertices, where it at least halves their
#: cost; below, exactly. (Measured on the Sumner cat, 7.2k vertices: two levels moved its
#: maps by at most 0.001 matched, but its leave-one-pose-out rig error from 1.42% to 1.57%
#: of the diagonal; the exact search costs little more there.)
TWO_LEVEL_FROM = 2

#: Query rows per block of :func:`two_level_nearest`'s candidate search.
LOCAL_CHUNK = 2048


def two_level_nearest(
    queries: np.ndarray,
    points: np.ndarray,
    coarse: np.ndarray,
    local: np.ndarray,
    guess: np.ndarray | None = None,
) -> np.ndarray:
    """Nearest neighbour of every query row among ``points`` rows, searched in two levels.

    First among the ``coarse`` rows only (a vertex sample: :func:`nearest_neighbors`), then
    among the ``local`` candidates (``local[v]``: the vertices near vertex ``v``, itself
    first) of the coarse hit and of ``guess`` (a previous match per query, optional). When
    ``coarse`` holds every row the coarse hit is returned (the exact search); otherwise it
    misses a nearer point only when that lies farther (in 3-D) from both the nearest sample
    and the guess than the local neighbourhood reaches. The cost is
    ``O(q·(|coarse| + 2·K)·d)`` instead of ``O(q·n·d)`` (see :data:`LOCAL_CANDIDATES` for the
    measured accuracy and time). Returns the (q,) int64 indices.
    """
    hit = coarse[nearest_neighbors(queries, points[coarse])[0]]
    if len(coarse) == len(points):
        return hit  # the coarse level was the exact search
    cand = local[hit] if guess is None else np.concatenate([local[hit], local[guess]], axis=1)
    q32 = np.asarray(queries, dtype=np.float32)
    p32 = np.asarray(points, dtype=np.float32)
    half_norm = 0.5 * np.einsum("ij,ij->i", p32, p32)
    idx = np.empty(len(q32), dtype=np.int64)
    for s in range(0, len(q32), LOCAL_CHUNK):
        c = cand[s : s + LOCAL_CHUNK]
        # argmin ‖p − q‖² = argmin ½‖p‖² − p·q
        score = half_norm[c] - np.einsum("qkd,qd->qk", p32[c], q32[s : s + LOCAL_CHUNK])
        idx[s : s + LOCAL_CHUNK] = c[np.arange(len(c)), np.argmin(score, axis=1)]
    return idx


def _local_candidates(points: np.ndarray, k: int = LOCAL_CANDIDATES) -> np.ndarray:
    """Each point's ``k`` nearest points (3-D k-d tree, itself first): (n, min(k, n)) int64."""
    k = min(int(k), len(points))
    _, nb = cKDTree(points).query(points, k=k)
    return np.asarray(nb, dtype=np.int64).reshape(len(points), k)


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
    distortion : float
        :func:`map_distortion` of the map (NaN when the meshes were not given).
    confidence : float
        :func:`map_confidence` of the map (NaN unless computed, as the pose analysis does).
    descriptor_error : float
        :func:`descriptor_error` of the map (NaN unless computed, as the pose analysis does).
    """

    match: np.ndarray
    functional_map: np.ndarray
    signs: np.ndarray
    residual: float
    distortion: float = float("nan")
    confidence: float = float("nan")
    descriptor_error: float = float("nan")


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
    a: np.ndarray,
    b: np.ndarray,
    w: np.ndarray,
    match: np.ndarray,
    ks: list[int],
    *,
    least_squares: bool = False,
) -> tuple[np.ndarray, np.ndarray, float]:
    """ZoomOut: alternate functional map and point map while the basis grows through ``ks``.

    ``a`` and ``b`` are the reference's and the pose's bases on their samples, ``w`` the
    reference samples' weights (summing to 1), ``match`` the current sample map. The functional
    map is the projection ``C = aᵀ W b[match]``, or with ``least_squares`` the weighted
    least-squares fit ``(aᵀ W a)⁻¹ aᵀ W b[match]``, which corrects for a sample on which the
    basis is no longer orthonormal. Returns the sample map, the functional map it was computed
    with and its mean embedding distance.
    (Weighting the point-map distances by ``1/√λ`` as in Eq. (8) was measured worse.)
    """
    c = np.eye(ks[0])
    res = np.inf
    for k in ks:
        ak = a[:, :k]
        wa = w[:, None] * ak
        c = wa.T @ b[match, :k]
        if least_squares:
            c = np.linalg.solve(ak.T @ wa, c)
        match, dist = nearest_neighbors(ak, b[:, :k] @ c.T)
        res = float(dist.mean())
    return match, c, res


def _candidate_orders(reference: Spectrum, pose: Spectrum, d: int, rtol: float) -> list[np.ndarray]:
    """Orderings of the pose's first ``d`` non-constant eigenfunctions to try against the
    reference's: the identity and every swap of neighbours whose eigenvalues (in either pose)
    lie within ``rtol`` of each other — where eigenvector switches happen (Section 3)."""
    lr = reference.eigenvalues[reference.n_zero : reference.n_zero + d + 1]
    lp = pose.eigenvalues[pose.n_zero : pose.n_zero + d + 1]
    close = [
        i
        for i in range(d - 1)
        if abs(lr[i + 1] - lr[i]) < rtol * lr[i + 1] or abs(lp[i + 1] - lp[i]) < rtol * lp[i + 1]
    ]
    orders = [np.arange(d)]
    for i in close:
        o = np.arange(d)
        o[[i, i + 1]] = o[[i + 1, i]]
        orders.append(o)
    return orders


def _sample(spectrum: Spectrum, n: int, seed: int) -> np.ndarray:
    """Sorted random vertex sample, probability proportional to the Voronoi area (deterministic)."""
    if n >= spectrum.n_vertices:
        return np.arange(spectrum.n_vertices)
    rng = np.random.default_rng(seed)
    p = spectrum.mass / spectrum.area
    return np.sort(rng.choice(spectrum.n_vertices, size=n, replace=False, p=p))


def map_distortion(reference_mesh: Mesh, pose_mesh: Mesh, match: np.ndarray) -> float:
    """Mean relative edge-length distortion of a point map (0 for an isometry).

    ``mean |ℓ'_ij − ℓ_ij| / mean ℓ_ij`` over the reference edges, with ``ℓ'`` the length between
    the matched points scaled to the reference's size. Tears and folds of a wrong map raise it;
    a mirror-symmetric map does not. Measured on Sumner horse and CraGL cheburashka poses, the
    refinement with the lowest distortion was the most accurate one in every case.
    """
    f = reference_mesh.faces
    a = f.reshape(-1)
    b = np.roll(f, -1, axis=1).reshape(-1)
    keep = a < b  # each interior edge once (boundary edges may be kept once or dropped)
    a, b = a[keep], b[keep]
    length = np.linalg.norm(reference_mesh.vertices[a] - reference_mesh.vertices[b], axis=1)
    scale = np.sqrt(pose_mesh.area / reference_mesh.area)
    y = pose_mesh.vertices
    mapped = np.linalg.norm(y[match[a]] - y[match[b]], axis=1) / scale
    return float(np.mean(np.abs(mapped - length)) / np.mean(length))


def map_orientation(reference_mesh: Mesh, pose_mesh: Mesh, match: np.ndarray) -> float:
    """+1 for an orientation-preserving point map, −1 for a mirror image (area-weighted mean).

    For each reference face, the sign of the matched triangle's normal against the pose's
    vertex normal at the first matched corner; collapsed matched triangles count zero.
    Intrinsic symmetries (left/right) map a surface onto itself *reversing* orientation, so
    this tells a mirrored map from a direct one without any registration.
    """
    from ..mesh.geometry import vertex_normals

    f = reference_mesh.faces
    y = pose_mesh.vertices[match[f]]  # (m, 3, 3)
    n = np.cross(y[:, 1] - y[:, 0], y[:, 2] - y[:, 0])
    ref_normals = vertex_normals(pose_mesh)[match[f[:, 0]]]
    s = np.sign(np.einsum("ij,ij->i", n, ref_normals))
    w = reference_mesh.face_areas
    return float(np.sum(s * w) / np.sum(w))


#: Landmarks (farthest-point samples, geodesic on the edge graph) of :func:`geodesic_landmarks`.
LANDMARKS = 24

#: A landmark's geodesic distance to a vertex counts as preserved by a map when it changes by
#: less than ``max(CONSISTENT_ABS · √area, CONSISTENT_REL · distance)``: the accuracy radius of
#: the correspondence figures, or 15% of the distance (Sumner's cat poses stretch parts of the
#: surface by about 10%, and edge-graph paths of two triangulations differ by several percent).
CONSISTENT_ABS = 0.05
CONSISTENT_REL = 0.15

#: A vertex must also keep its distances to most of its this-many nearest landmarks: far
#: landmarks do not see a part twisted about its own axis (measured: TOSCA cat pose 2, its head
#: 0.14·√area off on 27% of the surface while the far-landmark vote kept it).
NEAR_LANDMARKS = 4

#: |:func:`map_orientation`| of a correct map (direct or mirrored) measured 0.53–0.69 (10th to
#: 90th percentile over 101 maps of 6 families within 0.05·√area on ≥ 80% of the vertices), of
#: a wrong one 0.16–0.58: a partly mirrored or scrambled map mixes both orientations. Below
#: this value the confidence is scaled down in proportion.
ORIENTED = 0.5


@dataclass(frozen=True)
class GeodesicLandmarks:
    """Farthest-point landmarks of a reference mesh and their geodesic distance fields.

    Attributes
    ----------
    sources : (s,) int64 ndarray
        Landmark vertices.
    distances : (s, n) float64 ndarray
        Edge-graph geodesic distance from each landmark to every vertex, divided by √area.
    nearest : (min(s, NEAR_LANDMARKS), n) int64 ndarray
        The landmarks nearest to each vertex (rows of ``distances``), nearest first.
    weights : (n,) float64 ndarray
        Each vertex's weight in :func:`map_confidence`, summing to 1: ``1/n`` each, as the
        accuracy figures it estimates count vertices.
    """

    sources: np.ndarray
    distances: np.ndarray
    nearest: np.ndarray
    weights: np.ndarray


def _edge_graph(mesh: Mesh, scale: float = 1.0) -> csr_matrix:
    """Sparse (upper-triangular) edge graph of a mesh weighted by ``scale`` × edge length."""
    f = mesh.faces
    n = mesh.n_vertices
    a = f.reshape(-1)
    b = np.roll(f, -1, axis=1).reshape(-1)
    key = np.unique(np.minimum(a, b) * n + np.maximum(a, b))
    lo, hi = np.divmod(key, n)
    w = np.linalg.norm(mesh.vertices[lo] - mesh.vertices[hi], axis=1) * scale
    return csr_matrix((w, (lo, hi)), shape=(n, n))


def geodesic_landmarks(mesh: Mesh, n: int = LANDMARKS) -> GeodesicLandmarks:
    """``n`` farthest-point landmarks of ``mesh`` (edge-graph geodesics, deterministic: the first
    is the vertex farthest from vertex 0) and their distance fields, for :func:`map_confidence`."""
    if n < 1:
        raise ValueError(f"n: at least one landmark is needed (got {n}); pass n >= 1")
    g = _edge_graph(mesh)
    d0 = dijkstra(g, directed=False, indices=[0])[0]
    sources = [int(np.argmax(np.where(np.isfinite(d0), d0, -1.0)))]
    rows: list[np.ndarray] = []
    nearest = np.full(mesh.n_vertices, np.inf)
    while True:
        d = dijkstra(g, directed=False, indices=[sources[-1]])[0]
        rows.append(d)
        nearest = np.minimum(nearest, d)
        if len(rows) == n:
            break
        sources.append(int(np.argmax(np.where(np.isfinite(nearest), nearest, -1.0))))
    distances = np.array(rows) / np.sqrt(mesh.area)
    nearest = np.argsort(distances, axis=0)[: min(NEAR_LANDMARKS, n)]
    # map_confidence counts each reference vertex once, as the accuracy figures it
    # estimates do (the fraction of the vertices matched within 0.05·√area). It counted area
    # before (a third of each vertex's faces'); on a mesh denser where it is hard to match the
    # two differ: TOSCA cat pose 3's sign-search map has 0.837 of its vertices but 0.903 of its
    # area matched (its wrong part, a hind foot, is meshed 1.7× denser than the cat's mean), and
    # scored 0.962. Measured over the sign-search and descriptor maps of TOSCA cat, centaur and
    # horse (30 maps): mean absolute difference from the fraction matched 0.062 (area) → 0.049
    # (vertices), correlation 0.54 → 0.57; centaur pose 2's two maps (0.864 and 0.987 matched)
    # scored 0.985 / 0.999 by area, 0.910 / 0.999 by vertices.
    weights = np.full(mesh.n_vertices, 1.0 / mesh.n_vertices)
    return GeodesicLandmarks(np.array(sources, dtype=np.int64), distances, nearest, weights)


def map_confidence(
    reference_mesh: Mesh,
    pose_mesh: Mesh,
    match: np.ndarray,
    landmarks: GeodesicLandmarks | None = None,
) -> float:
    """How far a point map can be trusted, from 0 (wrong) to 1, without any ground truth.

    The fraction of reference vertices whose geodesic distances to most of the
    reference's landmarks (:func:`geodesic_landmarks`), and to most of their
    :data:`NEAR_LANDMARKS` nearest ones, the map preserves (within
    ``max(CONSISTENT_ABS·√area, CONSISTENT_REL·distance)``, measured in the pose from the
    matched landmarks), scaled down by ``|orientation| / ORIENTED`` when the map's orientation
    (:func:`map_orientation`) is mixed. Isometries score 1 whether direct or mirrored, so a
    left/right mirror image (which the accuracy figures accept) is not penalized; a map that
    tears, folds or scrambles a part, or mirrors only a part, loses the vertices involved.
    It estimates the fraction of vertices matched within 0.05·√area: measured over 171 maps of
    11 families (``benchmarks/calibrate_confidence.py``: the pipeline's, with a limb's worth of
    matches scrambled, of a weakened pipeline) the correlation is 0.77 and the mean absolute
    difference 0.10; see :data:`~spectralpose.analysis.MAP_CONFIDENCE_FLAG`. It is blind to a
    map that is near-isometric but wrong, e.g. a figure nearly the same front and back matched
    front to back (right but on the feet and face, 0.90–0.95 here while 0.26 of the vertices
    lie within 0.05·√area); the pose analysis lowers such a map's confidence when the
    reference's near-symmetries (:func:`near_symmetries`) give an equally confident rival.
    """
    lm = landmarks if landmarks is not None else geodesic_landmarks(reference_mesh)
    scale = np.sqrt(reference_mesh.area / pose_mesh.area)
    g = _edge_graph(pose_mesh, scale / np.sqrt(reference_mesh.area))
    dp = dijkstra(g, directed=False, indices=match[lm.sources])[:, match]
    tol = np.maximum(CONSISTENT_ABS, CONSISTENT_REL * lm.distances)
    ok = np.abs(dp - lm.distances) < tol
    kept = ok.mean(axis=0) > 0.5
    kept &= np.take_along_axis(ok, lm.nearest, axis=0).mean(axis=0) > 0.5
    consistent = float(lm.weights @ kept)
    oriented = min(1.0, abs(map_orientation(reference_mesh, pose_mesh, match)) / ORIENTED)
    return consistent * oriented


def mirror_symmetry(mesh: Mesh, *, rtol: float = 0.02) -> np.ndarray | None:
    """Self-map of a mesh reflected in its best principal plane, or None if it is not symmetric.

    Works on one mesh in its own frame (no registration between poses): the three planes
    through the centroid normal to the principal axes are tried, and the best is kept when the
    mean distance from reflected vertices to the nearest vertex is below ``rtol · √area``.

    Returns
    -------
    (n,) int64 ndarray or None
    """
    v = mesh.vertices - mesh.vertices.mean(axis=0)
    _, _, vt = np.linalg.svd(v, full_matrices=False)
    tree = cKDTree(v)
    best: tuple[float, np.ndarray] | None = None
    for axis in range(3):
        reflected = v - 2.0 * np.outer(v @ vt[axis], vt[axis])
        d, idx = tree.query(reflected)
        if best is None or d.mean() < best[0]:
            best = (float(d.mean()), idx.astype(np.int64))
    assert best is not None
    return best[1] if best[0] < rtol * np.sqrt(mesh.area) else None


#: A self-map counts as the surface's intrinsic (left/right) symmetry when it reverses the
#: orientation and its :func:`map_confidence` is at least this. Measured on the 10 Sumner cat and
#: 6 TOSCA centaur poses, each taken as the reference: the correct candidates scored 0.92–1.0
#: (but one, 0.98, matched on 0.81), the wrong ones (a principal plane of a pose that is not
#: mirror-symmetric in space, matched on 0.35–0.74) 0.17–0.90.
SYMMETRY_CONFIDENCE = 0.9


def intrinsic_symmetry(
    spectrum: Spectrum, mesh: Mesh, landmarks: GeodesicLandmarks | None = None
) -> np.ndarray | None:
    """The orientation-reversing self-map of a (left/right) symmetric surface, or None.

    Two candidates: the reflection in a principal plane (:func:`mirror_symmetry`: exact for a
    pose modelled symmetric in space) and :func:`spectral_correspondence` of the surface to
    itself without the identity (intrinsic: the pose need not be symmetric in space). Each must
    reverse the orientation and reach :data:`SYMMETRY_CONFIDENCE` in :func:`map_confidence` (an
    isometry scores 1); the more confident is returned (the plane on a tie within 0.01, and
    without computing the self-map when it scores 0.99 or more).
    Measured with each Sumner cat pose as the reference: the principal plane alone was taken
    for 7 of 10 poses and wrong (0.35–0.74 of the vertices within 0.05·√area of their true
    mirror) for 5 of them; the confidence rejects those, and the spectral self-map gives 0.81–0.99.
    Returns the (n,) int64 map or None.
    """
    return _scored_symmetry(spectrum, mesh, landmarks)[0]


def _scored_symmetry(
    spectrum: Spectrum,
    mesh: Mesh,
    landmarks: GeodesicLandmarks | None = None,
    self_map: np.ndarray | None = None,
) -> tuple[np.ndarray | None, float]:
    """:func:`intrinsic_symmetry` and its :func:`map_confidence` (NaN with no symmetry).
    ``self_map``: the spectral candidate when it is already known (the first of
    :func:`_near_symmetries`' self-maps is the same map), so it is not computed again."""
    lm = landmarks if landmarks is not None else geodesic_landmarks(mesh)
    best: tuple[float, np.ndarray] | None = None
    plane = mirror_symmetry(mesh)
    if plane is not None and map_orientation(mesh, mesh, plane) < 0:
        conf = map_confidence(mesh, mesh, plane, lm)
        if conf >= 0.99:  # a pose symmetric in space: the self-map cannot do better
            return plane, conf
        if conf >= SYMMETRY_CONFIDENCE:
            best = (conf + 0.01, plane)  # the plane wins a tie within 0.01
    spectral = self_map
    if spectral is None:
        spectral = spectral_correspondence(
            spectrum, spectrum, reference_mesh=mesh, pose_mesh=mesh, exclude_identity=True
        ).match
    if map_orientation(mesh, mesh, spectral) < 0:
        conf = map_confidence(mesh, mesh, spectral, lm)
        if conf >= SYMMETRY_CONFIDENCE and (best is None or conf > best[0]):
            best = (conf, spectral)
    return (None, float("nan")) if best is None else (best[1], min(best[0], 1.0))


#: Refinement schedules tried after the sign search, as (k_final, step). Measured: (60, 4) is
#: best on Sumner's (near-isometric) horse poses, (40, 2) on CraGL's skinned (stretching)
#: cheburashka poses, where high frequencies do not transfer (and on one horse pose of ten);
#: the distortion of the sample maps picks.
DEFAULT_SCHEDULES = ((60, 4), (40, 2))

#: Neighbours per reference sample (3-D, within the reference mesh) of the sample graph on which
#: :func:`spectral_correspondence` compares its schedules' sample maps by edge-length distortion.
SAMPLE_GRAPH_NEIGHBORS = 6


def _sample_graph_distortion(
    reference_mesh: Mesh, pose_mesh: Mesh, r: np.ndarray, p: np.ndarray
) -> Callable[[np.ndarray], float]:
    """:func:`map_distortion` of a map from reference samples ``r`` to pose samples ``p``, over a
    graph joining each reference sample to its nearest ones (3-D, within the reference)."""
    x = reference_mesh.vertices[r]
    nbr = min(SAMPLE_GRAPH_NEIGHBORS, len(r) - 1)
    _, nb = cKDTree(x).query(x, k=nbr + 1)
    ea, eb = np.repeat(np.arange(len(r)), nbr), nb[:, 1:].reshape(-1)
    length = np.linalg.norm(x[ea] - x[eb], axis=1)
    y = pose_mesh.vertices[p] * np.sqrt(reference_mesh.area / pose_mesh.area)

    def distortion(match: np.ndarray) -> float:
        mapped = np.linalg.norm(y[match[ea]] - y[match[eb]], axis=1)
        return float(np.mean(np.abs(mapped - length)) / np.mean(length))

    return distortion


#: Schedules step by at most their ``step`` up to this basis size, by at least 4 above it.
#: Measured with the (40, 2) schedule on Sumner horse and cat and CraGL cheburashka: steps of 4
#: above k = 21 matched as many vertices (within 0.001 at the default sample seeds; over 5 seeds
#: horse 0.968 instead of 0.972) for 30% less of its work; steps of 4 from the start lost
#: cheburashka (0.83 instead of 0.97 matched).
FINE_STEPS_UP_TO = 21

#: The refinement schedules are compared on every this-many-th refinement sample (a quarter
#: of the work each at 2), then only the winner runs on the whole sample. Measured against
#: comparing on the whole sample: the same schedule and figures on Sumner horse, cat and its
#: decimated poses, CraGL cube and cheburashka (the cylinder's AUC 0.893 → 0.885), and 3-8%
#: less time for the 11 horse poses.
COMPARE_EVERY = 2


def _schedule_ks(k0: int, k_final: int, step: int) -> list[int]:
    """Basis sizes after the first (``k0``): ``step`` apart up to :data:`FINE_STEPS_UP_TO`,
    at least 4 apart above, ending at ``k_final``."""
    ks, k = [], k0
    while k < k_final:
        k += step if k < FINE_STEPS_UP_TO else max(step, 4)
        ks.append(min(k, k_final))
    return ks


def spectral_correspondence(
    reference: Spectrum,
    pose: Spectrum,
    *,
    reference_mesh: Mesh | None = None,
    pose_mesh: Mesh | None = None,
    schedules: tuple[tuple[int, int], ...] = DEFAULT_SCHEDULES,
    d_init: int = 4,
    n_samples: int = 5000,
    n_probe: int = 1000,
    full_iterations: int = 2,
    switch_rtol: float = 0.1,
    exclude_identity: bool = False,
    starts: int = 1,
    landmarks: GeodesicLandmarks | None = None,
) -> Correspondence:
    """Point map from the reference pose to another pose without registration.

    Parameters
    ----------
    reference, pose : Spectrum
        One component each, with at least ``max(k_final)`` eigenpairs.
    reference_mesh, pose_mesh : Mesh, optional
        The meshes of the spectra. With them, every schedule is run on every
        :data:`COMPARE_EVERY`-th refinement sample, and the one whose sample map has the lowest
        edge-length distortion (:func:`map_distortion` over a neighbour graph of the samples)
        is run on the whole sample and taken to full resolution; without them, only the first
        schedule runs.
    schedules : tuple of (k_final, step)
        Refinement schedules: the basis grows by ``step`` eigenfunctions up to ``k_final``.
    d_init : int
        Non-constant eigenfunctions whose ``2**d_init`` sign patterns (and switches of
        neighbours whose eigenvalues lie within ``switch_rtol``) are tried.
    n_samples, n_probe : int
        Area-weighted vertex samples for the refinement and the sign search. Measured on
        Sumner's horse: 2000 refinement samples leave 74–89% of vertices within 0.05·√area,
        3000 give 95.5%, 5000 give 97.4%.
    full_iterations : int
        Full-resolution passes after the first one, on the chosen schedule only. Measured on
        the horse: 96.9% of vertices within 0.05·√area with 1, 97.4% with 2 or 3.
    exclude_identity : bool
        Skip the identity order with all signs positive: with ``pose`` = ``reference`` this
        finds the shape's intrinsic self-symmetry (see :func:`intrinsic_symmetry`).
    starts : int
        The ``starts`` best sign patterns of the search (by their short refinement's
        residual) are each refined to full resolution; with the meshes, the map of highest
        :func:`map_confidence` wins (the lowest distortion on a tie within
        :data:`START_TIE`). A near-symmetry other than left/right (a figure nearly the same
        front and back) gives two patterns of nearly equal residual whose maps differ.
        Measured with 5 starts on the random-pose quadruped stand-in
        (``benchmarks/_figure_sets.py``, 4 poses): 0.813 → 0.84 of the vertices matched, for
        5× the refinement's cost; the default (1) is the single best pattern.
    landmarks : GeodesicLandmarks, optional
        The reference's (:func:`geodesic_landmarks`), for ``starts`` > 1.

    Returns
    -------
    Correspondence
    """
    candidates = _correspondence_candidates(
        reference, pose, reference_mesh, pose_mesh, schedules, d_init, n_samples, n_probe,
        full_iterations, switch_rtol, exclude_identity, starts,
    )  # fmt: skip
    if len(candidates) == 1 or reference_mesh is None or pose_mesh is None:
        return candidates[0]
    lm = landmarks if landmarks is not None else geodesic_landmarks(reference_mesh)
    scored = [
        replace(c, confidence=map_confidence(reference_mesh, pose_mesh, c.match, lm))
        for c in candidates
    ]
    top = max(c.confidence for c in scored)
    return min((c for c in scored if c.confidence >= top - START_TIE), key=lambda c: c.distortion)


#: Two starts' confidences closer than this are a tie, broken by the lower distortion.
START_TIE = 0.01


def _correspondence_candidates(
    reference: Spectrum,
    pose: Spectrum,
    reference_mesh: Mesh | None,
    pose_mesh: Mesh | None,
    schedules: tuple[tuple[int, int], ...],
    d_init: int,
    n_samples: int,
    n_probe: int,
    full_iterations: int,
    switch_rtol: float,
    exclude_identity: bool,
    starts: int,
) -> list[Correspondence]:
    """The refined maps of the ``starts`` best sign patterns, best residual first."""
    k_avail = min(reference.k, pose.k)
    schedules = tuple((min(int(k), k_avail), int(st)) for k, st in schedules)
    with_meshes = reference_mesh is not None and pose_mesh is not None
    if not with_meshes:
        schedules = schedules[:1]
    k0 = d_init + 1
    if not schedules or min(k for k, _ in schedules) < k0:
        raise ValueError(f"schedules: k_final must be at least d_init + 1 = {k0}")
    if min(st for _, st in schedules) < 1:
        raise ValueError("schedules: steps must be at least 1")
    k_max = max(k for k, _ in schedules)
    phi_r = unit_area_basis(reference, k_max)
    phi_p = unit_area_basis(pose, k_max)

    def weights(idx: np.ndarray) -> np.ndarray:
        w = reference.mass[idx]
        return w / w.sum()

    # 1. sign patterns (and switches) of the first d_init eigenfunctions, scored after a short
    #    refinement on a small sample. On 1000 samples the basis is far from orthonormal: fitted
    #    by least squares (not projected), the scores picked the right pattern on every
    #    cheburashka pose for 5 of 5 sample seeds (3 of 5 projected) and raised cat from 0.88 to
    #    0.91 (the projection still serves the refinement: on 5000 samples it was as good)
    r1, p1 = _sample(reference, n_probe, 1), _sample(pose, n_probe, 2)
    a1, b1, w1 = phi_r[r1], phi_p[p1], weights(r1)
    ks_probe = list(range(k0, min(k0 + 12, k_max) + 1, 4))
    scored: list[tuple[float, np.ndarray, np.ndarray]] = []
    for order in _candidate_orders(reference, pose, d_init, switch_rtol):
        cols = np.concatenate([[0], 1 + order])
        for bits in itertools.product((1.0, -1.0), repeat=d_init):
            signs = np.array((1.0, *bits))  # the constant function keeps its sign
            if exclude_identity and np.all(signs > 0) and np.array_equal(cols, np.arange(k0)):
                continue
            init, _ = nearest_neighbors(a1[:, :k0], b1[:, cols] * signs)
            _, _, res = _zoomout(a1, b1, w1, init, ks_probe, least_squares=True)
            scored.append((res, signs, cols))
    scored.sort(key=lambda t: t[0])
    candidates = [
        _refine(
            reference, pose, reference_mesh, pose_mesh, phi_r, phi_p, signs, cols,
            schedules, n_samples, full_iterations,
        )
        for _, signs, cols in scored[: max(1, starts)]
    ]  # fmt: skip
    return candidates


def _refine(
    reference: Spectrum,
    pose: Spectrum,
    reference_mesh: Mesh | None,
    pose_mesh: Mesh | None,
    phi_r: np.ndarray,
    phi_p: np.ndarray,
    signs: np.ndarray | None,
    cols: np.ndarray,
    schedules: tuple[tuple[int, int], ...],
    n_samples: int,
    full_iterations: int,
    start: np.ndarray | None = None,
    fmap: np.ndarray | None = None,
) -> Correspondence:
    """Steps 2 and 3 of :func:`spectral_correspondence` from one sign pattern, or with
    ``start`` (a full point map, reference → pose vertex) from that map instead: each sample's
    first match is the pose sample nearest (in 3-D) to the vertex ``start`` matches it to; or
    with ``fmap`` (a k0 × k0 functional map, pose → reference coefficients) the pose sample
    nearest in the embedding aligned by it."""
    k0 = cols.size
    if start is not None:
        tree_p = pose_mesh.vertices if pose_mesh is not None else phi_p[:, 1:4]

    def first(r: np.ndarray, p: np.ndarray) -> np.ndarray:
        if fmap is not None:
            return nearest_neighbors(phi_r[r][:, :k0], phi_p[p][:, :k0] @ fmap.T)[0]
        if start is None:
            return nearest_neighbors(phi_r[r][:, :k0], phi_p[p][:, cols] * signs)[0]
        return nearest_neighbors(tree_p[start[r]], tree_p[p])[0]

    def weights(idx: np.ndarray) -> np.ndarray:
        w = reference.mass[idx]
        return w / w.sum()

    # 2. spectral upsampling on a larger sample; the schedule whose sample map has the lowest
    #    distortion goes on (measured on Sumner horse and cat and CraGL cheburashka poses: the
    #    same choice as the full-resolution distortion in every case)
    r2, p2 = _sample(reference, n_samples, 3), _sample(pose, n_samples, 4)
    a2, b2, w2 = phi_r[r2], phi_p[p2], weights(r2)
    init = first(r2, p2)
    init, _, _ = _zoomout(a2, b2, w2, init, [k0])  # every schedule's first step
    k_final, step = schedules[0]
    if len(schedules) > 1:
        # compare the schedules on every other sample (a quarter of the work each); only the
        # winner runs on the whole sample
        assert reference_mesh is not None and pose_mesh is not None
        r3, p3 = r2[::COMPARE_EVERY], p2[::COMPARE_EVERY]
        a3, b3, w3 = phi_r[r3], phi_p[p3], weights(r3)
        init3 = first(r3, p3)
        init3, _, _ = _zoomout(a3, b3, w3, init3, [k0])
        sample_distortion = _sample_graph_distortion(reference_mesh, pose_mesh, r3, p3)
        lowest = np.inf
        for kf, st in schedules:
            ks = _schedule_ks(k0, kf, st)
            match = _zoomout(a3, b3, w3, init3, ks)[0] if ks else init3
            score = sample_distortion(match)
            if score < lowest:
                lowest, k_final, step = score, kf, st
    ks = _schedule_ks(k0, k_final, step)
    match = _zoomout(a2, b2, w2, init, ks)[0] if ks else init
    c = a2[:, :k_final].T @ (w2[:, None] * b2[match, :k_final])

    # 3. full resolution, the chosen schedule only: on a pose of TWO_LEVEL_FROM times the
    #    refinement samples or more, each pass searches the pose's samples, then the vertices
    #    near the sample found and near the previous pass's match (two_level_nearest);
    #    otherwise every vertex (exact)
    k_final = c.shape[0]
    a, b = phi_r[:, :k_final], phi_p[:, :k_final]
    w_full = reference.mass / reference.area
    if len(phi_p) >= TWO_LEVEL_FROM * len(p2):
        local = _local_candidates(pose_mesh.vertices if pose_mesh is not None else phi_p[:, 1:4])
        coarse = p2
    else:  # the exact search (coarse = every vertex)
        local, coarse = np.empty((0, 0), dtype=np.int64), np.arange(len(phi_p))
    bc = b @ c.T
    full = two_level_nearest(a, bc, coarse, local)
    for _ in range(full_iterations):
        c = a.T @ (w_full[:, None] * b[full])
        bc = b @ c.T
        full = two_level_nearest(a, bc, coarse, local, full)
    dist = np.linalg.norm(a - bc[full], axis=1)
    score = np.nan
    if reference_mesh is not None and pose_mesh is not None:
        score = map_distortion(reference_mesh, pose_mesh, full)
    sg = signs[1:] if signs is not None else np.ones(k0 - 1)
    return Correspondence(full, c, sg, float(dist.mean()), float(score))


def refine_correspondence(
    reference: Spectrum,
    pose: Spectrum,
    match: np.ndarray,
    *,
    reference_mesh: Mesh,
    pose_mesh: Mesh,
    schedules: tuple[tuple[int, int], ...] = DEFAULT_SCHEDULES,
    n_samples: int = 5000,
    full_iterations: int = 2,
    k_start: int = 5,
) -> Correspondence:
    """:func:`spectral_correspondence`'s refinement (ZoomOut) started from a given point map.

    The functional map is fitted to ``match`` on the first ``k_start`` eigenfunctions, then
    grown as in :func:`spectral_correspondence`. On 5 (the sign search's basis, the default)
    only the start's coarse layout is kept: measured on the procedural humanoid, pyFM's maps of
    the wave and the star (0.84, 0.88 matched) refined to 0.41 and 0.51; from 13, to 0.98 and
    0.97 (21: 0.98, 0.94; 33: 0.97, 0.99). The pose analysis uses 5: its near-symmetry stage
    wants rivals that may leave the start's basin (from 13, every rival of the humanoid's
    front-to-back maps stayed with its start and none was flagged). A map that is right
    in the large but wrong in the small (a part matched to its front/back mirror, the
    composition of a map with a near-symmetry of the reference) is pulled into the basin of
    the nearest map the spectra agree on. ``match`` : (n_ref,) int64, reference → pose vertex.
    """
    k_avail = min(reference.k, pose.k)
    schedules = tuple((min(int(k), k_avail), int(st)) for k, st in schedules)
    k_max = max(k for k, _ in schedules)
    m = np.asarray(match, dtype=np.int64)
    if m.shape != (reference.n_vertices,) or m.min() < 0 or m.max() >= pose.n_vertices:
        raise ValueError(
            f"match: expected {reference.n_vertices} pose vertex indices in "
            f"[0, {pose.n_vertices}) (got shape {m.shape}); pass a reference -> pose point map"
        )
    if not 2 <= int(k_start) <= k_max:
        raise ValueError(
            f"k_start: the start's functional map needs 2 to {k_max} eigenfunctions (got "
            f"{k_start}); pass a value in that range"
        )
    return _refine(
        reference, pose, reference_mesh, pose_mesh, unit_area_basis(reference, k_max),
        unit_area_basis(pose, k_max), None, np.arange(int(k_start)), schedules, n_samples,
        full_iterations, start=m,
    )  # fmt: skip


#: Eigenfunctions the full-resolution polish (:func:`polish_correspondence`) grows a map's
#: functional map to, in :data:`POLISH_STEPS` steps from the refinement's last basis size
#: (capped at the spectra's eigenpairs). The refinement's schedules end at 60 because on
#: its 5,000 samples higher eigenfunctions alias (measured there: TOSCA cat pose 1 0.905 →
#: 0.856 matched at 80); on every vertex they do not. Measured from the pose analysis' maps
#: (60 → 120): TOSCA cat poses 1–3 0.905 / 0.887 / 0.899 → 0.949 / 0.942 / 0.941 matched,
#: Sumner cat mean 0.960 → 0.972 (every pose up), Sumner horse 0.976 → 0.984, TOSCA horse
#: 0.969 → 0.984, centaur 0.982 → 0.990 (5 poses each); held at 60 for 10 steps instead, TOSCA
#: cat 0.903 / 0.899 / 0.926: the basis size does it, not the iterations.
POLISH_K = 120

#: Steps of :func:`polish_correspondence` (one point-map update each). Measured: 6 steps
#: gave the same figures within 0.001 (TOSCA cat, Sumner cat) for 1.3–1.5× the time; 3 lost
#: 0.003–0.006.
POLISH_STEPS = 4


def polish_correspondence(
    reference: Spectrum,
    pose: Spectrum,
    match: np.ndarray,
    *,
    pose_mesh: Mesh | None = None,
    k_start: int = DEFAULT_SCHEDULES[0][0],
    k: int = POLISH_K,
    steps: int = POLISH_STEPS,
    n_samples: int = 5000,
) -> np.ndarray:
    """ZoomOut on every vertex from a point map, the basis growing from ``k_start`` to ``k``.

    Each step fits the functional map to the current map on all reference vertices (the
    projection in the unit-area bases) and moves every vertex to its nearest pose vertex in
    the aligned embedding; the basis grows evenly over the ``steps``. On a pose of at least
    :data:`TWO_LEVEL_FROM` × ``n_samples`` vertices (with ``pose_mesh``) the search runs in two
    levels (:func:`two_level_nearest`, the previous map as the guess); otherwise exactly.
    ``k`` is capped at the spectra's eigenpairs; ``k <= k_start`` returns ``match`` as is.
    Returns the (n_ref,) int64 map.
    """
    m = np.asarray(match, dtype=np.int64)
    if m.shape != (reference.n_vertices,) or m.min() < 0 or m.max() >= pose.n_vertices:
        raise ValueError(
            f"match: expected {reference.n_vertices} pose vertex indices in "
            f"[0, {pose.n_vertices}) (got shape {m.shape}); pass a reference -> pose point map"
        )
    k = min(int(k), reference.k, pose.k)
    k0 = int(k_start)
    if k <= k0 or steps < 1:
        return m
    a = unit_area_basis(reference, k)
    b = unit_area_basis(pose, k)
    w = reference.mass / reference.area
    if pose_mesh is not None and pose.n_vertices >= TWO_LEVEL_FROM * n_samples:
        coarse = _sample(pose, n_samples, 4)
        local = _local_candidates(pose_mesh.vertices)
    else:
        coarse, local = np.arange(pose.n_vertices), np.empty((0, 0), dtype=np.int64)
    for step in range(1, int(steps) + 1):
        kk = round(k0 + (k - k0) * step / steps)
        ak, bk = a[:, :kk], b[:, :kk]
        c = ak.T @ (w[:, None] * bk[m])
        m = two_level_nearest(ak, bk @ c.T, coarse, local, m)
    return m


#: Self-maps of the reference tried by :func:`near_symmetries` (the best sign patterns of its
#: self-correspondence). Measured on the procedural humanoid (feet and nose forward, 4k
#: vertices): the left/right mirror, the front/back near-mirror and their composition came
#: first, second and third of 8 (at 2.9k vertices neither near-mirror was among the first 3).
NEAR_SYMMETRY_STARTS = 4

#: A self-map counts as a near-symmetry at this :func:`map_confidence` or more. Measured on the
#: procedural humanoid: its front/back near-mirrors (wrong only on the feet and nose, ~5% of
#: the area) scored 0.896, the other self-maps 0.65–0.85; a map composed with one of them is
#: as consistent as the map itself, so the confidence cannot tell them apart unless the map is
#: refined afterwards (:func:`refine_correspondence`).
NEAR_SYMMETRY_CONFIDENCE = 0.85


def near_symmetries(
    spectrum: Spectrum, mesh: Mesh, landmarks: GeodesicLandmarks | None = None
) -> list[np.ndarray]:
    """Near-isometric self-maps of a surface that has more than its left/right symmetry.

    The :data:`NEAR_SYMMETRY_STARTS` best starts of the surface's correspondence to itself
    without the identity; those of :func:`map_confidence` at least
    :data:`NEAR_SYMMETRY_CONFIDENCE` are returned, unless the only one is the most confident
    orientation-reversing self-map (the left/right symmetry: a map composed with it is only
    its mirror image, which the accuracy figures accept and the pose analysis handles by
    itself): then none. Self-maps that agree (:func:`maps_agree`) count once. A figure nearly
    the same front and back (a human body: only the feet and the face tell) has two more: its
    front/back near-mirror and the half turn about its vertical axis. Returns a list of (n,)
    int64 maps, the left/right symmetry first (empty when there is no other).
    """
    return _near_symmetries(spectrum, mesh, landmarks)[1]


def _near_symmetries(
    spectrum: Spectrum, mesh: Mesh, landmarks: GeodesicLandmarks | None = None
) -> tuple[np.ndarray | None, list[np.ndarray], np.ndarray]:
    """:func:`near_symmetries`, the left/right symmetry among them (None if none), and the
    first self-map (the best sign pattern's): the spectral candidate of
    :func:`intrinsic_symmetry`, the same map as ``spectral_correspondence(spectrum, spectrum,
    ..., exclude_identity=True)`` computes (``starts`` only adds the next patterns)."""
    lm = landmarks if landmarks is not None else geodesic_landmarks(mesh)
    candidates = _correspondence_candidates(
        spectrum, spectrum, mesh, mesh, DEFAULT_SCHEDULES, 4, 5000, 1000, 2, 0.1, True,
        NEAR_SYMMETRY_STARTS,
    )  # fmt: skip
    scored = []
    for c in candidates:
        conf = map_confidence(mesh, mesh, c.match, lm)
        if conf >= NEAR_SYMMETRY_CONFIDENCE:
            scored.append((conf, map_orientation(mesh, mesh, c.match) < 0, c.match))
    scored.sort(key=lambda t: -t[0])
    reversing = [t for t in scored if t[1]]
    lr = reversing[0][2] if reversing else None
    kept: list[np.ndarray] = [] if lr is None else [lr]
    identity = np.arange(mesh.n_vertices)
    for _, _, m in scored:  # several sign patterns may refine to one self-map, or to the identity
        if not any(maps_agree(mesh, m, k) for k in (*kept, identity)):
            kept.append(m)
    first = candidates[0].match
    if len(kept) <= 1 and lr is not None:
        return lr, [], first  # left/right only: a map composed with it is only its mirror image
    return lr, kept, first


def maps_agree(mesh: Mesh, a: np.ndarray, b: np.ndarray) -> bool:
    """Two point maps into ``mesh`` are one map when at least 0.8 of their images lie within
    0.05·√area of each other (the accuracy figures' radius and their "bad map" line)."""
    d = np.linalg.norm(mesh.vertices[a] - mesh.vertices[b], axis=1)
    return bool(np.mean(d < 0.05 * np.sqrt(mesh.area)) >= 0.8)


#: Functional-map size of :func:`descriptor_correspondence`: the documented default of the
#: descriptor pipelines (pyFM's 35 × 35; Ovsjanikov et al. 2012 use 20–100). Above it the
#: descriptors do not constrain the map (it is refined by ZoomOut from there).
DESCRIPTOR_K = 35

#: Wave-kernel energies of the descriptors (log-spaced over the spectrum), of which every
#: ``DESCRIPTOR_STEP``-th serves as a constraint: pyFM's default (100, every 5th: 20).
WKS_ENERGIES = 100
DESCRIPTOR_STEP = 5

#: Relative weights of the functional-map energy's terms: descriptor preservation 1, Laplacian
#: commutativity 1e-2, descriptor commutativity 1e-1 (the proportions of pyFM's documented
#: defaults), orientation preservation 1e-1 (as the descriptor commutativity: both are
#: commutativity with an operator built from one descriptor). Each term is first divided by
#: its own scale (the trace of its normal matrix per unknown), so the weights do not depend
#: on the mesh; they were not tuned (one setting, measured as is on every family).
FM_WEIGHTS = (1.0, 1e-2, 1e-1, 1e-1)


def wave_kernel_signature(spectrum: Spectrum, n_energies: int = WKS_ENERGIES) -> np.ndarray:
    """Wave kernel signature (Aubry et al. 2011) of every vertex, from the spectrum.

    ``WKS(x, e) = Σ_k φ_k(x)² g_e(λ_k) / Σ_k g_e(λ_k)`` with ``g_e(λ) = exp(−(e − log λ)² /
    2σ²)``, the energies ``e`` evenly spaced in ``[log λ_1, log λ_max]`` and ``σ`` seven times
    their spacing (the paper's choice), in the unit-area basis (scale-invariant). The constant
    eigenfunction is left out. Returns an (n, n_energies) array.
    """
    lo = spectrum.n_zero
    lam = np.maximum(spectrum.eigenvalues[lo:] * spectrum.area, 1e-12)
    phi = unit_area_basis(spectrum)[:, lo:]
    log_l = np.log(lam)
    e = np.linspace(log_l[0], log_l[-1], n_energies)
    sigma = 7.0 * (e[1] - e[0]) if n_energies > 1 else 1.0
    g = np.exp(-((e[None, :] - log_l[:, None]) ** 2) / (2 * sigma**2))  # (k, energies)
    return (phi**2 @ g) / g.sum(axis=0)


def descriptor_error(
    reference: Spectrum,
    pose: Spectrum,
    match: np.ndarray,
    signatures: tuple[np.ndarray, np.ndarray] | None = None,
) -> float:
    """How far a point map moves the vertices' wave-kernel signatures: the mean over the
    reference's vertices of ``‖WKS_ref(v) − WKS_pose(match[v])‖`` divided by the mean
    ``‖WKS_ref(v)‖`` (:func:`wave_kernel_signature`; 0 for an isometry matched exactly, lower
    is better). Intrinsic, so a mirror image scores as well as the direct map, but unlike
    :func:`map_confidence` (geodesic distances, which a part slid or a body turned front to
    back keeps) it sees the local shape each vertex lands on: a figure's feet and face, a
    paw landed on the wrong leg. It compares maps of one pair of poses; its scale means
    nothing across pairs. ``match`` : (n_ref,) int64, reference → pose vertex;
    ``signatures``: the two spectra's :func:`wave_kernel_signature`, when several maps of one
    pair are scored.
    """
    m = np.asarray(match)
    if m.shape != (reference.n_vertices,) or not np.issubdtype(m.dtype, np.integer):
        raise ValueError(
            f"match: expected {reference.n_vertices} integer pose vertex indices (got shape "
            f"{m.shape}, dtype {m.dtype}); pass a reference -> pose point map"
        )
    if m.size and (m.min() < 0 or m.max() >= pose.n_vertices):
        raise ValueError(
            f"match: indices must lie in [0, {pose.n_vertices}) (got {m.min()}..{m.max()}); "
            "pass a reference -> pose point map"
        )
    if signatures is None:
        signatures = (wave_kernel_signature(reference), wave_kernel_signature(pose))
    w_ref, w_pose = signatures
    err = np.linalg.norm(w_ref - w_pose[m], axis=1).mean()
    return float(err / np.linalg.norm(w_ref, axis=1).mean())


def _unit_gradients(mesh: Mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per face of ``mesh`` scaled to unit area: the three hat functions' gradients (m, 3, 3),
    the unit normals (m, 3) and the areas (m,)."""
    x = mesh.vertices / np.sqrt(mesh.area)
    f = mesh.faces
    p0, p1, p2 = x[f[:, 0]], x[f[:, 1]], x[f[:, 2]]
    n = np.cross(p1 - p0, p2 - p0)
    twice = np.linalg.norm(n, axis=1)
    twice = np.where(twice > 0, twice, np.inf)
    n = n / twice[:, None]
    edges = np.stack([p2 - p1, p0 - p2, p1 - p0], axis=1)  # opposite each corner
    grads = np.cross(n[:, None, :], edges) / twice[:, None, None]
    return grads, n, twice / 2


def _descriptor_operators(
    spectrum: Spectrum, mesh: Mesh, descr: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """In the first ``k`` unit-area eigenfunctions: the descriptors' coefficients (k, q), their
    multiplication operators (q, k, k) and orientation operators ``g ↦ ⟨n × ∇f, ∇g⟩`` (q, k, k)."""
    phi = unit_area_basis(spectrum, k)
    n, q = descr.shape
    w = spectrum.mass / spectrum.area
    wd = w[:, None] * descr
    coef = phi.T @ wd
    # M_f[i, j] = Σ_x φ_i φ_j w f: one GEMM over (x) of φ against φ_j·(w f)_q
    mult = (phi.T @ (phi[:, :, None] * wd[:, None, :]).reshape(n, k * q)).reshape(k, k, q)
    grads, normals, areas = _unit_gradients(mesh)
    f = mesh.faces
    gt = grads.transpose(0, 2, 1)  # (m, 3 dims, 3 corners)
    grad_phi = gt @ phi[f]  # (m, 3, k)
    rot = np.cross(normals[:, None, :], (gt @ descr[f]).transpose(0, 2, 1))  # (m, q, 3): n × ∇f
    mean_phi = phi[f].mean(axis=1) * areas[:, None]  # (m, k), area-weighted face means
    inner = (rot @ grad_phi).reshape(len(f), q * k)  # ⟨n × ∇f_q, ∇φ_j⟩ per face
    orient = (mean_phi.T @ inner).reshape(k, q, k)
    return coef, mult.transpose(2, 0, 1), orient.transpose(1, 0, 2)


def _commutator_normal(ops_p: np.ndarray, ops_r: np.ndarray) -> np.ndarray:
    """``Σ_f KᵀK`` of ``‖C B_f − A_f C‖²`` in ``vec(C)`` (column-major), ``B`` the pose's
    operators and ``A`` the reference's: ``K = Bᵀ ⊗ I − I ⊗ A``, so ``KᵀK = BBᵀ ⊗ I + I ⊗ AᵀA
    − B ⊗ A − (B ⊗ A)ᵀ``; the sums over ``f`` are taken before the Kronecker products."""
    q, k, _ = ops_p.shape
    eye = np.eye(k)
    h = np.kron(np.einsum("fij,fkj->ik", ops_p, ops_p), eye)
    h += np.kron(eye, np.einsum("fji,fjk->ik", ops_r, ops_r))
    # Σ_f (B_f ⊗ A_f)[i·k + a, j·k + b] = Σ_f B_f[i, j] A_f[a, b]
    cross = (ops_p.reshape(q, k * k).T @ ops_r.reshape(q, k * k)).reshape(k, k, k, k)
    cross = cross.transpose(0, 2, 1, 3).reshape(k * k, k * k)
    h -= cross + cross.T
    return h


def descriptor_functional_map(
    reference: Spectrum,
    pose: Spectrum,
    reference_mesh: Mesh,
    pose_mesh: Mesh,
    *,
    k: int = DESCRIPTOR_K,
    weights: tuple[float, float, float, float] = FM_WEIGHTS,
) -> np.ndarray:
    """Functional map ``C`` (k × k, pose → reference coefficients, unit-area bases) fitted to
    wave-kernel descriptors without any start map (Ovsjanikov et al. 2012; Nogneng &
    Ovsjanikov 2017; Ren et al. 2018).

    Minimizes ``w₀‖C A_p − A_r‖² + w₁‖C Λ_p − Λ_r C‖² + w₂ Σ_f ‖C M_f^p − M_f^r C‖² +
    w₃ Σ_f ‖C O_f^p − O_f^r C‖²``: descriptor preservation, commutativity with the Laplacian,
    with each descriptor's multiplication operator and with its orientation operator
    ``g ↦ ⟨n × ∇f, ∇g⟩`` (which a direct map commutes with and a mirror image anti-commutes
    with: without it, a left/right symmetric shape's energy is as low for the mirror image, and
    the minimizer blends the two). Each term is divided by its own scale on the reference (the
    weights are relative). A quadratic energy: one linear solve of size k².
    """
    if not 2 <= k <= min(reference.k, pose.k):
        raise ValueError(
            f"k: the functional map needs 2 to {min(reference.k, pose.k)} eigenpairs (the "
            f"spectra's; got {k}); pass a value in that range or compute more eigenpairs"
        )
    dr = wave_kernel_signature(reference)[:, ::DESCRIPTOR_STEP]
    dp = wave_kernel_signature(pose)[:, ::DESCRIPTOR_STEP]
    # each descriptor to unit norm on its surface (the kernels' magnitudes differ by energy)
    dr = dr / np.sqrt((reference.mass / reference.area) @ dr**2)
    dp = dp / np.sqrt((pose.mass / pose.area) @ dp**2)
    ar, mr, orr = _descriptor_operators(reference, reference_mesh, dr, k)
    ap, mp, orp = _descriptor_operators(pose, pose_mesh, dp, k)
    eye = np.eye(k)
    lam_r = reference.eigenvalues[:k] * reference.area
    lam_p = pose.eigenvalues[:k] * pose.area
    lap = ((lam_r[:, None] - lam_p[None, :]) ** 2).reshape(-1, order="F")  # vec of (i, j)
    w0, w1, w2, w3 = weights
    h_descr = np.kron(ap @ ap.T, eye)
    h_mult = _commutator_normal(mp, mr)
    h_orient = _commutator_normal(orp, orr)

    def unit(h: np.ndarray) -> float:
        return 1.0 / max(float(np.trace(h)), 1e-300) * k

    h = (
        w0 * unit(h_descr) * h_descr
        + w1 * k / max(float(lap.sum()), 1e-300) * np.diag(lap)
        + w2 * unit(h_mult) * h_mult
        + w3 * unit(h_orient) * h_orient
    )
    g = w0 * unit(h_descr) * (ar @ ap.T).reshape(-1, order="F")
    return np.linalg.solve(h + 1e-12 * np.trace(h) / k**2 * np.eye(k * k), g).reshape(
        (k, k), order="F"
    )


def descriptor_correspondence(
    reference: Spectrum,
    pose: Spectrum,
    *,
    reference_mesh: Mesh,
    pose_mesh: Mesh,
    schedules: tuple[tuple[int, int], ...] = DEFAULT_SCHEDULES,
    k: int = DESCRIPTOR_K,
    n_samples: int = 5000,
    full_iterations: int = 2,
) -> Correspondence:
    """A point map initialised by wave-kernel descriptors instead of the sign search.

    :func:`descriptor_functional_map` (``k`` × ``k``), its point map on the refinement's
    samples (each to the pose sample nearest in the embedding aligned by it), then
    :func:`spectral_correspondence`'s refinement (ZoomOut) from ``k``; a schedule ending
    below ``k`` ends at ``k``. It needs no sign pattern, so it holds
    where the sign search's assumption (the first eigenfunctions agree up to sign and
    neighbour swaps) fails; it is noisier where that assumption holds. ``k`` is capped at the
    spectra's eigenpairs.
    """
    k_avail = min(reference.k, pose.k)
    k = min(int(k), k_avail)  # spectra shorter than the functional map: all they have
    c = descriptor_functional_map(reference, pose, reference_mesh, pose_mesh, k=k)
    schedules = tuple((max(min(int(kf), k_avail), k), int(st)) for kf, st in schedules)
    k_max = max(kf for kf, _ in schedules)
    return _refine(
        reference, pose, reference_mesh, pose_mesh, unit_area_basis(reference, k_max),
        unit_area_basis(pose, k_max), None, np.arange(k), schedules, n_samples,
        full_iterations, fmap=c,
    )  # fmt: skip
