"""The only module that imports :mod:`igl` (libigl's Python bindings, 2.6.x).

Everything here expects arrays that already passed the :class:`~spectralpose.mesh.Mesh` gate:
libigl segfaults on out-of-range face indices, so never call these on unchecked input.
"""

from __future__ import annotations

import igl
import numpy as np
import scipy.sparse as sp

__all__ = ["cotangent_stiffness", "point_mesh_squared_distance", "voronoi_mass"]


def _prepare(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    return v, f


def cotangent_stiffness(vertices: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    """PSD cotangent stiffness ``L = -igl.cotmatrix(V, F)``: CSR float64, symmetric, L @ 1 = 0."""
    v, f = _prepare(vertices, faces)
    c = igl.cotmatrix(v, f)
    stiffness = sp.csr_matrix(-c, dtype=np.float64)
    stiffness.sum_duplicates()
    stiffness.sort_indices()
    return stiffness


def voronoi_mass(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Diagonal of libigl's mixed Voronoi mass matrix (Meyer et al. 2003), (n,) float64."""
    v, f = _prepare(vertices, faces)
    m = igl.massmatrix(v, f, igl.MASSMATRIX_TYPE_VORONOI)
    return np.asarray(m.diagonal(), dtype=np.float64).copy()


def point_mesh_squared_distance(
    points: np.ndarray, vertices: np.ndarray, faces: np.ndarray
) -> np.ndarray:
    """Squared distance of each point to the nearest point of the triangle mesh, (p,) float64."""
    v, f = _prepare(vertices, faces)
    p = np.ascontiguousarray(points, dtype=np.float64)
    d2, _, _ = igl.point_mesh_squared_distance(p, v, f)
    return np.asarray(d2, dtype=np.float64)
