"""An explicit, documented repair for meshes the gate refuses as non-manifold (several faces on
one edge, bow-tie vertices, faces turned against their neighbours), as some shipped models
have them (the Sumner camel: 26 non-manifold edges, 15 bow-tie vertices)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.sparse as sps
from scipy.sparse.csgraph import connected_components

from ..errors import InvalidMeshError
from .gate import Mesh

__all__ = ["MAX_REPAIR_ROUNDS", "load_manifold_mesh", "manifold_faces"]

#: Rounds of dropping faces (dropping faces can make new bow-ties next to them).
MAX_REPAIR_ROUNDS = 10


def _bad_faces(faces: np.ndarray, n: int) -> np.ndarray:
    """(m,) bool: faces on an edge of more than two faces, on a directed edge another face
    also has (opposite orientation), or at a vertex whose faces form several fans (a bow-tie;
    the faces across a non-manifold edge count as separate fans, so the faces around such an
    edge's ends go in the same round: a conservative cut)."""
    m = faces.shape[0]
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    und = np.sort(directed, axis=1)
    _, e_inv, e_cnt = np.unique(und, axis=0, return_inverse=True, return_counts=True)
    _, d_inv, d_cnt = np.unique(directed, axis=0, return_inverse=True, return_counts=True)
    e_inv, d_inv = e_inv.ravel(), d_inv.ravel()
    bad = ((e_cnt[e_inv] > 2) | (d_cnt[d_inv] > 1)).reshape(3, m).any(axis=0)
    # fans: corners (face, vertex) linked across each two-face edge at both of its vertices
    face_of = np.tile(np.arange(m), 3)
    two = np.flatnonzero(e_cnt[e_inv] == 2)
    order = two[np.argsort(e_inv[two], kind="stable")]
    a, b = order[0::2], order[1::2]  # the two half-edges of each interior edge

    def corner_id(f: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Corner ``3 * face + slot`` of vertex ``v`` in face ``f``."""
        return 3 * f + np.argmax(faces[f] == v[:, None], axis=1)

    rows, cols = [], []
    for end in (0, 1):
        v = und[a, end]
        rows.append(corner_id(face_of[a], v))
        cols.append(corner_id(face_of[b], v))
    r, c = np.concatenate(rows), np.concatenate(cols)
    g = sps.coo_matrix((np.ones(r.size), (r, c)), shape=(3 * m, 3 * m))
    _, label = connected_components(g, directed=False)
    vertex = faces.reshape(-1)
    pairs = np.unique(np.stack([vertex, label]), axis=1)
    fans = np.bincount(pairs[0], minlength=n)
    bow = fans > 1
    return bad | bow[faces].any(axis=1)


def manifold_faces(
    vertices: np.ndarray, faces: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The faces the gate and the skeleton kernels accept, the others dropped.

    Faces on a non-manifold edge, on a directed edge another face repeats (an orientation
    flip) or at a bow-tie vertex are dropped, in rounds (at most :data:`MAX_REPAIR_ROUNDS`);
    vertices no face uses any more are dropped last.

    Parameters
    ----------
    vertices : (n, 3) float64 ndarray
    faces : (m, 3) int64 ndarray

    Returns
    -------
    vertices : (n', 3) float64 ndarray
        The vertices still used, in their original order.
    faces : (m', 3) int64 ndarray
        The faces kept, renumbered.
    kept : (n',) int64 ndarray
        The original index of every vertex kept (for data given per original vertex, such as
        markers).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    for _ in range(MAX_REPAIR_ROUNDS):
        bad = _bad_faces(f, v.shape[0])
        if not bad.any():
            break
        f = f[~bad]
    if f.shape[0] == 0:
        raise InvalidMeshError("faces: no face is left after dropping the non-manifold ones")
    used = np.unique(f)
    remap = np.full(v.shape[0], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    return v[used], remap[f], used.astype(np.int64)


def load_manifold_mesh(path: str | Path, *, name: str | None = None) -> tuple[Mesh, np.ndarray]:
    """:func:`~spectralpose.mesh.io.load_mesh` of a file with non-manifold parts, repaired by
    :func:`manifold_faces` (the gate's quality warnings still apply).

    Returns
    -------
    mesh : Mesh
    kept : (n',) int64 ndarray
        The file's index of every vertex of ``mesh``.
    """
    from .io import _PARSERS, _extension, _fan_triangulate

    p = Path(path)
    ext = _extension(p, str(p))
    data = p.read_bytes()
    polygons = _PARSERS[ext](str(p), data)
    faces = _fan_triangulate(polygons.corners, polygons.counts)
    v, f, kept = manifold_faces(polygons.vertices, faces)
    return Mesh.from_arrays(v, f, name=p.stem if name is None else name), kept
