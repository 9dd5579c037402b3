"""C++ skeleton kernels against their NumPy/networkx twins (and libigl) on small random cases."""

from __future__ import annotations

import functools

import igl
import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spectralpose import samples
from spectralpose.skeleton import _reference as ref
from spectralpose.skeleton import iso_contours, reeb_graph, shrink

#: Crossings are computed by the same formula in both, so they agree to round-off.
TWIN_ATOL = 1e-12
#: "Every crossing interpolates to the level" (the issue's tolerance).
LEVEL_ATOL = 1e-12
#: Shrinking sums lengths in a different order: a few ulps of the coordinates.
SHRINK_ATOL = 1e-12
#: libigl computes its crossings with its own formula: agree to round-off of the coordinates.
IGL_ATOL = 1e-9


@functools.cache
def _mesh(name: str):
    return {
        "sphere": lambda: samples.icosphere(1),
        "torus": lambda: samples.torus(8, 6),
        "tube": lambda: samples.open_tube(8, 4),
        "plane": lambda: samples.plane(5),
        "capsule": lambda: samples.capsule(8, 2, 2),
    }[name]()


MESHES = st.sampled_from(["sphere", "torus", "tube", "plane", "capsule"])


@st.composite
def cases(draw):
    """A small mesh and a random field: continuous, with ties (rounded), or a height + noise."""
    mesh = _mesh(draw(MESHES))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(["normal", "ties", "height"]))
    if kind == "normal":
        f = rng.normal(size=mesh.n_vertices)
    elif kind == "ties":
        f = np.round(rng.normal(size=mesh.n_vertices) * 2) / 2
    else:
        direction = rng.normal(size=3)
        f = mesh.vertices @ direction + 0.05 * rng.normal(size=mesh.n_vertices)
    return mesh, f, kind


def _kernel_signature(rg, rank):
    g = nx.Graph()
    kept, members = set(), {}
    down = np.bincount(rg.arcs[:, 1], minlength=rg.n_nodes)
    up = np.bincount(rg.arcs[:, 0], minlength=rg.n_nodes)
    for i, v in enumerate(rg.node_vertex):
        g.add_node(("n", i))
        members["n", i] = [int(v)]
        if not (down[i] == 1 and up[i] == 1):
            kept.add(("n", i))
    for j, (lo, hi) in enumerate(rg.arcs):
        g.add_edge(("n", int(lo)), ("a", j))
        g.add_edge(("a", j), ("n", int(hi)))
        members["a", j] = np.flatnonzero(rg.arc_of_vertex == j).tolist()
    return ref.reeb_signature(g, kept, members, rank)


@settings(max_examples=40)
@given(cases(), st.floats(0.05, 0.95))
def test_iso_contours_match_twin(case, q) -> None:
    mesh, f, _ = case
    level = float(np.quantile(f, q))
    c = iso_contours(mesh, f, level)
    edges, t, points, offsets, closed = ref.iso_contours_reference(
        mesh.vertices, mesh.faces, f, level
    )
    np.testing.assert_array_equal(c.edges, edges)
    np.testing.assert_array_equal(c.offsets, offsets)
    np.testing.assert_array_equal(c.closed, closed)
    np.testing.assert_allclose(c.t, t, rtol=0, atol=TWIN_ATOL)
    np.testing.assert_allclose(c.points, points, rtol=0, atol=TWIN_ATOL)
    # every crossing interpolates to the level and lies on (below, above] of its edge
    fa, fb = f[c.edges[:, 0]], f[c.edges[:, 1]]
    np.testing.assert_allclose(fa + c.t * (fb - fa), level, rtol=0, atol=LEVEL_ATOL)
    assert np.all(fa < level) and np.all(fb >= level)
    assert np.all((c.t > 0) & (c.t <= 1))
    # loops only on closed surfaces
    if mesh.topology.closed:
        assert c.closed.all()


@settings(max_examples=30)
@given(cases(), st.floats(0.05, 0.95))
def test_iso_contours_match_libigl(case, q) -> None:
    mesh, f, kind = case
    if kind == "ties":
        f = f + 1e-3 * np.arange(f.size) / f.size  # libigl has its own rule at the level
    level = float(np.quantile(f, q)) + 1e-7  # off every vertex value
    c = iso_contours(mesh, f, level)
    iv, ie, _ = igl.isolines(mesh.vertices, mesh.faces, f, np.array([level]))
    assert ie.shape[0] == c.points.shape[0] - int(np.count_nonzero(~c.closed))
    np.testing.assert_allclose(
        np.linalg.norm(iv[ie[:, 0]] - iv[ie[:, 1]], axis=1).sum(),
        c.lengths.sum(),
        rtol=0,
        atol=IGL_ATOL,
    )
    mine = np.unique(np.round(c.points, 9), axis=0)
    theirs = np.unique(np.round(iv[np.unique(ie)], 9), axis=0)
    np.testing.assert_allclose(mine, theirs, rtol=0, atol=IGL_ATOL)


@settings(max_examples=15)
@given(cases(), st.integers(0, 2))
def test_shrink_matches_twin(case, iterations) -> None:
    mesh, f, _ = case
    got = shrink(mesh, f, iterations=iterations)
    want = ref.shrink_reference(mesh.vertices, mesh.faces, f, iterations)
    np.testing.assert_allclose(got, want, rtol=0, atol=SHRINK_ATOL)


@settings(max_examples=25)
@given(cases())
def test_reeb_graph_matches_twin(case) -> None:
    mesh, f, _ = case
    rg = reeb_graph(mesh, f)
    g = ref.reeb_graph_reference(mesh.faces, f)
    _, rank = ref._vertex_order(f)
    kept = {x for x in g.nodes if x[0] == "v" and (g.nodes[x]["down"], g.nodes[x]["up"]) != (1, 1)}
    members = {x: [x[1]] for x in g.nodes if x[0] == "v"}
    assert _kernel_signature(rg, rank) == ref.reeb_signature(g, kept, members, rank)
    loops = ref.node_loops_reference(mesh.faces, f, g)
    got = {int(rg.node_vertex[i]): int(k) for i, k in enumerate(rg.node_loops) if k}
    assert got == loops
    # every vertex is a node or on exactly one arc
    assert np.all((rg.arc_of_vertex >= 0) != (rg.node_of_vertex >= 0))
    # arcs go up
    assert np.all(rank[rg.node_vertex[rg.arcs[:, 0]]] < rank[rg.node_vertex[rg.arcs[:, 1]]])
    if mesh.topology.closed:
        assert rg.betti_number == mesh.topology.genus


@pytest.mark.parametrize("resolution", [12, 16])
@settings(max_examples=10)
@given(seed=st.integers(0, 2**31 - 1))
def test_reeb_cycles_equal_genus_on_the_double_torus(resolution, seed) -> None:
    mesh = samples.double_torus(resolution)
    f = np.random.default_rng(seed).normal(size=mesh.n_vertices)
    assert reeb_graph(mesh, f).betti_number == 2
