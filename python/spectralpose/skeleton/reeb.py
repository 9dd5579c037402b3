"""Reeb graph of a per-vertex field on a triangulated surface (paper Section 6.1, after
Pascucci et al. 2007).

The C++ kernel sweeps the vertices in the order ``(f, index)`` (simulation of simplicity) and
tracks the level-set components between consecutive critical levels with a union-find over
(edge, segment) pieces; see ``cpp/src/reeb.cpp``. A vertex is critical when its link is not
exactly one run of lower and one run of upper neighbours (minimum, maximum, saddle, monkey
saddle, and their boundary forms). The first Betti number of the graph equals the genus of a
closed orientable surface; with boundary it lies between the genus and ``2 g + b - 1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from .._arrays import readonly
from ..mesh.gate import Mesh
from .isocontour import as_field, halfedges_of

__all__ = ["NODE_KINDS", "ReebGraph", "reeb_graph"]

#: Node kinds, indexed by the kernel's codes.
NODE_KINDS = ("min", "max", "saddle", "isolated")


@dataclass(frozen=True, eq=False)
class ReebGraph:
    """Reeb graph of ``field`` on a mesh.

    Attributes
    ----------
    field : (n,) float64 ndarray
    node_vertex : (k,) int64 ndarray
        The critical vertex of every node, in increasing ``(f, index)`` order.
    node_kind : (k,) str ndarray
        ``"min"``, ``"max"``, ``"saddle"`` (any critical vertex with lower and upper
        neighbours, boundary ones included) or ``"isolated"``.
    arcs : (a, 2) int64 ndarray
        ``(lower node, upper node)`` of every arc; parallel arcs are possible (a torus).
    arc_of_vertex : (n,) int64 ndarray
        The arc covering every regular vertex, ``-1`` at nodes.
    node_of_vertex : (n,) int64 ndarray
        The node of every critical vertex, ``-1`` elsewhere.
    node_loops : (k,) int64 ndarray
        Cycles hidden in a degenerate interior saddle: a monkey saddle of multiplicity ``mu``
        (``mu + 1`` lower runs) unfolds, under any Morse perturbation, into ``mu`` simple
        saddles; with ``d`` arcs at the node, ``(mu + 2 - d) / 2`` cycles of the unfolded graph
        collapse into it (one for a monkey saddle that keeps one contour). 0 elsewhere.
    n_pieces : int
        Work measure of the kernel (edge × critical-level pieces).
    """

    field: np.ndarray
    node_vertex: np.ndarray
    node_kind: np.ndarray
    arcs: np.ndarray
    arc_of_vertex: np.ndarray
    node_of_vertex: np.ndarray
    node_loops: np.ndarray
    n_pieces: int = 0

    @property
    def n_nodes(self) -> int:
        return int(self.node_vertex.shape[0])

    @property
    def n_arcs(self) -> int:
        return int(self.arcs.shape[0])

    @property
    def n_components(self) -> int:
        return nx.number_connected_components(self.to_networkx())

    @property
    def betti_number(self) -> int:
        """First Betti number of the Morse unfolding: ``arcs - nodes + components`` plus the
        cycles hidden in degenerate saddles (``node_loops``); the genus on a closed surface."""
        return self.n_arcs - self.n_nodes + self.n_components + int(self.node_loops.sum())

    def to_networkx(self) -> nx.MultiGraph:
        """Multigraph on node indices with ``vertex``/``kind``/``value`` node attributes and one
        edge per arc (key = arc index)."""
        g = nx.MultiGraph()
        for i, (v, k) in enumerate(zip(self.node_vertex, self.node_kind, strict=True)):
            g.add_node(i, vertex=int(v), kind=str(k), value=float(self.field[v]))
        for a, (lo, hi) in enumerate(self.arcs):
            g.add_edge(int(lo), int(hi), key=a)
        return g


def reeb_graph(mesh: Mesh, field: object) -> ReebGraph:
    """Reeb graph of a per-vertex field (C++ kernel over OpenMesh).

    Parameters
    ----------
    mesh : Mesh
        Oriented manifold surface (open or closed).
    field : (n,) float64 array_like

    Returns
    -------
    ReebGraph
        It depends only on the connectivity and the field (not on the positions), so the graph
        of the shrunk mesh of Section 6.1 is that of the mesh; the shrunk positions only embed it.
    """
    f = as_field(mesh, field)
    raw = halfedges_of(mesh).reeb_graph(f)
    kinds = np.array(NODE_KINDS)[np.asarray(raw["node_kind"], dtype=np.int64)]
    return ReebGraph(
        field=f,
        node_vertex=readonly(np.asarray(raw["node_vertex"], dtype=np.int64)),
        node_kind=readonly(kinds),
        arcs=readonly(np.asarray(raw["arcs"], dtype=np.int64).reshape(-1, 2)),
        arc_of_vertex=readonly(np.asarray(raw["arc_of_vertex"], dtype=np.int64)),
        node_of_vertex=readonly(np.asarray(raw["node_of_vertex"], dtype=np.int64)),
        node_loops=readonly(np.asarray(raw["node_loops"], dtype=np.int64)),
        n_pieces=int(raw["n_pieces"]),  # type: ignore[arg-type]
    )
