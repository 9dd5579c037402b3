"""Laplace–Beltrami spectrum: spectralpose against LaPy and plain scipy, side by side.

Each benchmark group is one (mesh, k); its members are the peers of ``_spectrum_cases.PEERS``,
each timed from mesh arrays to eigenpairs on one BLAS thread (see conftest.py). Run it as
written in RESULTS.md, e.g.::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/pytest benchmarks/bench_spectrum.py \
        --benchmark-enable -m "not large"

``test_matches_scipy`` is the accuracy check (a plain test, not timed): spectralpose's
eigenvalues against scipy's ``eigsh`` on the very same ``L``, ``M`` and ``σ``.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from _spectrum_cases import (
    CAT_MESHES,
    KS,
    LARGE_MESHES,
    MESHES,
    PEERS,
    data_root,
    eigsh_reference,
    mesh_arrays,
)

import spectralpose
from spectralpose.spectral.spectrum import LaplaceOperator, laplace_spectrum

#: Relative agreement of λ_i (i ≥ 1) with the eigsh reference: both solvers converge to
#: machine precision (spectralpose: residual 1e-9 → eigenvalue error ~1e-18·k; ARPACK tol=0),
#: so 1e-8 leaves room only for rounding in two different factorizations.
EIGENVALUE_RTOL = 1e-8
#: |λ_0| bound, relative to 4π/area (λ_1 of a sphere of that area): λ_0 is zero up to rounding.
ZERO_EIGENVALUE_ATOL = 1e-8


def rounds(mesh: str, k: int) -> tuple[int, int]:
    """Timed rounds and untimed warm-up rounds per peer: few where one LaPy run takes ~35 s."""
    if mesh in LARGE_MESHES:
        return (1 if k >= 130 else 2), 0
    if mesh.endswith("-5k"):
        return 5, 1
    return 3, 0


def _case_params(with_peer: bool) -> list:
    params = []
    for mesh in MESHES:
        marks = [pytest.mark.large] if mesh in LARGE_MESHES else []
        for k in KS:
            for peer in PEERS if with_peer else [None]:
                args = (mesh, k, peer) if with_peer else (mesh, k)
                ident = "-".join(str(a) for a in args)
                params.append(pytest.param(*args, marks=marks, id=ident))
    return params


def _arrays(mesh: str) -> tuple[np.ndarray, np.ndarray]:
    if mesh in CAT_MESHES and not (data_root() / "tosca" / "cat" / "cat0.off").is_file():
        pytest.skip(f"{mesh}: {data_root()}/tosca/cat/cat0.off not found; set SPECTRALPOSE_DATA")
    return mesh_arrays(mesh)


@pytest.mark.parametrize(("mesh", "k", "peer"), _case_params(with_peer=True))
def test_spectrum(benchmark, mesh: str, k: int, peer: str) -> None:
    v, f = _arrays(mesh)
    benchmark.group = f"{mesh} k={k}"
    benchmark.name = peer
    benchmark.extra_info.update(mesh=mesh, n_vertices=int(v.shape[0]), k=k, peer=peer)
    fn = PEERS[peer]
    n_rounds, n_warmup = rounds(mesh, k)
    lam = benchmark.pedantic(
        fn, args=(v, f, k), rounds=n_rounds, warmup_rounds=n_warmup, iterations=1
    )
    if peer == "spectralpose":
        info = fn.last_info  # type: ignore[attr-defined]
        benchmark.extra_info.update(
            solves=info.get("solves"), restarts=info.get("restarts"), timings=info["timings"]
        )
    # sanity only (accuracy is test_matches_scipy's job): k ascending values, λ_0 ≈ 0
    assert lam.shape == (k,)
    assert np.all(np.diff(lam) >= -1e-12 * abs(lam[-1]))


@pytest.mark.parametrize(("mesh", "k"), _case_params(with_peer=False))
def test_matches_scipy(record_property, mesh: str, k: int) -> None:
    """spectralpose's λ equal eigsh's on the same op.stiffness, diag(op.mass), op.sigma."""
    v, f = _arrays(mesh)
    op = LaplaceOperator(spectralpose.Mesh.from_arrays(v, f))
    ref = eigsh_reference(op.stiffness, sp.diags(op.mass).tocsr(), op.sigma, k)
    ours = laplace_spectrum(spectralpose.Mesh.from_arrays(v, f), k).eigenvalues
    scale = 4.0 * np.pi / op.area
    rel = np.abs(ours[1:] - ref[1:]) / np.abs(ref[1:])
    # reported in the terminal summary by conftest.py
    record_property(
        "accuracy", (mesh, k, float(rel.max()), abs(ours[0]) / scale, abs(ref[0]) / scale)
    )
    assert abs(ours[0]) <= ZERO_EIGENVALUE_ATOL * scale
    assert abs(ref[0]) <= ZERO_EIGENVALUE_ATOL * scale
    np.testing.assert_allclose(ours[1:], ref[1:], rtol=EIGENVALUE_RTOL, atol=0)
