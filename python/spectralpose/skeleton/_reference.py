"""Slow, obviously correct NumPy / networkx twins of the C++ skeleton kernels.

Used by the property tests (``tests/property/test_skeleton_twins.py``) and timed beside the
kernels in ``benchmarks/bench_skeleton.py``. They follow the same conventions (see
:mod:`spectralpose.skeleton.isocontour`) by the most direct route: Python loops over faces,
half-ranks and vertices, networkx for connectivity.
"""

from __future__ import annotations

from collections.abc import Hashable

import networkx as nx
import numpy as np

__all__ = [
    "iso_contours_reference",
    "node_loops_reference",
    "reeb_graph_reference",
    "reeb_signature",
    "shrink_reference",
]


def _vertex_order(field: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    order = np.lexsort((np.arange(field.size), field))
    rank = np.empty_like(order)
    rank[order] = np.arange(field.size)
    return order, rank


def iso_contours_reference(
    vertices: np.ndarray, faces: np.ndarray, field: np.ndarray, level: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Twin of :func:`spectralpose.skeleton.iso_contours`: ``(edges, t, points, offsets,
    closed)`` with the same canonical polyline order."""
    above = field >= level
    succ: dict[tuple[int, int], tuple[int, int]] = {}
    for face in faces:
        up = down = None
        for j in range(3):
            u, w = int(face[j]), int(face[(j + 1) % 3])
            if not above[u] and above[w]:
                up = (u, w)
            elif above[u] and not above[w]:
                down = (w, u)  # stored as (below, above)
        if up is not None and down is not None:
            succ[up] = down
    has_pred = set(succ.values())
    starts = sorted(set(succ) - has_pred)  # chains enter from the boundary
    polylines: list[tuple[list[tuple[int, int]], bool]] = []
    seen: set[tuple[int, int]] = set()
    for s in starts:
        line = [s]
        while line[-1] in succ:
            line.append(succ[line[-1]])
        seen.update(line)
        polylines.append((line, False))
    for s in sorted(set(succ) - seen):
        if s in seen:
            continue
        line = [s]
        while succ[line[-1]] != s:
            line.append(succ[line[-1]])
        seen.update(line)
        k = line.index(min(line))
        polylines.append((line[k:] + line[:k], True))
    polylines.sort(key=lambda p: min(p[0]))
    edges = np.array([e for line, _ in polylines for e in line], dtype=np.int64).reshape(-1, 2)
    fa, fb = field[edges[:, 0]], field[edges[:, 1]]
    t = (level - fa) / (fb - fa) if edges.size else np.zeros(0)
    points = (1 - t)[:, None] * vertices[edges[:, 0]] + t[:, None] * vertices[edges[:, 1]]
    points = vertices[edges[:, 0]] + t[:, None] * (vertices[edges[:, 1]] - vertices[edges[:, 0]])
    offsets = np.concatenate([[0], np.cumsum([len(line) for line, _ in polylines])]).astype(
        np.int64
    )
    closed = np.array([c for _, c in polylines], dtype=bool)
    return edges, t, points, offsets, closed


def shrink_reference(
    vertices: np.ndarray, faces: np.ndarray, field: np.ndarray, iterations: int
) -> np.ndarray:
    """Twin of :func:`spectralpose.skeleton.shrink`: traces every vertex's contour from scratch."""
    _, rank = _vertex_order(field)
    x = np.array(vertices, dtype=np.float64)
    for _ in range(iterations):
        y = x.copy()
        for v in range(field.size):
            above = rank >= rank[v]

            def crossing(a: int, b: int, v: int = v, x: np.ndarray = x) -> np.ndarray:
                df = field[b] - field[a]
                t = (field[v] - field[a]) / df if df > 0 else 0.5
                t = min(max(t, 0.0), 1.0)
                return x[a] + t * (x[b] - x[a])

            g = nx.Graph()
            segments = []
            for face in faces:
                cut = []
                for j in range(3):
                    a, b = int(face[j]), int(face[(j + 1) % 3])
                    if above[a] != above[b]:
                        cut.append((a, b) if not above[a] else (b, a))
                if cut:
                    g.add_edge(cut[0], cut[1])
                    segments.append(cut)
            touching = {n for n in g.nodes if n[1] == v}
            keep: set[Hashable] = set()
            for comp in nx.connected_components(g):
                if comp & touching:
                    keep |= comp
            total, acc = 0.0, np.zeros(3)
            for e0, e1 in segments:
                if e0 in keep:
                    p, q = crossing(*e0), crossing(*e1)
                    w = float(np.linalg.norm(q - p))
                    total += w
                    acc += w * 0.5 * (p + q)
            if total > 0:
                y[v] = acc / total
        x = y
    return x


def reeb_graph_reference(faces: np.ndarray, field: np.ndarray) -> nx.Graph:
    """Subdivided Reeb graph by brute force: one node per contour component at every half-rank.

    Nodes are ``("v", vertex)`` and ``("c", s, component)``; the contour at half-rank ``s``
    (between the vertices of rank ``s`` and ``s + 1``) crosses the edges ``(a, b)`` with
    ``rank[a] <= s < rank[b]``. A contour touching the vertex of rank ``s`` (resp. ``s + 1``)
    joins it; one that does not touch the vertex of rank ``s + 1`` continues as the contour of
    half-rank ``s + 1`` that holds the same edges. Vertex nodes carry ``down``/``up``: the
    number of contours they join below and above.
    """
    order, rank = _vertex_order(field)
    n = field.size
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    edges = np.unique(e, axis=0)
    lo = np.minimum(rank[edges[:, 0]], rank[edges[:, 1]])
    hi = np.maximum(rank[edges[:, 0]], rank[edges[:, 1]])
    edge_id: dict[tuple[int, ...], int] = {(int(a), int(b)): i for i, (a, b) in enumerate(edges)}
    face_edges = np.array(
        [
            [edge_id[tuple(sorted((int(f[j]), int(f[(j + 1) % 3]))))] for j in range(3)]
            for f in faces
        ]
    ).reshape(-1, 3)
    g = nx.Graph()
    g.add_nodes_from(("v", int(v)) for v in range(n))
    comp_of: list[dict[int, int]] = []
    for s in range(n - 1):
        active = (lo <= s) & (s < hi)
        h = nx.Graph()
        h.add_nodes_from(np.flatnonzero(active).tolist())
        for fe in face_edges:
            act = [int(x) for x in fe if active[x]]
            if len(act) == 2:
                h.add_edge(act[0], act[1])
        label = {}
        for cid, comp in enumerate(nx.connected_components(h)):
            for x in comp:
                label[x] = cid
        comp_of.append(label)
    for s in range(n - 1):
        below, above = int(order[s]), int(order[s + 1])
        label = comp_of[s]
        touches_above = set()
        for x, cid in label.items():
            a, b = edges[x]
            if below in (a, b):
                g.add_edge(("v", below), ("c", s, cid))
            if above in (a, b):
                g.add_edge(("c", s, cid), ("v", above))
                touches_above.add(cid)
        if s + 1 < n - 1:
            for x, cid in label.items():
                if cid not in touches_above and x in comp_of[s + 1]:
                    g.add_edge(("c", s, cid), ("c", s + 1, comp_of[s + 1][x]))
    for v in range(n):
        nbrs = list(g.neighbors(("v", v)))
        g.nodes["v", v]["down"] = sum(1 for c in nbrs if c[1] == rank[v] - 1)
        g.nodes["v", v]["up"] = sum(1 for c in nbrs if c[1] == rank[v])
    return g


def reeb_signature(
    g: nx.Graph, kept: set[Hashable], vertex_of: dict[Hashable, list[int]], rank: np.ndarray
) -> tuple[tuple[int, ...], tuple[tuple[int, int], ...], frozenset[frozenset[int]]]:
    """Comparable form of a subdivided Reeb graph.

    ``kept`` are the node keys that stay nodes (critical vertices that are not one-down-one-up),
    ``vertex_of`` maps node keys to the mesh vertices they stand for. Everything else is
    contracted into arcs. Returns the kept vertices (sorted), the sorted multiset of arcs as
    ``(lower vertex, upper vertex)`` and the partition of the other vertices into arcs.
    """
    kept_vertex = {k: vertex_of[k][0] for k in kept}
    rest = g.subgraph([x for x in g.nodes if x not in kept])
    arcs = []
    parts = []
    for comp in nx.connected_components(rest):
        ends = [kept_vertex[y] for x in comp for y in g.neighbors(x) if y in kept]
        if len(ends) != 2:
            raise AssertionError(f"contracted arc with {len(ends)} ends")
        a, b = sorted(ends, key=lambda v: rank[v])
        arcs.append((a, b))
        parts.append(frozenset(v for x in comp for v in vertex_of.get(x, [])))
    # arcs joining two kept nodes directly (no interior node)
    for x, y in g.edges:
        if x in kept and y in kept:
            a, b = sorted((kept_vertex[x], kept_vertex[y]), key=lambda v: rank[v])
            arcs.append((a, b))
            parts.append(frozenset())
    return (
        tuple(sorted(kept_vertex.values())),
        tuple(sorted(arcs)),
        frozenset(p for p in parts if p),
    )


def node_loops_reference(faces: np.ndarray, field: np.ndarray, g: nx.Graph) -> dict[int, int]:
    """Cycles hidden in degenerate interior saddles (twin of ``ReebGraph.node_loops``), from
    the link of every interior vertex walked face by face and the contour counts of ``g``
    (:func:`reeb_graph_reference`). Only vertices with a non-zero count are listed."""
    _, rank = _vertex_order(field)
    nxt: dict[int, dict[int, int]] = {}
    for f in faces:
        for j in range(3):
            v, a, b = int(f[j]), int(f[(j + 1) % 3]), int(f[(j + 2) % 3])
            nxt.setdefault(v, {})[a] = b
    out = {}
    for v, link in nxt.items():
        if set(link) != set(link.values()):
            continue  # boundary vertex
        ring = [next(iter(link))]
        while link[ring[-1]] != ring[0]:
            ring.append(link[ring[-1]])
        low = [rank[u] < rank[v] for u in ring]
        runs = sum(1 for k in range(len(low)) if low[k] and not low[k - 1])
        mu = runs - 1
        if mu > 1:
            d = g.nodes["v", v]["down"] + g.nodes["v", v]["up"]
            loops = max(0, (mu + 2 - d) // 2)
            if loops:
                out[v] = loops
    return out
