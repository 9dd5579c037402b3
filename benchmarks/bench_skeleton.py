"""Skeleton kernels: C++ (OpenMesh) against their NumPy/networkx twins, and the whole skeleton.

Meshes are capsules (elongated, contours of ``n_around`` crossings, like a limb or a torso)
at ~10k, 50k and 200k vertices with the height field plus a smooth wobble (the eigensolve is
excluded from every timing, as the issue asks). The twins are Python loops (per face, per
half-rank, per vertex): the shrinking and Reeb twins are quadratic, so they are timed on a
~1k-vertex capsule next to the kernel on the same mesh; the contour twin runs at 10k.

The kernels run over the half-edge arrays that OpenMesh builds once per mesh and
``spectralpose.skeleton`` caches (``halfedges_of``): the kernel timings are warm (structure
built before timing, as in every call after the first on a mesh), ``test_contour_cpp_cold``
and ``test_halfedges_build`` time that build, and the whole-skeleton timing clears the cache
before every round, so it includes the build. Shrinking is timed on one thread (kernel against
twin) and, inside the whole skeleton, with the default (all cores).

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python -m pytest \
        benchmarks/bench_skeleton.py --benchmark-enable -q -p no:cacheprovider
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from spectralpose import samples
from spectralpose.skeleton import _reference as ref
from spectralpose.skeleton import (
    extract_skeleton,
    iso_contour_levels,
    iso_contours,
    reeb_graph,
    shrink,
)
from spectralpose.skeleton.isocontour import _HALFEDGES, halfedges_of

#: (n_around, n_cap, n_length) -> about 1k, 10k, 50k, 200k vertices
SIZES = {
    "1k": (24, 6, 32),
    "10k": (64, 16, 125),
    "50k": (128, 32, 328),
    "200k": (256, 64, 655),
}


@functools.cache
def _case(size: str):
    na, nc, nl = SIZES[size]
    mesh = samples.capsule(na, nc, nl, radius=0.25, length=4.0)
    v = mesh.vertices
    f = v[:, 2] + 0.05 * np.sin(3 * v[:, 0]) * np.cos(2 * v[:, 1])
    return mesh, f


def _run(benchmark, fn, rounds=3, setup=None):
    return benchmark.pedantic(fn, rounds=rounds, iterations=1, warmup_rounds=0, setup=setup)


def _cold(mesh):
    """A pedantic ``setup`` that forgets the mesh's cached half-edge arrays."""

    def setup() -> None:
        _HALFEDGES.pop(mesh, None)

    return setup


@pytest.mark.parametrize("size", ["10k", "50k", "200k"])
def test_contour_cpp(benchmark, size) -> None:
    mesh, f = _case(size)
    halfedges_of(mesh)
    benchmark.group = f"contour-{size}"
    c = _run(benchmark, lambda: iso_contours(mesh, f, 0.3), rounds=5)
    assert c.n_polylines >= 1


@pytest.mark.parametrize("size", ["10k", "200k"])
def test_contour_cpp_cold(benchmark, size) -> None:
    """One contour on a mesh seen for the first time: the OpenMesh build plus the trace."""
    mesh, f = _case(size)
    benchmark.group = f"contour-{size}"
    c = _run(benchmark, lambda: iso_contours(mesh, f, 0.3), rounds=3, setup=_cold(mesh))
    assert c.n_polylines >= 1


@pytest.mark.parametrize("size", ["10k", "200k"])
def test_contour_levels_cpp(benchmark, size) -> None:
    """32 levels in one call (per level: divide by 32)."""
    mesh, f = _case(size)
    halfedges_of(mesh)
    levels = np.linspace(-1.5, 1.5, 32)
    benchmark.group = f"contour-{size}"
    cs = _run(benchmark, lambda: iso_contour_levels(mesh, f, levels), rounds=3)
    assert len(cs) == 32


@pytest.mark.parametrize("size", ["10k", "50k", "200k"])
def test_halfedges_build(benchmark, size) -> None:
    mesh, _ = _case(size)
    benchmark.group = f"halfedges-{size}"
    _run(benchmark, lambda: halfedges_of(mesh), rounds=3, setup=_cold(mesh))


def test_contour_twin(benchmark) -> None:
    mesh, f = _case("10k")
    benchmark.group = "contour-10k"
    _run(benchmark, lambda: ref.iso_contours_reference(mesh.vertices, mesh.faces, f, 0.3), 3)


@pytest.mark.parametrize("size", ["1k", "10k", "50k", "200k"])
def test_shrink_cpp(benchmark, size) -> None:
    mesh, f = _case(size)
    halfedges_of(mesh)
    benchmark.group = f"shrink-{size}"
    _run(
        benchmark,
        lambda: shrink(mesh, f, iterations=1, threads=1),
        rounds=3 if size != "200k" else 2,
    )


def test_shrink_twin(benchmark) -> None:
    mesh, f = _case("1k")
    benchmark.group = "shrink-1k"
    _run(benchmark, lambda: ref.shrink_reference(mesh.vertices, mesh.faces, f, 1), rounds=1)


@pytest.mark.parametrize("size", ["1k", "10k", "50k", "200k"])
def test_reeb_cpp(benchmark, size) -> None:
    mesh, f = _case(size)
    halfedges_of(mesh)
    benchmark.group = f"reeb-{size}"
    rg = _run(benchmark, lambda: reeb_graph(mesh, f))
    assert rg.betti_number == 0


def test_reeb_twin(benchmark) -> None:
    mesh, f = _case("1k")
    benchmark.group = "reeb-1k"
    _run(benchmark, lambda: ref.reeb_graph_reference(mesh.faces, f), rounds=1)


@pytest.mark.parametrize("size", ["10k", "50k", "200k"])
def test_whole_skeleton(benchmark, size) -> None:
    """Half-edge build + shrinking (2 rounds) + Reeb graph + simplification + embedding, field
    given (the cache is cleared before every round)."""
    mesh, f = _case(size)
    benchmark.group = f"skeleton-{size}"
    skel = _run(
        benchmark,
        lambda: extract_skeleton(mesh, field=f),
        rounds=3 if size != "200k" else 2,
        setup=_cold(mesh),
    )
    assert len(skel.ends) == 2
