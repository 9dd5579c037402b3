"""Spectral embeddings of a mesh (paper Section 4).

``spectral_embedding`` is Eq. (8): ``G_S(p) = (φ_1(p)/√λ_1, φ_2(p)/√λ_2, …)`` with the Eq. (9)
normalization ``⟨φ_i, φ_i⟩_M = 1`` (what :class:`~spectralpose.spectral.spectrum.Spectrum` holds).
Since ``φ`` scales as ``1/s`` and ``√λ`` as ``1/s`` when a surface is scaled by ``s``, the embedding
is scale invariant: the per-pose scale normalization is built in. The absolute version, Eq. (10),
takes ``|φ_i|`` to be blind to sign flips.

``unit_area_basis`` returns eigenvectors scaled to a unit-area surface (``φ · √area``), the basis in
which functional maps between poses of different size are computed.
"""

from __future__ import annotations

import numpy as np

from .spectrum import Spectrum

__all__ = ["spectral_embedding", "unit_area_basis"]


def _check_dims(spectrum: Spectrum, d: int) -> int:
    if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or d < 1:
        raise ValueError(f"d: expected a positive int (got {d!r})")
    available = spectrum.k - spectrum.n_zero
    if d > available:
        raise ValueError(
            f"d: asks for {d} non-constant eigenfunctions but the spectrum has {available} "
            f"(k={spectrum.k}, {spectrum.n_zero} zero); compute a spectrum with k >= "
            f"{d + spectrum.n_zero}"
        )
    return int(d)


def spectral_embedding(spectrum: Spectrum, d: int, *, absolute: bool = False) -> np.ndarray:
    """Eq. (8) (or Eq. (10) with ``absolute=True``) with the first ``d`` non-constant pairs.

    Parameters
    ----------
    spectrum : Spectrum
    d : int
        Number of eigenfunctions, skipping the ``n_zero`` constant ones.
    absolute : bool
        Use ``|φ_i|`` (Eq. 10), invariant to sign flips.

    Returns
    -------
    (n, d) float64 ndarray
    """
    d = _check_dims(spectrum, d)
    lo = spectrum.n_zero
    phi = spectrum.eigenvectors[:, lo : lo + d]
    if absolute:
        phi = np.abs(phi)
    return phi / np.sqrt(spectrum.eigenvalues[lo : lo + d])


def unit_area_basis(spectrum: Spectrum, k: int | None = None) -> np.ndarray:
    """The first ``k`` eigenvectors (constant included) scaled as on a unit-area surface.

    Returns
    -------
    (n, k) float64 ndarray with ``Φᵀ (M / area) Φ = I``.
    """
    k = spectrum.k if k is None else int(k)
    return spectrum.eigenvectors[:, :k] * np.sqrt(spectrum.area)
