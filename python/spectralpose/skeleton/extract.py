"""The skeleton of a mesh: field → iso-contour shrinking → Reeb graph → pruning → embedding
(paper Section 6.1, with a better default field than the paper's single eigenfunction).

Default field. The paper uses the first non-trivial eigenfunction (the Fiedler vector). Its Reeb
graph loses every limb that lies across the Fiedler direction (NOTES.md: the arms of an upright
character, cheburashka's arms), because a limb that is not a monotone branch of the field is no
branch of its Reeb graph. The default here is the *biharmonic distance* (Lipman et al. 2010)
from one extreme of the Fiedler vector, computed from the same spectrum:

    d_B(x, s)² = Σ_{i ≥ 1} (φ_i(x) − φ_i(s))² / λ_i²   (truncated at the spectrum's k)

Like a geodesic distance from a limb tip it increases along every protrusion, so each limb ends
in a maximum (one leaf per limb) whatever its direction; unlike a geodesic distance it is smooth
and globally shaped, so it has few spurious critical points. The default (``"auto"``) builds
the skeleton of the distance from the Fiedler extreme and of the distance from the centre (the
vertex whose larger distance to both Fiedler extremes is smallest; its own leaf, a spur to the
surface, is dropped) and keeps the second only when it finds new limbs: more ends than the first,
the extra ones farther than :data:`NEW_LIMB_DISTANCE` from every end of the first. A short limb
next to the extreme (cheburashka's arms and second foot, whose source is an ear tip) spans too
little of the first field and is pruned, while the centre's contours bend the skeleton where
they wrap around the source (arm: CD-J2J 0.078 vs 0.037) and split a tip into fingers that the
first field prunes (libigl arm: 4 ends, all within 0.04 of the first field's hand end: not new).
``field="fiedler"`` gives the paper's choice; any (n,) array can be passed.
"""

from __future__ import annotations

import itertools
import json
import logging
import warnings
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from functools import cached_property
from pathlib import Path
from typing import Literal

import networkx as nx
import numpy as np
from scipy.spatial import cKDTree

from .._arrays import readonly
from .._files import savez_atomic
from ..errors import MeshQualityWarning, SpectralPoseError
from ..mesh.gate import Mesh
from ..spectral.spectrum import Spectrum, laplace_spectrum
from .isocontour import as_field, halfedges_of
from .reeb import ReebGraph, reeb_graph
from .shrink import shrink

__all__ = [
    "DEFAULT_CENTRE_PRUNE",
    "DEFAULT_PRUNE",
    "DEFAULT_SPACING",
    "Skeleton",
    "SkeletonError",
    "extract_skeleton",
    "skeleton_field",
]

log = logging.getLogger(__name__)

FieldName = Literal["auto", "biharmonic-centre", "biharmonic-extreme", "fiedler"]

#: Leaf branches whose persistence (field span from the leaf to its junction, over the field's
#: range) is below this are pruned: it removes bumps, fillets and the boundary spur next to a
#: rim source while keeping the limbs (benchmarks/RESULTS.md, "Skeleton", "Skeleton defaults").
DEFAULT_PRUNE = 0.05

#: The default prune of the centre field (``prune=None`` with ``"biharmonic-centre"``, also
#: inside ``"auto"``): lower than :data:`DEFAULT_PRUNE` because the centre field's shortest
#: real limbs (stub feet) have a persistence near 0.05 while its spurious leaves (bumps) stay
#: far below. Figures: benchmarks/RESULTS.md, "Skeleton", "Skeleton defaults".
DEFAULT_CENTRE_PRUNE = 0.04

#: The centre field's skeleton replaces the extreme field's only when its extra ends lie farther
#: than this (fraction of the bounding-box diagonal) from every end of the extreme field's
#: skeleton: new limbs, not a tip split into fingers (benchmarks/RESULTS.md, "Skeleton
#: defaults").
NEW_LIMB_DISTANCE = 0.1

#: Spacing of the samples along each arc, as a fraction of the bounding-box diagonal.
DEFAULT_SPACING = 0.025

#: Eigenpairs computed for the default field when no spectrum is given (biharmonic weights fall
#: as 1/λ², so 40 terms leave a relative truncation error well below the sample spacing).
DEFAULT_K = 40

#: Fine bins per arc used to estimate its embedded length.
_FINE_BINS = 32


class SkeletonError(SpectralPoseError, ValueError):
    """A skeleton cannot be built from the given mesh and field."""


def _fiedler_extreme(spectrum: Spectrum) -> int:
    return int(np.argmax(spectrum.eigenvectors[:, 1]))


def skeleton_field(
    mesh: Mesh,
    *,
    spectrum: Spectrum | None = None,
    kind: Literal["biharmonic-centre", "biharmonic-extreme", "fiedler"] = "biharmonic-extreme",
) -> np.ndarray:
    """A skeleton field of a (connected) mesh, (n,) float64.

    ``"biharmonic-extreme"``: biharmonic distance from the vertex where the Fiedler vector is
    largest (module docstring). ``"biharmonic-centre"``: biharmonic distance from the centre,
    the vertex whose larger distance to the two Fiedler extremes is smallest.
    ``"fiedler"``: the Fiedler vector itself (paper Section 6.1).
    """
    if kind not in ("biharmonic-centre", "biharmonic-extreme", "fiedler"):
        raise ValueError(
            f"field: unknown field kind {kind!r}; pass 'auto', 'biharmonic-centre', "
            "'biharmonic-extreme' or 'fiedler'"
        )
    if spectrum is None:
        spectrum = laplace_spectrum(mesh, min(DEFAULT_K, mesh.n_vertices - 1))
    if spectrum.n_vertices != mesh.n_vertices:
        raise ValueError(
            f"spectrum: computed for {spectrum.n_vertices} vertices, the mesh has "
            f"{mesh.n_vertices}; pass the spectrum of this mesh (or of its largest component)"
        )
    if spectrum.k < 2:
        raise ValueError(f"spectrum: needs k >= 2 eigenpairs (got {spectrum.k})")
    phi = spectrum.eigenvectors[:, spectrum.n_zero :]
    lam = spectrum.eigenvalues[spectrum.n_zero :]
    if phi.shape[1] == 0:
        raise SkeletonError("spectrum: no non-zero eigenvalue; pass a spectrum with larger k")
    if kind == "fiedler":
        return np.array(phi[:, 0])

    def distance(s: int) -> np.ndarray:
        return np.sqrt((((phi - phi[s]) / lam) ** 2).sum(axis=1))

    d_max, d_min = distance(int(np.argmax(phi[:, 0]))), distance(int(np.argmin(phi[:, 0])))
    if kind == "biharmonic-extreme":
        return d_max
    # the centre: the vertex whose larger distance to the two Fiedler extremes is smallest
    centre = int(np.argmin(np.maximum(d_max, d_min) + 1e-12 * np.abs(d_max - d_min)))
    return distance(centre)


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A curve skeleton embedded inside a mesh.

    Attributes
    ----------
    nodes : (j, 3) float64 ndarray
        Node positions (Reeb nodes at contour centroids, and samples along the arcs).
    edges : (e, 2) int64 ndarray
        Pairs of node indices, lower field value first.
    node_of_vertex : (n,) int64 ndarray
        The node each mesh vertex belongs to (its contour's sample; for a vertex of a pruned
        branch beyond the field range of the arc it joined, the arc's nearest node); ``-1`` for
        vertices outside the component the skeleton was built on.
    node_kind : (j,) str ndarray
        ``"end"`` (degree 1), ``"branch"`` (degree >= 3) or ``"regular"``.
    node_value : (j,) float64 ndarray
        Field value of every node.
    field : (n,) float64 ndarray
        The field on the mesh (NaN outside the component).
    shrunk : (n, 3) float64 ndarray
        The shrunk mesh vertices (NaN outside the component).
    info : dict
        Parameters and counts (field kind, prune, critical points before/after pruning, ...).
    """

    nodes: np.ndarray
    edges: np.ndarray
    node_of_vertex: np.ndarray
    node_kind: np.ndarray
    node_value: np.ndarray
    field: np.ndarray
    shrunk: np.ndarray
    info: dict = dataclass_field(default_factory=dict, repr=False)

    @property
    def n_nodes(self) -> int:
        return int(self.nodes.shape[0])

    @cached_property
    def graph(self) -> nx.Graph:
        """networkx Graph with ``pos`` (3,), ``kind`` and ``value`` on every node and ``length``
        on every edge."""
        g = nx.Graph()
        for i in range(self.n_nodes):
            g.add_node(
                i,
                pos=self.nodes[i].copy(),
                kind=str(self.node_kind[i]),
                value=float(self.node_value[i]),
            )
        for a, b in self.edges:
            g.add_edge(int(a), int(b), length=float(np.linalg.norm(self.nodes[a] - self.nodes[b])))
        return g

    @property
    def ends(self) -> np.ndarray:
        """(l,) int64 indices of the end nodes (leaves)."""
        return np.flatnonzero(self.node_kind == "end")

    @property
    def branches(self) -> np.ndarray:
        """(b,) int64 indices of the branch nodes."""
        return np.flatnonzero(self.node_kind == "branch")

    @property
    def n_cycles(self) -> int:
        g = self.graph
        return g.number_of_edges() - g.number_of_nodes() + nx.number_connected_components(g)

    # --- export -----------------------------------------------------------------------------
    def to_json(self) -> str:
        """Nodes (positions, kinds, values), edges and info as a JSON document."""
        return json.dumps(
            {
                "nodes": self.nodes.tolist(),
                "node_kind": self.node_kind.tolist(),
                "node_value": self.node_value.tolist(),
                "edges": self.edges.tolist(),
                "info": self.info,
            }
        )

    def to_obj(self, path: str | Path) -> Path:
        """Write the skeleton as an OBJ polyline (``v`` per node, ``l`` per edge)."""
        from ..mesh.io import save_polyline

        return save_polyline(path, self.nodes, self.edges, comment="spectralpose skeleton")

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` (arrays) with ``info`` as JSON inside; no pickle."""
        return savez_atomic(
            path,
            nodes=self.nodes,
            edges=self.edges,
            node_of_vertex=self.node_of_vertex,
            node_kind=self.node_kind.astype("U8"),
            node_value=self.node_value,
            field=self.field,
            shrunk=self.shrunk,
            info=np.array(json.dumps(self.info, sort_keys=True)),
        )

    @classmethod
    def load(cls, path: str | Path) -> Skeleton:
        with np.load(Path(path), allow_pickle=False) as d:
            return cls(
                readonly(d["nodes"]),
                readonly(d["edges"]),
                readonly(d["node_of_vertex"]),
                readonly(d["node_kind"]),
                readonly(d["node_value"]),
                readonly(d["field"]),
                readonly(d["shrunk"]),
                json.loads(str(d["info"])),
            )


# --- Reeb graph simplification ---------------------------------------------------------------


@dataclass
class _Arc:
    lo: int  # Reeb node index
    hi: int
    vertices: list[np.ndarray]


def _simplify(
    rg: ReebGraph, prune: float, drop_source: bool
) -> tuple[dict[int, _Arc], dict[int, list[np.ndarray]], int]:
    """Contract pass-through nodes and prune short leaf branches by persistence.

    Returns the arcs (by id), the extra vertices absorbed by each surviving node and the number
    of pruned branches.
    """
    f = rg.field
    value = f[rg.node_vertex]
    span = float(f.max() - f.min()) or 1.0
    order = np.argsort(rg.arc_of_vertex, kind="stable")
    counts = np.bincount(rg.arc_of_vertex[rg.arc_of_vertex >= 0], minlength=rg.n_arcs)
    start = int(np.count_nonzero(rg.arc_of_vertex < 0))  # the nodes sort first
    chunks = np.split(order[start:], np.cumsum(counts)[:-1]) if rg.n_arcs else []
    arcs = {a: _Arc(int(lo), int(hi), [chunks[a]]) for a, (lo, hi) in enumerate(rg.arcs)}
    absorbed: dict[int, list[np.ndarray]] = {
        i: [np.array([v])] for i, v in enumerate(rg.node_vertex)
    }
    incident: dict[int, set[int]] = {i: set() for i in range(rg.n_nodes)}
    for a, arc in arcs.items():
        incident[arc.lo].add(a)
        incident[arc.hi].add(a)
    next_id = rg.n_arcs

    def contract(node: int) -> None:
        nonlocal next_id
        inc = incident[node]
        if len(inc) != 2:
            return
        a, b = sorted(inc)
        arc_a, arc_b = arcs[a], arcs[b]
        ends_a = {arc_a.lo, arc_a.hi} - {node}
        ends_b = {arc_b.lo, arc_b.hi} - {node}
        if not ends_a or not ends_b:  # a loop arc: keep the node
            return
        ea, eb = ends_a.pop(), ends_b.pop()
        if ea == eb:  # two parallel arcs: contracting would leave a self-loop
            return
        lo, hi = (ea, eb) if value[ea] <= value[eb] else (eb, ea)
        merged = _Arc(lo, hi, arc_a.vertices + absorbed.pop(node) + arc_b.vertices)
        del arcs[a], arcs[b]
        incident.pop(node)
        for end, old in ((ea, a), (eb, b)):
            incident[end].discard(old)
        arcs[next_id] = merged
        incident[lo].add(next_id)
        incident[hi].add(next_id)
        next_id += 1

    for node in range(rg.n_nodes):
        if node in incident:
            contract(node)
    pruned = 0
    source = 0  # node 0 is the global minimum (nodes are in increasing field order)
    while True:
        best, best_p = None, np.inf
        if drop_source and source in incident and len(incident[source]) == 1:
            (a,) = incident[source]
            other = arcs[a].hi if arcs[a].lo == source else arcs[a].lo
            if len(incident[other]) >= 3:
                best, best_p = a, -1.0  # the distance field's source: a spur to the surface
        for a, arc in arcs.items():
            deg_lo, deg_hi = len(incident[arc.lo]), len(incident[arc.hi])
            if (deg_lo == 1) == (deg_hi == 1):
                continue  # not a leaf branch (or the whole graph is one arc)
            p = abs(value[arc.hi] - value[arc.lo]) / span
            if p < best_p:
                best, best_p = a, p
        if best is None or best_p >= prune:
            break
        arc = arcs.pop(best)
        leaf, keep = (arc.lo, arc.hi) if len(incident[arc.lo]) == 1 else (arc.hi, arc.lo)
        absorbed[keep] += arc.vertices + absorbed.pop(leaf)
        incident.pop(leaf)
        incident[keep].discard(best)
        pruned += 1
        contract(keep)
    return arcs, absorbed, pruned


def _group_mean(labels: np.ndarray, x: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    counts = np.bincount(labels, minlength=n).astype(np.float64)
    sums = np.stack([np.bincount(labels, weights=x[:, d], minlength=n) for d in range(3)], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return sums / counts[:, None], counts


def extract_skeleton(
    mesh: Mesh,
    *,
    field: np.ndarray | FieldName | None = None,
    spectrum: Spectrum | None = None,
    iterations: int = 2,
    prune: float | None = None,
    spacing: float = DEFAULT_SPACING,
) -> Skeleton:
    """Curve skeleton of a mesh (paper Section 6.1).

    Steps: the field (default: biharmonic distance from a Fiedler extreme, module docstring);
    iso-contour shrinking (every vertex to its contour's centroid, ``iterations`` rounds); the
    Reeb graph of the field; contraction of pass-through nodes and persistence pruning of leaf
    branches; samples every ``spacing`` along each arc at the centroids of the shrunk vertices
    in the arc's field bins. The vertices of a pruned branch whose values lie beyond the arc
    it joined (the centre field's source spur) make no sample: the arc's gaps are filled with
    evenly spaced nodes and each such vertex joins the nearest node of the arc.

    Parameters
    ----------
    mesh : Mesh
        A surface, open or closed. With several components the largest (by area) is used and a
        ``MeshQualityWarning`` is issued; the other vertices get ``node_of_vertex == -1``.
    field : (n,) float64 array_like, {"auto", "biharmonic-centre", "biharmonic-extreme", \
"fiedler"} or None, default None
        A per-vertex field or the kind of default field (None: ``"auto"``, module docstring).
    spectrum : Spectrum, optional
        Spectrum of the mesh (or of its largest component) for the default fields; computed
        with k = 40 when missing.
    iterations : int, default 2
        Shrinking rounds.
    prune : float, optional
        Leaf branches with persistence (field span over the field range) below this are removed;
        0 keeps every branch. None: :data:`DEFAULT_CENTRE_PRUNE` for the centre field,
        :data:`DEFAULT_PRUNE` for every other.
    spacing : float, default DEFAULT_SPACING
        Sample spacing along arcs, as a fraction of the bounding-box diagonal.

    Returns
    -------
    Skeleton

    Raises
    ------
    ValueError
        Bad field or parameters.
    """
    if not isinstance(mesh, Mesh):
        raise TypeError(
            f"mesh: expected a spectralpose.Mesh (got {type(mesh).__name__}); build one with "
            "Mesh.from_arrays(vertices, faces)"
        )
    if prune is not None and not (np.isfinite(prune) and 0 <= prune < 1):
        raise ValueError(f"prune: expected a fraction in [0, 1) (got {prune!r})")
    if not (np.isfinite(spacing) and 0 < spacing <= 1):
        raise ValueError(f"spacing: expected a fraction in (0, 1] (got {spacing!r})")
    n_all = mesh.n_vertices
    user_field = None
    if field is not None and not isinstance(field, str):
        user_field = as_field(mesh, field)
    comps = [_WholeMesh(mesh)] if _is_one_component(mesh) else mesh.components()
    if len(comps) > 1:
        warnings.warn(
            f"mesh: {len(comps)} connected components; the skeleton is built on the largest "
            f"({comps[0].mesh.n_vertices} of {n_all} vertices)",
            MeshQualityWarning,
            stacklevel=2,
        )
    comp = comps[0]
    sub = comp.mesh
    index = comp.vertex_index
    if user_field is not None:
        f = user_field[index]
        kind = "custom"
    else:
        kind = "auto" if field is None else str(field)
        if kind not in ("auto", "biharmonic-centre", "biharmonic-extreme", "fiedler"):
            raise ValueError(
                f"field: unknown field kind {kind!r}; pass 'auto', 'biharmonic-centre', "
                "'biharmonic-extreme' or 'fiedler'"
            )
        spec = spectrum
        if spec is not None and spec.n_vertices == n_all and len(comps) > 1:
            spec = None  # a spectrum of the whole mesh has one zero eigenvalue per component
        if spec is None:
            spec = laplace_spectrum(sub, min(DEFAULT_K, sub.n_vertices - 1))
        if kind == "auto":
            f = skeleton_field(sub, spectrum=spec, kind="biharmonic-extreme")
            f_centre = skeleton_field(sub, spectrum=spec, kind="biharmonic-centre")
        else:
            f = skeleton_field(sub, spectrum=spec, kind=kind)  # type: ignore[arg-type]

    if kind == "auto":
        # a source at a Fiedler extreme gives the cleanest branches, but it sits at a limb tip, so
        # a short limb next to it (cheburashka's feet and arms) spans too little of the field and
        # is pruned; a source at the centre sees every protrusion as a maximum but bends the
        # skeleton where its contours wrap around it. Keep the centre's only if it finds new
        # limbs.
        p_ext = DEFAULT_PRUNE if prune is None else prune
        p_cen = DEFAULT_CENTRE_PRUNE if prune is None else prune
        extreme = _build(sub, f, "biharmonic-extreme", index, n_all, iterations, p_ext, spacing)
        centre = _build(
            sub, f_centre, "biharmonic-centre", index, n_all, iterations, p_cen, spacing
        )
        return centre if _finds_new_limbs(centre, extreme, sub.bbox_diagonal) else extreme
    if prune is None:
        prune = DEFAULT_CENTRE_PRUNE if kind == "biharmonic-centre" else DEFAULT_PRUNE
    return _build(sub, f, kind, index, n_all, iterations, prune, spacing)


@dataclass(frozen=True, eq=False)
class _WholeMesh:
    """A mesh that is its own single component (``Mesh.components`` would copy and re-check
    it: 0.6 s at 200k vertices)."""

    mesh: Mesh

    @property
    def vertex_index(self) -> np.ndarray:
        return np.arange(self.mesh.n_vertices, dtype=np.int64)


def _is_one_component(mesh: Mesh) -> bool:
    """Every vertex in a face and all faces connected."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n, f = mesh.n_vertices, mesh.faces
    if np.count_nonzero(np.bincount(f.ravel(), minlength=n)) != n:
        return False
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]]])
    g = coo_matrix((np.ones(edges.shape[0], dtype=np.int8), (edges[:, 0], edges[:, 1])), (n, n))
    return connected_components(g, directed=False)[0] == 1


def _boundary_loops(mesh: Mesh) -> np.ndarray:
    """(n,) int64: the boundary loop of every vertex on a boundary edge (an edge of exactly one
    face), ``-1`` for interior vertices."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rim = np.asarray(halfedges_of(mesh).boundary_edges(), dtype=np.int64).reshape(-1, 2)
    out = np.full(mesh.n_vertices, -1, dtype=np.int64)
    if rim.size == 0:
        return out
    n = mesh.n_vertices
    g = coo_matrix((np.ones(rim.shape[0]), (rim[:, 0], rim[:, 1])), shape=(n, n))
    _, comp = connected_components(g, directed=False)
    on = np.unique(rim.ravel())
    out[on] = comp[on]
    return out


def _branch_nodes(adjacency: list[list[int]], end: int) -> list[int]:
    """An end and the degree-2 nodes after it, up to (without) the next node of another
    degree."""
    out, prev, cur = [end], -1, end
    for _ in range(len(adjacency)):
        nxt = [k for k in adjacency[cur] if k != prev]
        if len(nxt) != 1:
            break
        prev, cur = cur, nxt[0]
        if len(adjacency[cur]) != 2:
            break
        out.append(cur)
    return out


def _finds_new_limbs(candidate: Skeleton, base: Skeleton, diagonal: float) -> bool:
    """Whether ``candidate`` has more ends than ``base`` and at least that many more ends farther
    than :data:`NEW_LIMB_DISTANCE` from every end of ``base``."""
    extra = len(candidate.ends) - len(base.ends)
    if extra <= 0:
        return False
    if len(base.ends) == 0:
        return True
    d = np.linalg.norm(
        candidate.nodes[candidate.ends][:, None] - base.nodes[base.ends][None], axis=2
    ).min(axis=1)
    return int(np.count_nonzero(d > NEW_LIMB_DISTANCE * diagonal)) >= extra


def _fill_gaps(
    chain: list[int], positions: list[np.ndarray], values: list[float], step: float
) -> list[int]:
    """The chain with evenly spaced nodes (appended to ``positions``/``values``, field values
    interpolated) inserted on every segment longer than 1.5 ``step``."""
    out = [chain[0]]
    for a, b in itertools.pairwise(chain):
        gap = float(np.linalg.norm(positions[b] - positions[a]))
        k = round(gap / step) - 1 if gap > 1.5 * step else 0
        for t in np.arange(1, k + 1) / (k + 1):
            positions.append((1 - t) * positions[a] + t * positions[b])
            values.append((1 - t) * values[a] + t * values[b])
            out.append(len(positions) - 1)
        out.append(b)
    return out


def _build(
    sub: Mesh,
    f: np.ndarray,
    kind: str,
    index: np.ndarray,
    n_all: int,
    iterations: int,
    prune: float,
    spacing: float,
) -> Skeleton:
    shrunk = shrink(sub, f, iterations=iterations)
    rg = reeb_graph(sub, f)
    arcs, absorbed, pruned = _simplify(rg, prune, drop_source=kind == "biharmonic-centre")

    # surviving Reeb nodes become skeleton nodes
    alive = sorted(set(absorbed))
    node_id = {r: i for i, r in enumerate(alive)}
    positions = [shrunk[rg.node_vertex[r]] for r in alive]
    values = [float(f[rg.node_vertex[r]]) for r in alive]
    label = np.full(sub.n_vertices, -1, dtype=np.int64)
    for r in alive:
        label[np.concatenate(absorbed[r])] = node_id[r]
    edges: list[tuple[int, int]] = []
    diag = sub.bbox_diagonal
    step = spacing * diag
    for a in sorted(arcs):
        arc = arcs[a]
        vs = np.concatenate(arc.vertices) if arc.vertices else np.zeros(0, dtype=np.int64)
        lo, hi = node_id[arc.lo], node_id[arc.hi]
        f_lo, f_hi = values[lo], values[hi]
        if vs.size == 0 or f_hi <= f_lo:
            label[vs] = lo
            edges.append((lo, hi))
            continue
        # vertices absorbed from a pruned branch can lie beyond the arc's range (the centre
        # field's source spur holds 35% of cheburashka's vertices, its head and upper torso):
        # they are no contours of the arc, so they make none of its samples (clipped into its
        # first bin they made one node of them all); once the arc is embedded, with its gaps
        # filled, each joins its nearest sample
        inside = (f[vs] >= f_lo) & (f[vs] <= f_hi)
        beyond, vs = vs[~inside], vs[inside]
        chain = [lo]
        if vs.size:
            u = np.clip((f[vs] - f_lo) / (f_hi - f_lo), 0.0, 1.0 - 1e-12)
            fine, cnt = _group_mean((u * _FINE_BINS).astype(np.int64), shrunk[vs], _FINE_BINS)
            pts = np.concatenate([[positions[lo]], fine[cnt > 0], [positions[hi]]])
            length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
            n_bins = max(1, round(length / step) - 1)
            bins = (u * n_bins).astype(np.int64)
            centres, cnt = _group_mean(bins, shrunk[vs], n_bins)
            used = np.flatnonzero(cnt > 0)
            ids = np.arange(len(positions), len(positions) + used.size)
            remap = np.full(n_bins, -1, dtype=np.int64)
            remap[used] = ids
            # an empty bin cannot hold a vertex, so every vertex maps to a used bin
            label[vs] = remap[bins]
            positions.extend(centres[used])
            values.extend(f_lo + (used + 0.5) / n_bins * (f_hi - f_lo))
            chain.extend(ids.tolist())
        chain.append(hi)
        if beyond.size:
            chain = _fill_gaps(chain, positions, values, step)
            inner = np.array(chain[1:-1] or [lo], dtype=np.int64)
            tree = cKDTree(np.array([positions[i] for i in inner]).reshape(-1, 3))
            label[beyond] = inner[tree.query(sub.vertices[beyond])[1]]
        edges.extend(itertools.pairwise(chain))

    nodes = np.array(positions, dtype=np.float64).reshape(-1, 3)
    e = np.array(edges, dtype=np.int64).reshape(-1, 2)
    node_value = np.array(values, dtype=np.float64)
    degree = np.bincount(e.ravel(), minlength=nodes.shape[0])
    # an end node sits where its contour shrinks to a point (a tip on the surface): move it to
    # the centroid of its neighbouring sample's contour vertices, which lies inside; an end on
    # the boundary (the rim of an open tube) goes to the centroid of the rim vertices of its own
    # and its neighbour's contours, the centre of the hole
    kinds = np.where(degree == 1, "end", np.where(degree >= 3, "branch", "regular"))
    loop = _boundary_loops(sub)
    tip_vertex = {node_id[r]: int(rg.node_vertex[r]) for r in alive}
    adjacency: list[list[int]] = [[] for _ in range(nodes.shape[0])]
    for a, b in e:
        adjacency[a].append(int(b))
        adjacency[b].append(int(a))
    for i in map(int, np.flatnonzero(degree == 1)):
        j = adjacency[i][0]
        if i in tip_vertex and loop[tip_vertex[i]] >= 0:
            branch = _branch_nodes(adjacency, i)
            ring = (loop == loop[tip_vertex[i]]) & np.isin(label, branch)
            nodes[i] = sub.vertices[ring].mean(axis=0)
        elif kinds[j] == "regular":
            nodes[i] = 0.5 * (nodes[i] + nodes[j])
    node_of_vertex = np.full(n_all, -1, dtype=np.int64)
    node_of_vertex[index] = label
    full_field = np.full(n_all, np.nan)
    full_field[index] = f
    full_shrunk = np.full((n_all, 3), np.nan)
    full_shrunk[index] = shrunk
    info = {
        "field": kind,
        "iterations": int(iterations),
        "prune": float(prune),
        "spacing": float(spacing),
        "reeb_nodes": rg.n_nodes,
        "reeb_arcs": rg.n_arcs,
        "reeb_betti": rg.betti_number,
        "pruned_branches": pruned,
        "component_vertices": int(sub.n_vertices),
    }
    log.debug("skeleton: %s", info)
    return Skeleton(
        nodes=readonly(nodes),
        edges=readonly(e),
        node_of_vertex=readonly(node_of_vertex),
        node_kind=readonly(kinds.astype("U8")),
        node_value=readonly(node_value),
        field=readonly(full_field),
        shrunk=readonly(full_shrunk),
        info=info,
    )
