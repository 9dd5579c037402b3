"""mesh.repair: the documented repair for files the gate refuses as non-manifold."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from spectralpose import InvalidMeshError, Mesh, MeshQualityWarning
from spectralpose.mesh.repair import load_manifold_mesh, manifold_faces
from spectralpose.samples import icosphere


def flapped() -> tuple[np.ndarray, np.ndarray]:
    """A sphere with a third face on one of its edges (a new vertex off the surface)."""
    s = icosphere(2)
    a, b = s.faces[0, 0], s.faces[0, 1]
    v = np.vstack([s.vertices, [[2.0, 0.0, 0.0]]])
    f = np.vstack([s.faces, [[a, b, s.n_vertices]]])
    return v, f


def test_the_gate_refuses_and_the_repair_drops_the_faces_of_the_edge():
    v, f = flapped()
    with pytest.raises(InvalidMeshError, match="non-manifold"):
        Mesh.from_arrays(v, f)
    v2, f2, kept = manifold_faces(v, f)
    # the faces around the edge's two ends go (the flap is a second fan there), the rest stay
    assert f.shape[0] - 12 <= f2.shape[0] < f.shape[0] - 3
    assert v.shape[0] - 1 not in kept  # the flap's own vertex is gone
    np.testing.assert_array_equal(v2, v[kept])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        mesh = Mesh.from_arrays(v2, f2)  # accepted: a sphere with a hole
    assert mesh.topology.n_nonmanifold_edges == 0 == mesh.topology.n_nonmanifold_vertices
    assert mesh.n_vertices == kept.size


def test_bow_ties_are_dropped_too():
    s = icosphere(1)
    # a second sphere touching the first at one vertex: vertex 0 joins two fans
    other = s.vertices * 0.5 + (s.vertices[0] * 1.5)
    v = np.vstack([s.vertices, other])
    f2 = s.faces + s.n_vertices
    f2[f2 == s.n_vertices] = 0  # share the vertex
    f = np.vstack([s.faces, f2])
    v_r, f_r, _ = manifold_faces(v, f)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        report = Mesh.from_arrays(v_r, f_r).topology
    assert report.n_nonmanifold_vertices == 0 and report.n_nonmanifold_edges == 0


def test_load_manifold_mesh_reads_and_repairs_a_file(tmp_path):
    v, f = flapped()
    path = tmp_path / "flap.obj"
    lines = [f"v {x} {y} {z}" for x, y, z in v] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f]
    path.write_text("\n".join(lines) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        mesh, kept = load_manifold_mesh(path)
    assert mesh.name == "flap" and kept.size == mesh.n_vertices < v.shape[0]
