"""Skeleton kernels: C++ (OpenMesh) against their NumPy/networkx twins, and the whole skeleton.

Meshes are capsules (elongated, contours of ``n_around`` crossings, like a limb or a torso)
at ~10k, 50k and 200k vertices with the height field plus a smooth wobble (the eigensolve is
excluded from every timing, as the issue asks). The twins are Python loops (per face, per
half-rank, per vertex): the shrinking and Reeb twins are quadratic, so they are timed on a
~1k-vertex capsule next to the kernel on the same mesh; the contour twin runs at 10k.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python -m pytest \
        benchmarks/bench_skeleton.py --benchmark-enable -q -p no:cacheprovider
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from spectralpose import samples
from spectralpose.skeleton import _reference as ref
from spectralpose.skeleton import extract_skeleton, iso_contours, reeb_graph, shrink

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


def _run(benchmark, fn, rounds=3):
    return benchmark.pedantic(fn, rounds=rounds, iterations=1, warmup_rounds=0)


@pytest.mark.parametrize("size", ["10k", "50k", "200k"])
def test_contour_cpp(benchmark, size) -> None:
    mesh, f = _case(size)
    benchmark.group = f"contour-{size}"
    c = _run(benchmark, lambda: iso_contours(mesh, f, 0.3), rounds=5)
    assert c.n_polylines >= 1


def test_contour_twin(benchmark) -> None:
    mesh, f = _case("10k")
    benchmark.group = "contour-10k"
    _run(benchmark, lambda: ref.iso_contours_reference(mesh.vertices, mesh.faces, f, 0.3), 3)


@pytest.mark.parametrize("size", ["1k", "10k", "50k", "200k"])
def test_shrink_cpp(benchmark, size) -> None:
    mesh, f = _case(size)
    benchmark.group = f"shrink-{size}"
    _run(benchmark, lambda: shrink(mesh, f, iterations=1), rounds=3 if size != "200k" else 1)


def test_shrink_twin(benchmark) -> None:
    mesh, f = _case("1k")
    benchmark.group = "shrink-1k"
    _run(benchmark, lambda: ref.shrink_reference(mesh.vertices, mesh.faces, f, 1), rounds=1)


@pytest.mark.parametrize("size", ["1k", "10k", "50k", "200k"])
def test_reeb_cpp(benchmark, size) -> None:
    mesh, f = _case(size)
    benchmark.group = f"reeb-{size}"
    rg = _run(benchmark, lambda: reeb_graph(mesh, f))
    assert rg.betti_number == 0


def test_reeb_twin(benchmark) -> None:
    mesh, f = _case("1k")
    benchmark.group = "reeb-1k"
    _run(benchmark, lambda: ref.reeb_graph_reference(mesh.faces, f), rounds=1)


@pytest.mark.parametrize("size", ["10k", "50k", "200k"])
def test_whole_skeleton(benchmark, size) -> None:
    """Shrinking (2 rounds) + Reeb graph + simplification + embedding, field given."""
    mesh, f = _case(size)
    benchmark.group = f"skeleton-{size}"
    skel = _run(
        benchmark, lambda: extract_skeleton(mesh, field=f), rounds=3 if size != "200k" else 1
    )
    assert len(skel.ends) == 2
