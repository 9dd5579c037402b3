"""Mean curvature from the Laplacian (paper Eq. 2) and spectral low-pass smoothing (Fig. 5)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..mesh.gate import Mesh
from ..mesh.geometry import vertex_normals
from ..spectral.spectrum import Factorization, LaplaceOperator, Spectrum

__all__ = ["mean_curvature", "smoothed_mean_curvature", "spectral_lowpass", "vertex_normals"]


def mean_curvature(mesh: Mesh, *, operator: LaplaceOperator | None = None) -> np.ndarray:
    """Signed mean curvature ``H`` at every vertex, (n,) float64.

    Eq. (2): the mean-curvature normal ``K(p) = M⁻¹ L p = 2 H n`` (``L = -cotmatrix``); ``H`` is
    half its projection on the area-weighted vertex normal, positive where the surface is convex
    (``H = 1/r`` on a sphere of radius r with outward faces). Boundary vertices get the same
    formula (their mean-curvature normal includes the boundary term, so treat them with care).
    """
    return 0.5 * np.einsum("ij,ij->i", _curvature_normal(mesh, operator), vertex_normals(mesh))


def _curvature_normal(mesh: Mesh, operator: LaplaceOperator | None) -> np.ndarray:
    op = operator if operator is not None else LaplaceOperator(mesh)
    return (op.stiffness @ mesh.vertices) / op.mass[:, None]


#: Heat time of :func:`smoothed_mean_curvature`'s vector diffusion, as a fraction of the area
#: (diffusion length √(4t) ≈ 0.14·√area). Measured through the registration-free maps of
#: :func:`~spectralpose.analyze_poses`, heat time 3e-3 / 5e-3 / 8e-3 (– not measured):
#:   Spearman vs the oracle range, Sumner horse           0.89 / 0.88 / 0.86
#:   the same, every non-reference pose decimated by half  0.77 / 0.80 / 0.81
#:   Sumner cat                                            0.76 / 0.84 / –
#:   CraGL AUC of articulated vertices, cheburashka        0.63 / 0.60 / –
#:   cube / cylinder                                       0.60 / 0.63, 0.89 / 0.90
#: 5e-3 keeps the decimated horse within 0.1 of the original; with ``"scalar"`` the same maps
#: give horse 0.74, decimated 0.51 (earlier maps), cheburashka 0.57.
HEAT_TIME = 5e-3


def smoothed_mean_curvature(
    mesh: Mesh,
    spectrum: Spectrum,
    k_smooth: int | None = None,
    *,
    smoothing: str = "heat",
    heat_time: float = HEAT_TIME,
    operator: LaplaceOperator | None = None,
) -> np.ndarray:
    """Signed mean curvature low-passed on the first ``k_smooth`` eigenfunctions, (n,) float64.

    ``smoothing="scalar"`` is the paper's recipe read literally: Eq. (2)'s ``H`` per vertex, then
    :func:`spectral_lowpass`. ``smoothing="heat"`` (the default) first diffuses the
    mean-curvature normal ``K = M⁻¹ L p`` and the vertex normal ``n`` as vector fields for a
    heat time ``t = heat_time · area`` (one implicit step, ``(M + t L) u = M u₀``), projects,
    ``H = ½ ⟨K_t, n_t / ‖n_t‖⟩``, and then low-passes. The per-vertex projection of a noisy
    ``K`` on a noisy normal is what depends on the triangulation; the diffusion removes it on a
    scale fixed by the area, not by the edge length. Measured (true correspondence, Sumner
    horse, every non-reference pose decimated to half its faces): Spearman correlation of the
    decimated and the original poses' curvature ranges 0.92 with ``"heat"`` (heat time 3e-3),
    0.63 with ``"scalar"``; through the registration-free maps see :data:`HEAT_TIME`.

    Parameters
    ----------
    mesh : Mesh
    spectrum : Spectrum of ``mesh``
    k_smooth : int, optional
        Eigenfunctions kept (default: all of ``spectrum``).
    smoothing : {"heat", "scalar"}
    heat_time : float
        Diffusion time as a fraction of the surface area (``"heat"`` only; > 0).
    operator : LaplaceOperator, optional
        Reused if given (its stiffness and mass).
    """
    if smoothing not in ("heat", "scalar"):
        raise ValueError(f"smoothing: unknown {smoothing!r}; use 'heat' or 'scalar'")
    if not heat_time > 0:
        raise ValueError(f"heat_time: must be positive (got {heat_time})")
    op = operator if operator is not None else LaplaceOperator(mesh)
    k = _curvature_normal(mesh, op)
    n = vertex_normals(mesh)
    if smoothing == "heat":
        t = heat_time * op.area
        step = Factorization((sp.diags(op.mass) + t * op.stiffness).tocsr(), "auto")
        kn = step.solve(op.mass[:, None] * np.hstack([k, n]))
        k, n = kn[:, :3], kn[:, 3:]
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        n = n / np.where(norm > 0, norm, 1.0)
    return spectral_lowpass(0.5 * np.einsum("ij,ij->i", k, n), spectrum, k_smooth)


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
