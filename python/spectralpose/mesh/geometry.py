"""Per-vertex geometry of a mesh that several layers use (normals)."""

from __future__ import annotations

import numpy as np

from .gate import Mesh

__all__ = ["vertex_normals"]


def vertex_normals(mesh: Mesh) -> np.ndarray:
    """Area-weighted vertex normals, (n, 3) float64, unit length (outward for outward faces)."""
    v, f = mesh.vertices, mesh.faces
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # length = 2·area
    vn = np.zeros_like(v)
    for j in range(3):
        np.add.at(vn, f[:, j], fn)
    norm = np.linalg.norm(vn, axis=1, keepdims=True)
    return vn / np.where(norm > 0, norm, 1.0)
