"""The mesh gate: every bad input gives its documented error or warning, never a crash."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from spectralpose import InvalidMeshError, Mesh, MeshQualityWarning, mesh_report
from spectralpose.mesh import topology_numpy

OCTA_V = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float
)
OCTA_F = np.array(
    [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
)


def octahedron(shift=(0.0, 0.0, 0.0)):
    return OCTA_V + np.asarray(shift), OCTA_F.copy()


def test_clean_octahedron_passes_without_warnings():
    mesh = Mesh.from_arrays(*octahedron())
    assert mesh.n_vertices == 6 and mesh.n_faces == 8
    assert mesh.report.problems == ()
    assert mesh.vertices.dtype == np.float64 and mesh.faces.dtype == np.int64
    assert not mesh.vertices.flags.writeable and not mesh.faces.flags.writeable
    topo = mesh.topology
    assert (topo.euler_characteristic, topo.genus, topo.n_components) == (2, 0, 1)
    assert topo == topology_numpy(mesh.vertices, mesh.faces)


def test_vertex_order_preserved_and_duplicates_not_merged():
    v, f = octahedron()
    v = np.vstack([v, v[:1]])  # vertex 6 duplicates vertex 0's position
    f[f == 0] = 6  # ... and takes over its faces; vertex 0 is left unreferenced
    with pytest.warns(MeshQualityWarning, match="belong to no face"):
        mesh = Mesh.from_arrays(v, f)
    np.testing.assert_array_equal(mesh.vertices, v)
    np.testing.assert_array_equal(mesh.faces, f)


ERROR_ZOO = {
    "nan": (lambda v, f: (np.where(np.arange(18).reshape(6, 3) == 4, np.nan, v), f), "NaN"),
    "inf": (lambda v, f: (np.where(np.arange(18).reshape(6, 3) == 7, np.inf, v), f), "infinite"),
    "out_of_range": (lambda v, f: (v, np.where(f == 5, 6, f)), r"outside \[0, 6\)"),
    "negative": (lambda v, f: (v, np.where(f == 5, -1, f)), r"outside \[0, 6\)"),
    "float_faces": (lambda v, f: (v, f.astype(float)), "integer"),
    "repeated": (lambda v, f: (v, np.vstack([f, [[0, 0, 1]]])), "repeat a vertex"),
    "bad_vertex_shape": (lambda v, f: (v[:, :2], f), r"shape \(n, 3\)"),
    "bad_face_shape": (lambda v, f: (v, np.hstack([f, f[:, :1]])), r"shape \(m, 3\)"),
    "empty_faces": (lambda v, f: (v, np.zeros((0, 3), int)), "no faces"),
    "empty_vertices": (lambda v, f: (np.zeros((0, 3)), f), "no vertices"),
    "string_vertices": (lambda v, f: (v.astype(str), f), "real numbers"),
}


@pytest.mark.parametrize("case", sorted(ERROR_ZOO))
def test_error_zoo(case):
    make, pattern = ERROR_ZOO[case]
    v, f = make(*octahedron())
    with pytest.raises(InvalidMeshError, match=pattern):
        Mesh.from_arrays(v, f)
    report = mesh_report(v, f)
    assert not report.ok
    msg = report.errors[0].message
    assert msg.split(":")[0] in ("vertices", "faces")  # "<argument>: <what> (<observed>); <fix>"
    assert ";" in msg and "(" in msg


def test_zero_area_face_is_an_error():
    v, f = octahedron()
    v = np.vstack([v, [[0.5, 0.5, 0.0]]])  # on the segment between vertices 0 and 2
    f = np.vstack([f, [[0, 2, 6]]])
    with pytest.raises(InvalidMeshError, match="zero area"):
        Mesh.from_arrays(v, f)


def test_nonmanifold_edge_is_an_error():
    v, f = octahedron()
    v = np.vstack([v, [[0.0, 0.0, 3.0]]])
    f = np.vstack([f, [[0, 2, 6]]])  # a fin on edge (0, 2): three faces
    with pytest.raises(InvalidMeshError, match="shared by more than two faces"):
        Mesh.from_arrays(v, f)
    assert mesh_report(v, f).topology.n_nonmanifold_edges == 1


def test_all_problems_listed_at_once():
    v, f = octahedron()
    v[0, 0] = np.nan
    report = mesh_report(v, np.vstack([f, [[0, 0, 1]]]))
    assert {"nonfinite"} <= report.codes()
    v, f = octahedron()
    v = np.vstack([v, [[0.5, 0.5, 0.0]], [[0, 0, 3.0]], [[9, 9, 9]]])
    f = np.vstack([f, [[0, 2, 6]], [[0, 2, 7]], [[1, 1, 3]]])
    codes = mesh_report(v, f).codes()
    assert {"repeated_index", "zero_area", "unreferenced"} <= codes
    with pytest.raises(InvalidMeshError) as info:
        Mesh.from_arrays(v, f)
    assert "also:" in str(info.value)


def test_two_components_warn_and_split():
    v1, f1 = octahedron()
    v2, f2 = octahedron((5.0, 0.0, 0.0))
    v = np.vstack([v1, 2.0 * v2])  # second one larger
    f = np.vstack([f1, f2 + 6])
    with pytest.warns(MeshQualityWarning, match="2 connected components"):
        mesh = Mesh.from_arrays(v, f)
    comps = mesh.components()
    assert [c.mesh.n_vertices for c in comps] == [6, 6]
    big = mesh.largest_component()
    np.testing.assert_array_equal(big.vertex_index, np.arange(6, 12))
    np.testing.assert_array_equal(big.mesh.vertices, mesh.vertices[big.vertex_index])
    np.testing.assert_array_equal(big.vertex_index[big.mesh.faces], mesh.faces[big.face_index])
    assert comps[0].mesh.area == pytest.approx(4 * mesh.components()[1].mesh.area)
    assert mesh.topology.n_components == 2 and mesh.topology.euler_characteristic == 4


def test_unreferenced_vertex_warns():
    v, f = octahedron()
    with pytest.warns(MeshQualityWarning, match="belong to no face"):
        mesh = Mesh.from_arrays(np.vstack([v, [[3, 3, 3]]]), f)
    assert mesh.topology.n_unreferenced_vertices == 1
    assert mesh.largest_component().mesh.n_vertices == 6


def test_bowtie_vertex_warns():
    v1, f1 = octahedron()
    v2, f2 = octahedron((2.0, 0.0, 0.0))  # vertex 1 of the second touches vertex 0 of the first
    new_index = np.array([6, 0, 7, 8, 9, 10])  # its vertex 1 becomes vertex 0 of the first
    f2 = new_index[f2]
    v = np.vstack([v1, np.delete(v2, 1, axis=0)])
    f = np.vstack([f1, f2])
    with pytest.warns(MeshQualityWarning) as rec:
        Mesh.from_arrays(v, f)
    assert any("bow-tie" in str(w.message) for w in rec)
    assert topology_numpy(v, f).n_nonmanifold_vertices == 1


def test_inconsistent_orientation_warns():
    v, f = octahedron()
    f[0] = f[0, ::-1]
    with pytest.warns(MeshQualityWarning, match="orientation is inconsistent"):
        Mesh.from_arrays(v, f)


def test_open_surface_is_information_only():
    v, f = octahedron()
    mesh = Mesh.from_arrays(v, f[:-1])  # no warning
    assert mesh.report.codes() == {"boundary"}
    t = mesh.topology
    assert (t.n_boundary_loops, t.n_boundary_edges, t.euler_characteristic, t.genus) == (1, 3, 1, 0)


def test_zoo_in_subprocess_never_crashes():
    """A segfault in the gate or libigl would kill pytest; here it only fails this test."""
    code = textwrap.dedent(
        """
        import numpy as np, warnings
        from spectralpose import Mesh, InvalidMeshError, laplace_spectrum
        v = np.array([[1,0,0],[-1,0,0],[0,1,0],[0,-1,0],[0,0,1],[0,0,-1]], float)
        f = np.array([[0,2,4],[2,1,4],[1,3,4],[3,0,4],[2,0,5],[1,2,5],[3,1,5],[0,3,5]])
        bad = [np.where(f == 5, 6, f), np.where(f == 5, -7, f), f.astype(float),
               np.vstack([f, [[0, 0, 1]]]), np.vstack([f, [[2**40, 0, 1]]])]
        for fb in bad:
            try:
                laplace_spectrum(Mesh.from_arrays(v, fb), 3)
            except InvalidMeshError:
                pass
            else:
                raise SystemExit("accepted a bad mesh")
        print("ok")
        """
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


def test_main_component_policy():
    single = Mesh.from_arrays(*octahedron())
    assert single.main_component() is single
    v1, f1 = octahedron()
    v2, f2 = octahedron((5.0, 0.0, 0.0))
    with pytest.warns(MeshQualityWarning):
        two = Mesh.from_arrays(np.vstack([v1, 2.0 * v2]), np.vstack([f1, f2 + 6]))
    with pytest.warns(MeshQualityWarning, match=r"pose 3: 2 components; analysing the largest"):
        main = two.main_component(what="pose 3")
    np.testing.assert_array_equal(main.vertices, two.vertices[6:])
