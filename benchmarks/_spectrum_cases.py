"""Meshes and peer solvers shared by ``bench_spectrum.py`` and ``peak_memory.py``.

Every peer starts from the same mesh arrays ``(v, f)`` and returns ascending eigenvalues; what a
peer times is everything it does from those arrays to eigenpairs (validation where the library
has it, assembly, factorization, eigensolve).

Meshes (built outside every timed region, cached per process):

* ``torus-5k``, ``torus-25k``, ``torus-100k``: a closed genus-1 grid torus (R = 1, r = 1/2, the
  grid ``n_u = 2 n_v`` so the cells are roughly square), built here so the benchmark does not
  depend on ``spectralpose.samples``;
* ``cat-5k``, ``cat-28k``, ``cat-111k``: TOSCA ``cat/cat0.off`` (27,894 vertices, two boundary
  loops) decimated with ``igl.decimate`` to 10,000 faces, as is, and subdivided once with
  ``igl.upsample``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from functools import cache
from pathlib import Path

import igl
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from lapy import Solver, TriaMesh  # the `bench` extra; imported here, outside every timed call

import spectralpose
from spectralpose.spectral.spectrum import LaplaceOperator, laplace_spectrum

REPO = Path(__file__).resolve().parents[1]
CAT = Path("tosca") / "cat" / "cat0.off"

#: (n_u, n_v) of each torus grid: 2·n_v² vertices.
TORUS_GRIDS = {"torus-5k": (100, 50), "torus-25k": (224, 112), "torus-100k": (448, 224)}
#: Meshes only the defaults and scaling benchmarks use (not in ``MESHES``: minutes per case).
XL_GRIDS = {"torus-400k": (896, 448)}
CAT_MESHES = ("cat-5k", "cat-28k", "cat-111k")
MESHES = (*TORUS_GRIDS, *CAT_MESHES)
LARGE_MESHES = ("torus-100k", "cat-111k")
KS = (10, 50, 130)
#: faces asked of igl.decimate for cat-5k (a closed-ish surface has ~2 faces per vertex)
CAT_5K_FACES = 10_000


def data_root() -> Path:
    """``SPECTRALPOSE_DATA`` or ``<repo>/../shared/data`` (as in tests/conftest.py)."""
    return Path(os.environ.get("SPECTRALPOSE_DATA", REPO.parent / "shared" / "data"))


def torus(
    n_u: int, n_v: int, major: float = 1.0, minor: float = 0.5
) -> tuple[np.ndarray, np.ndarray]:
    """Closed grid torus: ``n_u·n_v`` vertices, ``2·n_u·n_v`` consistently oriented faces."""
    u = 2.0 * np.pi * np.arange(n_u) / n_u
    w = 2.0 * np.pi * np.arange(n_v) / n_v
    uu, ww = np.meshgrid(u, w, indexing="ij")
    ring = major + minor * np.cos(ww)
    v = np.stack([ring * np.cos(uu), ring * np.sin(uu), minor * np.sin(ww)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_u), np.arange(n_v), indexing="ij")
    a = i * n_v + j
    b = ((i + 1) % n_u) * n_v + j
    c = ((i + 1) % n_u) * n_v + (j + 1) % n_v
    d = i * n_v + (j + 1) % n_v
    f = np.concatenate(
        [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    )
    return np.ascontiguousarray(v), np.ascontiguousarray(f, dtype=np.int64)


def _decimate(v: np.ndarray, f: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    # libigl 2.6.3 (nanobind): decimate(V, F: int32 Fortran, max_m) -> (U, G, J, I), no flag;
    # other releases put a success flag first, so pick the two arrays by shape
    out = igl.decimate(v, np.asfortranarray(f, dtype=np.int32), max_faces)
    arrays = [a for a in out if isinstance(a, np.ndarray) and a.ndim == 2]
    u, g = arrays[0], arrays[1]
    # drop vertices that no face references (the gate would reject them for the spectrum)
    used = np.unique(g)
    remap = np.full(u.shape[0], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    return np.ascontiguousarray(u[used], dtype=np.float64), np.ascontiguousarray(remap[g])


@cache
def mesh_arrays(name: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertex (n, 3) float64 and face (m, 3) int64 arrays of a named benchmark mesh, read-only."""
    if name in TORUS_GRIDS or name in XL_GRIDS:
        v, f = torus(*{**TORUS_GRIDS, **XL_GRIDS}[name])
    elif name in CAT_MESHES:
        path = data_root() / CAT
        if not path.is_file():
            raise FileNotFoundError(f"mesh: {path} not found; set SPECTRALPOSE_DATA")
        v, f = igl.read_triangle_mesh(str(path))
        v, f = np.ascontiguousarray(v, dtype=np.float64), np.ascontiguousarray(f, dtype=np.int64)
        if name == "cat-5k":
            v, f = _decimate(v, f, CAT_5K_FACES)
        elif name == "cat-111k":
            v, f = igl.upsample(v, f)
            v, f = (
                np.ascontiguousarray(v, dtype=np.float64),
                np.ascontiguousarray(f, dtype=np.int64),
            )
    else:
        raise ValueError(
            f"name: unknown benchmark mesh {name!r}; use one of {(*MESHES, *XL_GRIDS)}"
        )
    v.setflags(write=False)
    f.setflags(write=False)
    return v, f


# --- peers: mesh arrays -> ascending eigenvalues (eigenvectors computed and dropped) -----------


def run_spectralpose(v: np.ndarray, f: np.ndarray, k: int) -> np.ndarray:
    """spectralpose's default path: mesh gate + block Krylov–Schur with cholespy (CHOLMOD)."""
    s = laplace_spectrum(spectralpose.Mesh.from_arrays(v, f), k)
    run_spectralpose.last_info = s.info  # type: ignore[attr-defined]
    return np.asarray(s.eigenvalues)


def run_spectralpose_arpack(v: np.ndarray, f: np.ndarray, k: int) -> np.ndarray:
    """spectralpose's ARPACK reference path with SuperLU (the package's own 'plain' route)."""
    s = LaplaceOperator(spectralpose.Mesh.from_arrays(v, f), backend="superlu").spectrum(
        k, method="arpack"
    )
    return np.asarray(s.eigenvalues)


def run_lapy(v: np.ndarray, f: np.ndarray, k: int) -> np.ndarray:
    """LaPy 1.7 as its users call it: lumped FEM mass, CHOLMOD (cholespy) shift-invert ARPACK."""
    lam, _ = Solver(TriaMesh(v, f), lump=True, use_cholmod=True).eigs(k=k)
    return np.sort(lam)


def run_lapy_constructor_defaults(v: np.ndarray, f: np.ndarray, k: int) -> np.ndarray:
    """LaPy 1.7 with every constructor default: consistent FEM mass, SuperLU shift-invert."""
    lam, _ = Solver(TriaMesh(v, f)).eigs(k=k)
    return np.sort(lam)


def scipy_matrices(v: np.ndarray, f: np.ndarray) -> tuple[sp.spmatrix, sp.spmatrix, float]:
    """``L = -cotmatrix``, Voronoi ``M`` and ``σ = -0.01·4π/area``, straight from libigl."""
    stiffness = -igl.cotmatrix(v, f)
    mass = igl.massmatrix(v, f, igl.MASSMATRIX_TYPE_VORONOI)
    sigma = -0.01 * 4.0 * np.pi / float(mass.diagonal().sum())
    return stiffness, mass, sigma


def eigsh_reference(stiffness: sp.spmatrix, mass: sp.spmatrix, sigma: float, k: int) -> np.ndarray:
    """Plain scipy: ``eigsh(L, k, M, sigma=σ, which="LM")`` (SuperLU of ``L − σM``), fixed v0."""
    v0 = np.random.default_rng(0).standard_normal(stiffness.shape[0])
    lam = spla.eigsh(stiffness, k, mass, sigma=sigma, which="LM", v0=v0, return_eigenvectors=True)[
        0
    ]
    return np.sort(lam)


def run_scipy(v: np.ndarray, f: np.ndarray, k: int) -> np.ndarray:
    """Plain scipy peer: libigl assembly + ``eigsh`` shift-invert with its own SuperLU."""
    return eigsh_reference(*scipy_matrices(v, f), k)


PEERS: dict[str, Callable[[np.ndarray, np.ndarray, int], np.ndarray]] = {
    "spectralpose": run_spectralpose,
    "lapy": run_lapy,
    "scipy-eigsh": run_scipy,
    "spectralpose-arpack-superlu": run_spectralpose_arpack,
}
