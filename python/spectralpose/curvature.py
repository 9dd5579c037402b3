"""Mean curvature from the Laplacian (paper Eq. 2) and spectral low-pass smoothing (Fig. 5)."""

from __future__ import annotations

import numpy as np

from .mesh import Mesh
from .spectrum import LaplaceOperator, Spectrum

__all__ = ["mean_curvature", "spectral_lowpass", "vertex_normals"]


def vertex_normals(mesh: Mesh) -> np.ndarray:
    """Area-weighted vertex normals, (n, 3) float64, unit length (outward for outward faces)."""
    v, f = mesh.vertices, mesh.faces
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # length = 2·area
    vn = np.zeros_like(v)
    for j in range(3):
        np.add.at(vn, f[:, j], fn)
    norm = np.linalg.norm(vn, axis=1, keepdims=True)
    return vn / np.where(norm > 0, norm, 1.0)


def mean_curvature(mesh: Mesh, *, operator: LaplaceOperator | None = None) -> np.ndarray:
    """Signed mean curvature ``H`` at every vertex, (n,) float64.

    Eq. (2): the mean-curvature normal ``K(p) = M⁻¹ L p = 2 H n`` (``L = -cotmatrix``); ``H`` is
    half its projection on the area-weighted vertex normal, positive where the surface is convex
    (``H = 1/r`` on a sphere of radius r with outward faces). Boundary vertices get the same
    formula (their mean-curvature normal includes the boundary term, so treat them with care).
    """
    op = operator if operator is not None else LaplaceOperator(mesh)
    k = (op.stiffness @ mesh.vertices) / op.mass[:, None]
    return 0.5 * np.einsum("ij,ij->i", k, vertex_normals(mesh))


def spectral_lowpass(
    values: np.ndarray, spectrum: Spectrum, k_smooth: int | None = None
) -> np.ndarray:
    """Project a per-vertex field on the first ``k_smooth`` eigenfunctions (mass inner product).

    ``f ↦ Σ_{i<k} ⟨f, φ_i⟩_M φ_i`` — the paper's Fig. 5 smoothing (default ``k_smooth = k``).

    Parameters
    ----------
    values : (n,) or (n, c) float64 array_like
    spectrum : Spectrum of the same mesh
    k_smooth : int, optional

    Returns
    -------
    ndarray of the shape of ``values``
    """
    f = np.asarray(values, dtype=np.float64)
    if f.shape[0] != spectrum.n_vertices:
        raise ValueError(
            f"values: one value per vertex expected ({spectrum.n_vertices}, got {f.shape[0]})"
        )
    k = spectrum.k if k_smooth is None else int(k_smooth)
    if not 1 <= k <= spectrum.k:
        raise ValueError(f"k_smooth: must lie in [1, {spectrum.k}] (got {k}); compute more pairs")
    phi = spectrum.eigenvectors[:, :k]
    mf = spectrum.mass[:, None] * f if f.ndim == 2 else spectrum.mass * f
    return phi @ (phi.T @ mf)
