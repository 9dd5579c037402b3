"""Laplace–Beltrami spectrum: operator identities, the unit sphere, invariances, errors."""

from __future__ import annotations

import mmap

import numpy as np
import pytest

from spectralpose import (
    ConvergenceError,
    InvalidMeshError,
    LaplaceOperator,
    Mesh,
    MeshQualityWarning,
    Spectrum,
    SpectrumWarning,
    laplace_spectrum,
)
from spectralpose.samples import icosphere, torus
from spectralpose.spectral import parallel

#: eigenvalue agreement between solvers on the same matrices (issue target: 1e-8 relative)
SOLVER_RTOL = 1e-8
#: M-orthonormality of eigenvectors: round-off of n-term inner products
ORTHO_ATOL = 1e-10


def blob(subdivisions: int = 4) -> Mesh:
    """An asymmetric smooth star-shaped surface: simple (non-repeated) eigenvalues."""
    s = icosphere(subdivisions)
    v = s.vertices
    r = 1.0 + 0.25 * v[:, 0] + 0.15 * v[:, 1] ** 2 + 0.1 * v[:, 2] ** 3 + 0.05 * v[:, 0] * v[:, 1]
    return Mesh.from_arrays(v * r[:, None], s.faces)


@pytest.fixture(scope="module")
def blob_mesh() -> Mesh:
    return blob(4)


def test_operator_identities():
    blob_mesh = blob(3)
    op = LaplaceOperator(blob_mesh)
    lap = op.stiffness
    assert abs(lap - lap.T).max() == 0.0  # exactly symmetric
    ones = np.ones(blob_mesh.n_vertices)
    # L @ 1 = 0 up to round-off of the row sums (entries are O(1) cotangents)
    np.testing.assert_allclose(lap @ ones, 0.0, atol=1e-12 * abs(lap).max())
    assert np.all(op.mass > 0)
    assert op.area == pytest.approx(blob_mesh.area, rel=1e-12)  # Voronoi mass sums to the area
    assert lap.diagonal().min() > 0
    dense = lap.toarray()
    assert np.linalg.eigvalsh(dense).min() > -1e-10 * abs(dense).max()  # PSD


def test_eigenpairs_m_orthonormal_and_residual(blob_mesh):
    spec = laplace_spectrum(blob_mesh, 40)
    x, lam = spec.eigenvectors, spec.eigenvalues
    assert np.all(np.diff(lam) >= 0) and abs(lam[0]) < 1e-10
    np.testing.assert_allclose(x.T @ (spec.mass[:, None] * x), np.eye(40), atol=ORTHO_ATOL)
    op = LaplaceOperator(blob_mesh)
    resid = op.stiffness @ x - (spec.mass[:, None] * x) * lam
    scale = np.linalg.norm(spec.mass[:, None] * x, axis=0) * np.maximum(lam, lam[1])
    assert np.max(np.linalg.norm(resid, axis=0) / scale) < 1e-7
    idx = np.argmax(np.abs(x), axis=0)  # canonical sign
    assert np.all(x[idx, np.arange(40)] > 0)


@pytest.mark.parametrize("k", [5, 30, 60])
def test_krylov_schur_matches_arpack(blob_mesh, k):
    op = LaplaceOperator(blob_mesh)
    ks = op.spectrum(k)
    ar = op.spectrum(k, method="arpack")
    np.testing.assert_allclose(ks.eigenvalues[1:], ar.eigenvalues[1:], rtol=SOLVER_RTOL)
    assert abs(ks.eigenvalues[0]) < 1e-10
    # simple eigenvalues: the same eigenvectors (both canonically signed)
    gaps = np.diff(ks.eigenvalues)
    wide = 1e-3 * ks.eigenvalues[-1]
    simple = np.flatnonzero((np.r_[np.inf, gaps] > wide) & (np.r_[gaps, np.inf] > wide))
    assert simple.size > k // 3
    diff = ks.eigenvectors[:, simple] - ar.eigenvectors[:, simple]
    assert np.sqrt(ks.mass @ diff**2).max() < 1e-5


def test_dense_path_matches_krylov():
    small = icosphere(3)  # 642 vertices: dense LAPACK path
    big = icosphere(4)  # 2562: block Krylov–Schur
    a = laplace_spectrum(small, 16)
    assert a.info["dense"] is True
    b = LaplaceOperator(small).spectrum(16, method="arpack")
    np.testing.assert_allclose(a.eigenvalues[1:], b.eigenvalues[1:], rtol=SOLVER_RTOL)
    assert "dense" not in laplace_spectrum(big, 16).info


def test_superlu_backend_matches_cholespy(blob_mesh):
    a = LaplaceOperator(blob_mesh, backend="superlu").spectrum(20)
    b = LaplaceOperator(blob_mesh, backend="cholespy").spectrum(20)
    assert a.info["backend"] == "superlu" and b.info["backend"] == "cholespy"
    np.testing.assert_allclose(a.eigenvalues[1:], b.eigenvalues[1:], rtol=SOLVER_RTOL)


def sphere_errors(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    spec = laplace_spectrum(icosphere(subdivisions), 16)
    lam = spec.eigenvalues
    groups = [slice(0, 1), slice(1, 4), slice(4, 9), slice(9, 16)]
    exact = np.array([0.0, 2.0, 6.0, 12.0])
    err = np.array([np.max(np.abs(lam[g] - e)) for g, e in zip(groups, exact, strict=True)])
    spread = np.array([np.ptp(lam[g]) for g in groups])
    return err, spread


def test_unit_sphere_eigenvalues_converge_with_multiplicities():
    errs, spreads = [], []
    for s in (3, 4, 5):
        err, spread = sphere_errors(s)
        # multiplicities 1, 3, 5, 7: each cluster far tighter than the gaps (2, 4, 6) between
        # them; icosahedral symmetry splits l = 3 into 3 + 4 by 0.4% at 642 vertices
        assert np.all(spread[1:] / np.array([2.0, 6.0, 12.0]) < 5e-3), (s, spread)
        errs.append(err[1:] / np.array([2.0, 6.0, 12.0]))
        spreads.append(spread[3])
    errs = np.array(errs)
    assert spreads[2] < spreads[1] < spreads[0]
    # relative error measured 1.6e-2 / 4.1e-3 / 1.0e-3 for l = 3: second order, each
    # subdivision quarters it (l = 1 is reproduced to ~1e-9 at every resolution)
    assert errs[-1].max() < 2e-3
    assert np.all(errs[1, 1:] < 0.35 * errs[0, 1:]) and np.all(errs[2, 1:] < 0.35 * errs[1, 1:])
    assert errs[:, 0].max() < 1e-6


def test_rigid_motion_and_scaling(blob_mesh):
    ref = laplace_spectrum(blob_mesh, 20).eigenvalues
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    moved = Mesh.from_arrays(blob_mesh.vertices @ q.T + [10.0, -4.0, 2.5], blob_mesh.faces)
    np.testing.assert_allclose(laplace_spectrum(moved, 20).eigenvalues[1:], ref[1:], rtol=1e-8)
    s = 3.7
    scaled = Mesh.from_arrays(blob_mesh.vertices * s, blob_mesh.faces)
    np.testing.assert_allclose(
        laplace_spectrum(scaled, 20).eigenvalues[1:], ref[1:] / s**2, rtol=1e-8
    )


def test_vertex_permutation(blob_mesh):
    ref = laplace_spectrum(blob_mesh, 12)
    perm = np.random.default_rng(7).permutation(blob_mesh.n_vertices)
    inv = np.argsort(perm)
    permuted = Mesh.from_arrays(blob_mesh.vertices[perm], inv[blob_mesh.faces])
    got = laplace_spectrum(permuted, 12)
    np.testing.assert_allclose(got.eigenvalues[1:], ref.eigenvalues[1:], rtol=1e-8)
    # the same functions on the same points (up to a sign: the canonical sign may differ
    # only if the maximum is attained twice)
    a, b = ref.eigenvectors[perm], got.eigenvectors
    corr = np.abs(np.sum(a * b * got.mass[:, None], axis=0))
    np.testing.assert_allclose(corr, 1.0, atol=1e-6)


def test_retriangulation_changes_normalized_eigenvalues_little():
    a = laplace_spectrum(torus(48, 24), 12)
    b = laplace_spectrum(torus(72, 30), 12)
    na, nb = a.eigenvalues * a.area, b.eigenvalues * b.area
    # measured: 0.6% max relative difference between these two triangulations
    np.testing.assert_allclose(na[1:], nb[1:], rtol=0.02)


def test_deterministic(blob_mesh):
    a = laplace_spectrum(blob_mesh, 25)
    b = laplace_spectrum(blob_mesh, 25)
    np.testing.assert_array_equal(a.eigenvalues, b.eigenvalues)
    np.testing.assert_array_equal(a.eigenvectors, b.eigenvectors)


def test_a_large_krylov_basis_is_mapped_and_gives_the_same_bits(blob_mesh, monkeypatch):
    """The basis bypasses NumPy's huge-page advice above a size; the eigenpairs keep their bits."""
    small = parallel.workspace((10, 3), order="F")
    assert small.base is None and small.flags.f_contiguous  # plain np.empty below the size
    big = parallel.workspace((1000, 40), order="F")  # 320 kB
    assert big.flags.f_contiguous and big.flags.writeable
    monkeypatch.setattr(parallel, "WORKSPACE_MMAP_BYTES", 1 << 10)
    mapped = parallel.workspace((1000, 40), order="F")
    root = mapped
    while isinstance(root, np.ndarray) and root.base is not None:
        root = root.base
    if isinstance(root, memoryview):
        root = root.obj
    assert isinstance(root, mmap.mmap) and mapped.flags.f_contiguous
    mapped[:] = 1.5  # writable, every page
    assert mapped.sum() == 1.5 * 40_000
    maps = []
    real_mmap = mmap.mmap

    def counting_mmap(*args, **kwargs):
        maps.append(args[1])
        return real_mmap(*args, **kwargs)

    monkeypatch.setattr(mmap, "mmap", counting_mmap)
    a = LaplaceOperator(blob_mesh).spectrum(25, threads=1)  # every large array mapped now
    n = blob_mesh.n_vertices
    assert len(maps) >= 3 and max(maps) >= n * 25 * 8  # the basis, the products, the result
    monkeypatch.setattr(parallel, "WORKSPACE_MMAP_BYTES", 1 << 62)
    maps.clear()
    b = LaplaceOperator(blob_mesh).spectrum(25, threads=1)  # none mapped
    assert maps == []
    np.testing.assert_array_equal(a.eigenvalues, b.eigenvalues)
    np.testing.assert_array_equal(a.eigenvectors, b.eigenvectors)


def test_save_load_roundtrip(blob_mesh, tmp_path):
    spec = laplace_spectrum(blob_mesh, 8)
    path = spec.save(tmp_path / "s.npz")
    back = Spectrum.load(path)
    np.testing.assert_array_equal(back.eigenvectors, spec.eigenvectors)
    np.testing.assert_array_equal(back.eigenvalues, spec.eigenvalues)
    assert back.area == spec.area and back.n_zero == spec.n_zero and back.info == spec.info


def test_k_errors(blob_mesh):
    with pytest.raises(ValueError, match="smaller than the number of vertices"):
        laplace_spectrum(icosphere(1), 42)
    with pytest.raises(ValueError, match="at least 1"):
        laplace_spectrum(blob_mesh, 0)
    with pytest.raises(TypeError, match="expected an int"):
        laplace_spectrum(blob_mesh, 3.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="method: unknown"):
        laplace_spectrum(blob_mesh, 3, method="lanczos")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="tol"):
        laplace_spectrum(blob_mesh, 3, tol=0.5)
    with pytest.raises(TypeError, match=r"spectralpose\.Mesh"):
        laplace_spectrum(np.zeros((3, 3)), 3)  # type: ignore[arg-type]


def test_convergence_error(blob_mesh):
    with pytest.raises(ConvergenceError, match="did not converge"):
        LaplaceOperator(blob_mesh).spectrum(60, max_restarts=0, tol=1e-14)


def test_two_components_warn_and_count_zeros():
    a, b = icosphere(4), icosphere(3, radius=2.0)
    v = np.vstack([a.vertices, b.vertices + [5.0, 0, 0]])
    f = np.vstack([a.faces, b.faces + a.n_vertices])
    with pytest.warns(MeshQualityWarning):
        mesh = Mesh.from_arrays(v, f)
    with pytest.warns(SpectrumWarning, match="2 zero eigenvalues"):
        spec = laplace_spectrum(mesh, 10)
    assert spec.n_zero == 2
    assert np.all(np.abs(spec.eigenvalues[:2]) < 1e-10) and spec.eigenvalues[2] > 0.1


def test_unreferenced_vertices_are_refused():
    s = icosphere(2)
    with pytest.warns(MeshQualityWarning):
        mesh = Mesh.from_arrays(np.vstack([s.vertices, [[3.0, 3, 3]]]), s.faces)
    with pytest.raises(InvalidMeshError, match="zero mass"):
        laplace_spectrum(mesh, 5)
    spec = laplace_spectrum(mesh.largest_component().mesh, 5)
    assert spec.n_vertices == s.n_vertices


def test_truncated_spectrum_is_a_copy_of_the_first_pairs():
    spec = laplace_spectrum(icosphere(2), 12)
    head = spec.truncated(5)
    assert head.k == 5 and head.n_zero == spec.n_zero and head.area == spec.area
    np.testing.assert_array_equal(head.eigenvectors, spec.eigenvectors[:, :5])
    np.testing.assert_array_equal(head.eigenvalues, spec.eigenvalues[:5])
    assert head.eigenvectors.flags.c_contiguous
    assert not np.shares_memory(head.eigenvectors, spec.eigenvectors)
    with pytest.raises(ValueError, match=r"k: expected 1\.\.12 eigenpairs \(got 13\)"):
        spec.truncated(13)
