"""The OpenMesh topology kernel against its NumPy twin on random meshes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spectralpose import _core
from spectralpose.mesh import topology_numpy
from spectralpose.mesh.topology import topology_native
from spectralpose.samples import icosphere, torus

BASES = {"sphere": icosphere(2), "torus": torus(12, 8)}


@settings(max_examples=60)
@given(
    base=st.sampled_from(sorted(BASES)),
    seed=st.integers(0, 2**31 - 1),
    keep=st.floats(0.3, 1.0),
    copies=st.integers(1, 3),
)
def test_native_equals_numpy_on_random_patches(base, seed, keep, copies):
    """Random face subsets (open patches, several components), permuted vertices and faces."""
    rng = np.random.default_rng(seed)
    mesh = BASES[base]
    vs, fs = [], []
    for c in range(copies):
        faces = mesh.faces[rng.random(mesh.n_faces) < keep]
        if faces.size == 0:
            faces = mesh.faces[:1]
        fs.append(faces + c * mesh.n_vertices)
        vs.append(mesh.vertices + [3.0 * c, 0, 0])
    v, f = np.vstack(vs), np.vstack(fs)
    used = np.unique(f)
    if rng.random() < 0.5:  # drop unreferenced vertices half of the time
        remap = np.full(v.shape[0], -1)
        remap[used] = np.arange(used.size)
        v, f = v[used], remap[f]
    perm = rng.permutation(v.shape[0])
    inv = np.argsort(perm)
    v, f = v[perm], inv[f][rng.permutation(f.shape[0])]
    native, twin = topology_native(v, f), topology_numpy(v, f)
    if twin.n_nonmanifold_vertices == 0:
        assert native == twin
    else:
        # at bow-tie vertices OpenMesh may refuse faces or chain boundary loops through the
        # vertex (a figure-8 counts once); the twin counts cycles. The rest must agree.
        for name in ("n_edges", "n_boundary_edges", "n_nonmanifold_edges", "n_vertices"):
            assert getattr(native, name) == getattr(twin, name)
        if native.n_rejected_faces == 0:
            assert native.n_components == twin.n_components
            assert native.n_nonmanifold_vertices == twin.n_nonmanifold_vertices


@settings(max_examples=60)
@given(
    n=st.integers(3, 12),
    faces=st.lists(st.tuples(*[st.integers(0, 11)] * 3), min_size=1, max_size=25),
)
def test_native_survives_triangle_soup(n, faces):
    """Arbitrary index triples: never a crash; OpenMesh-independent counts agree."""
    f = np.array(faces, dtype=np.int64) % n
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    if f.size == 0:
        return
    v = np.random.default_rng(0).random((n, 3))
    native, twin = topology_native(v, f), topology_numpy(v, f)
    for name in ("n_edges", "n_boundary_edges", "n_nonmanifold_edges", "n_vertices", "n_faces"):
        assert getattr(native, name) == getattr(twin, name)


@pytest.mark.parametrize(
    ("mesh", "euler", "genus", "loops"),
    [(icosphere(3), 2, 0, 0), (torus(24, 12), 0, 1, 0)],
)
def test_known_surfaces(mesh, euler, genus, loops):
    t = topology_native(mesh.vertices, mesh.faces)
    assert (t.euler_characteristic, t.genus, t.n_boundary_loops) == (euler, genus, loops)


def test_kernel_rejects_bad_arguments_with_value_error():
    v = np.zeros((3, 3))
    with pytest.raises(ValueError, match="outside"):
        _core.topology(v, np.array([[0, 1, 5]], dtype=np.int64))
    with pytest.raises(ValueError, match="outside"):
        _core.topology(v, np.array([[0, -1, 2]], dtype=np.int64))
    with pytest.raises(ValueError, match="shape"):
        _core.topology(v[:, :2], np.array([[0, 1, 2]], dtype=np.int64))
    with pytest.raises(ValueError, match="shape"):
        _core.topology(v, np.array([0, 1, 2], dtype=np.int64))
