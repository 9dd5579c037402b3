"""Triangle meshes and the single validation gate.

:meth:`Mesh.from_arrays` is the one place where arrays from the outside world are checked.
Everything downstream (libigl, the C++ core) may assume a :class:`Mesh` is well formed:

* errors (raise :class:`~spectralpose.errors.InvalidMeshError`): wrong shapes or dtypes, empty
  arrays, non-finite coordinates, non-integer or out-of-range face indices, a vertex repeated
  inside one face, zero-area faces, edges shared by more than two faces;
* warnings (:class:`~spectralpose.errors.MeshQualityWarning`): unreferenced vertices, several
  connected components, non-manifold ("bow-tie") vertices, inconsistent face orientation;
* information only: boundary loops (open surfaces are legitimate input).

Input vertex order is always preserved; vertices are never merged, faces never reoriented.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .._arrays import readonly
from ..errors import InvalidMeshError, MeshQualityWarning
from .topology import Topology, topology_native

__all__ = [
    "Component",
    "Mesh",
    "MeshProblem",
    "MeshReport",
    "Topology",
    "mesh_report",
    "topology_numpy",
]

Severity = Literal["error", "warning", "info"]

#: A face is "zero-area" when twice its area is below this fraction of the squared bounding-box
#: diagonal: ~100 ulps of the coordinates, so only faces degenerate to round-off are rejected.
ZERO_AREA_RTOL = 1e-14

#: Largest accepted |coordinate|: squared lengths and areas of larger ones overflow float64.
MAX_COORDINATE = 1e150


@dataclass(frozen=True)
class MeshProblem:
    """One problem found by :func:`mesh_report`.

    Attributes
    ----------
    severity : {"error", "warning", "info"}
    argument : str
        ``"vertices"`` or ``"faces"``: which input array is at fault.
    code : str
        Stable machine-readable identifier, e.g. ``"index_out_of_range"``.
    message : str
        ``"<argument>: <what is wrong> (<observed>); <how to fix>"``.
    """

    severity: Severity
    argument: str
    code: str
    message: str


@dataclass(frozen=True)
class MeshReport:
    """Everything :func:`mesh_report` found, all at once."""

    problems: tuple[MeshProblem, ...]
    topology: Topology | None

    @property
    def errors(self) -> tuple[MeshProblem, ...]:
        return tuple(p for p in self.problems if p.severity == "error")

    @property
    def warnings(self) -> tuple[MeshProblem, ...]:
        return tuple(p for p in self.problems if p.severity == "warning")

    @property
    def ok(self) -> bool:
        """True when there is no error (warnings allowed)."""
        return not self.errors

    def codes(self) -> set[str]:
        return {p.code for p in self.problems}

    def __str__(self) -> str:
        if not self.problems:
            return "mesh report: no problems"
        return "\n".join(f"[{p.severity}] {p.message}" for p in self.problems)


def _sample(idx: np.ndarray, limit: int = 5) -> str:
    idx = np.asarray(idx).ravel()
    head = ", ".join(str(int(i)) for i in idx[:limit])
    return head + (", ..." if idx.size > limit else "")


def _as_vertex_array(vertices: object, problems: list[MeshProblem]) -> np.ndarray | None:
    try:
        v = np.asarray(vertices)
    except Exception as exc:  # ragged lists and the like
        problems.append(
            MeshProblem(
                "error",
                "vertices",
                "not_array",
                f"vertices: cannot be read as an array ({exc}); pass an (n, 3) float array",
            )
        )
        return None
    if v.ndim != 2 or v.shape[1] != 3:
        problems.append(
            MeshProblem(
                "error",
                "vertices",
                "bad_shape",
                f"vertices: expected shape (n, 3) (got {v.shape}); pass one xyz row per vertex",
            )
        )
        return None
    if v.dtype == np.bool_ or not (
        np.issubdtype(v.dtype, np.floating) or np.issubdtype(v.dtype, np.integer)
    ):
        problems.append(
            MeshProblem(
                "error",
                "vertices",
                "bad_dtype",
                f"vertices: expected real numbers (got dtype {v.dtype}); pass a float array",
            )
        )
        return None
    if v.shape[0] == 0:
        problems.append(
            MeshProblem(
                "error", "vertices", "empty", "vertices: no vertices (n = 0); pass a non-empty mesh"
            )
        )
        return None
    v = v.astype(np.float64)
    bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
    if bad.size:
        problems.append(
            MeshProblem(
                "error",
                "vertices",
                "nonfinite",
                f"vertices: {bad.size} vertices have NaN or infinite coordinates "
                f"(rows {_sample(bad)}); remove or repair them before building the mesh",
            )
        )
        return None
    big = float(np.abs(v).max())
    if big > MAX_COORDINATE:
        problems.append(
            MeshProblem(
                "error",
                "vertices",
                "too_large",
                f"vertices: coordinates too large for areas and cotangents in float64 "
                f"(max |x| = {big:.3g} > {MAX_COORDINATE:g}); rescale the mesh",
            )
        )
        return None
    return v


def _as_face_array(faces: object, problems: list[MeshProblem]) -> np.ndarray | None:
    try:
        f = np.asarray(faces)
    except Exception as exc:
        problems.append(
            MeshProblem(
                "error",
                "faces",
                "not_array",
                f"faces: cannot be read as an array ({exc}); pass an (m, 3) integer array",
            )
        )
        return None
    if f.ndim != 2 or f.shape[1] != 3:
        problems.append(
            MeshProblem(
                "error",
                "faces",
                "bad_shape",
                f"faces: expected shape (m, 3) (got {f.shape}); pass triangles as vertex-index "
                "triples (split polygons first)",
            )
        )
        return None
    if f.shape[0] == 0:
        problems.append(
            MeshProblem(
                "error", "faces", "empty", "faces: no faces (m = 0); pass at least one triangle"
            )
        )
        return None
    if not np.issubdtype(f.dtype, np.integer) or f.dtype == np.bool_:
        problems.append(
            MeshProblem(
                "error",
                "faces",
                "bad_dtype",
                f"faces: expected integer vertex indices (got dtype {f.dtype}); convert with "
                "faces.astype(np.int64) after checking the values are whole numbers",
            )
        )
        return None
    return f.astype(np.int64)


def _edge_table(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unique undirected edges, the edge id of each face corner-edge and each edge's face count.

    Face edge ``j`` of face ``t`` joins ``faces[t, j]`` and ``faces[t, (j + 1) % 3]``.
    """
    n = int(faces.max()) + 1
    a = faces.reshape(-1)
    b = np.roll(faces, -1, axis=1).reshape(-1)
    keys = np.minimum(a, b) * n + np.maximum(a, b)  # n < 3e9 keeps this inside int64
    ukeys, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    edges = np.stack(np.divmod(ukeys, n), axis=1)
    return edges, inverse.reshape(-1), counts


def _nonmanifold_vertex_mask(
    n: int, faces: np.ndarray, edge_of: np.ndarray, counts: np.ndarray
) -> np.ndarray:
    """Vertices whose incident faces form more than one edge-connected fan."""
    m = faces.shape[0]
    # corner c = 3 t + j holds vertex faces[t, j]; face edge (t, j) joins corners (t, j), (t, j+1)
    corner_vertex = faces.reshape(-1)
    face_edge = np.arange(3 * m)
    interior = counts[edge_of] == 2
    order = np.argsort(edge_of[interior], kind="stable")
    fe = face_edge[interior][order]
    first, second = fe[0::2], fe[1::2]  # the two face edges of each interior edge

    def corners(face_edge_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t, j = np.divmod(face_edge_ids, 3)
        return 3 * t + j, 3 * t + (j + 1) % 3

    a0, a1 = corners(first)
    b0, b1 = corners(second)
    # link the corners of the same vertex across the shared edge
    rows, cols = [], []
    for x in (a0, a1):
        for y in (b0, b1):
            same = corner_vertex[x] == corner_vertex[y]
            rows.append(x[same])
            cols.append(y[same])
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    graph = sp.coo_matrix((np.ones(r.size, dtype=np.int8), (r, c)), shape=(3 * m, 3 * m))
    _, fan = connected_components(graph, directed=False)
    pairs = np.unique(corner_vertex * (3 * m) + fan)
    fans_per_vertex = np.bincount(pairs // (3 * m), minlength=n)
    return fans_per_vertex > 1


def topology_numpy(vertices: np.ndarray, faces: np.ndarray) -> Topology:
    """Vectorized NumPy twin of the OpenMesh topology kernel (`spectralpose._core.topology`).

    Parameters
    ----------
    vertices : (n, 3) float64 ndarray
    faces : (m, 3) int64 ndarray with indices in ``[0, n)``
    """
    n = int(vertices.shape[0])
    m = int(faces.shape[0])
    edges, edge_of, counts = _edge_table(faces)
    referenced = np.zeros(n, dtype=bool)
    referenced[faces.ravel()] = True

    adjacency = sp.coo_matrix(
        (np.ones(edges.shape[0], dtype=np.int8), (edges[:, 0], edges[:, 1])), shape=(n, n)
    )
    _, vertex_label = connected_components(adjacency, directed=False)
    # relabel so that only referenced vertices form components, numbered by first face
    face_label_raw = vertex_label[faces[:, 0]]
    _, first_face = np.unique(face_label_raw, return_index=True)
    order = np.argsort(first_face)
    remap = np.full(vertex_label.max() + 1, -1, dtype=np.int64)
    remap[np.unique(face_label_raw)[order]] = np.arange(order.size)
    face_label = remap[face_label_raw]
    n_comp = int(order.size)
    edge_label = remap[vertex_label[edges[:, 0]]]

    boundary = counts == 1
    b_edges = edges[boundary]
    # boundary loops = cycle rank of the boundary graph (one loop per boundary cycle)
    if b_edges.size:
        bv, b_local = np.unique(b_edges.ravel(), return_inverse=True)
        b_local = b_local.reshape(-1, 2)
        bgraph = sp.coo_matrix(
            (np.ones(b_local.shape[0], dtype=np.int8), (b_local[:, 0], b_local[:, 1])),
            shape=(bv.size, bv.size),
        )
        n_bcomp, blabel = connected_components(bgraph, directed=False)
        comp_of_bcomp = np.zeros(n_bcomp, dtype=np.int64)
        comp_of_bcomp[blabel] = remap[vertex_label[bv]]
        e_per = np.bincount(blabel[b_local[:, 0]], minlength=n_bcomp)
        v_per = np.bincount(blabel, minlength=n_bcomp)
        loops_per_bcomp = e_per - v_per + 1
        # float64 (weighted bincount); cast to int64 below
        comp_loops: np.ndarray = np.bincount(
            comp_of_bcomp, weights=loops_per_bcomp, minlength=n_comp
        )
    else:
        comp_loops = np.zeros(n_comp)
    comp_loops = comp_loops.astype(np.int64)

    comp_v = np.bincount(remap[vertex_label[referenced]], minlength=n_comp)
    comp_e = np.bincount(edge_label, minlength=n_comp)
    comp_f = np.bincount(face_label, minlength=n_comp)
    comp_chi = comp_v - comp_e + comp_f
    comp_genus = (2 - comp_chi - comp_loops) // 2

    nonmanifold_edges = int(np.count_nonzero(counts > 2))
    # fans are linked through manifold (two-face) edges only, also next to non-manifold edges
    nm_vertices = int(np.count_nonzero(_nonmanifold_vertex_mask(n, faces, edge_of, counts)))
    return Topology(
        n_vertices=n,
        n_faces=m,
        n_edges=int(edges.shape[0]),
        n_boundary_edges=int(np.count_nonzero(boundary)),
        n_boundary_loops=int(comp_loops.sum()),
        n_nonmanifold_edges=nonmanifold_edges,
        n_nonmanifold_vertices=nm_vertices,
        n_unreferenced_vertices=int(n - np.count_nonzero(referenced)),
        n_components=n_comp,
        euler_characteristic=int(comp_chi.sum()),
        component_n_faces=tuple(int(x) for x in comp_f),
        component_euler=tuple(int(x) for x in comp_chi),
        component_boundary_loops=tuple(int(x) for x in comp_loops),
        component_genus=tuple(int(x) for x in comp_genus),
    )


def _double_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    p0, p1, p2 = (vertices[faces[:, j]] for j in range(3))
    return np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1)


def _check(
    vertices: object, faces: object
) -> tuple[MeshReport, np.ndarray | None, np.ndarray | None]:
    problems: list[MeshProblem] = []
    v = _as_vertex_array(vertices, problems)
    f = _as_face_array(faces, problems)
    if v is None or f is None:
        return MeshReport(tuple(problems), None), None, None
    n = v.shape[0]
    bad = np.flatnonzero(((f < 0) | (f >= n)).any(axis=1))
    if bad.size:
        lo, hi = int(f.min()), int(f.max())
        problems.append(
            MeshProblem(
                "error",
                "faces",
                "index_out_of_range",
                f"faces: {bad.size} faces use vertex indices outside [0, {n}) (observed range "
                f"[{lo}, {hi}], faces {_sample(bad)}); indices are 0-based, check the vertex count "
                "or subtract 1 from 1-based indices",
            )
        )
        return MeshReport(tuple(problems), None), None, None
    repeated = np.flatnonzero((f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2]))
    if repeated.size:
        problems.append(
            MeshProblem(
                "error",
                "faces",
                "repeated_index",
                f"faces: {repeated.size} faces repeat a vertex index (faces {_sample(repeated)}); "
                "drop these collapsed triangles",
            )
        )
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    dbl = _double_areas(v, f)
    zero = np.flatnonzero(dbl <= ZERO_AREA_RTOL * max(diag, np.finfo(float).tiny) ** 2)
    zero = np.setdiff1d(zero, repeated)
    if zero.size:
        problems.append(
            MeshProblem(
                "error",
                "faces",
                "zero_area",
                f"faces: {zero.size} faces have zero area (faces {_sample(zero)}); remove "
                "degenerate triangles (e.g. collapse their shortest edge) before analysis",
            )
        )
    topo: Topology | None = None
    if repeated.size < f.shape[0]:
        # topology of the faces that are at least triangles, so every problem shows at once
        topo = topology_numpy(v, f if not repeated.size else np.delete(f, repeated, axis=0))
        if topo.n_nonmanifold_edges:
            problems.append(
                MeshProblem(
                    "error",
                    "faces",
                    "nonmanifold_edge",
                    f"faces: {topo.n_nonmanifold_edges} edges are shared by more than two faces "
                    "(non-manifold); the Laplace-Beltrami operator needs a manifold surface: "
                    "remove duplicated or dangling faces",
                )
            )
        if topo.n_nonmanifold_vertices:
            problems.append(
                MeshProblem(
                    "warning",
                    "faces",
                    "nonmanifold_vertex",
                    f"faces: {topo.n_nonmanifold_vertices} vertices join several separate fans of "
                    "faces (bow-tie); the spectrum is defined but skeleton kernels may drop the "
                    "touching faces: split those vertices",
                )
            )
        if topo.n_unreferenced_vertices:
            unref = np.setdiff1d(np.arange(n), f.ravel())
            problems.append(
                MeshProblem(
                    "warning",
                    "vertices",
                    "unreferenced",
                    f"vertices: {unref.size} vertices belong to no face (rows {_sample(unref)}); "
                    "they carry no area: use mesh.largest_component() or drop them",
                )
            )
        if topo.n_components > 1:
            problems.append(
                MeshProblem(
                    "warning",
                    "faces",
                    "components",
                    f"faces: the mesh has {topo.n_components} connected components (faces per "
                    f"component {_sample(np.asarray(topo.component_n_faces))}); the spectrum "
                    "gets one zero eigenvalue each: use mesh.largest_component()",
                )
            )
        if not topo.n_nonmanifold_edges and not repeated.size:
            dkeys = f.reshape(-1) * n + np.roll(f, -1, axis=1).reshape(-1)
            _, dcount = np.unique(dkeys, return_counts=True)
            flipped = int(np.count_nonzero(dcount > 1))
            if flipped:
                problems.append(
                    MeshProblem(
                        "warning",
                        "faces",
                        "orientation",
                        f"faces: orientation is inconsistent across {flipped} edges; spectra are "
                        "unaffected but signed curvature is not: reorient the faces "
                        "consistently (e.g. igl.bfs_orient)",
                    )
                )
        if topo.n_boundary_loops:
            problems.append(
                MeshProblem(
                    "info",
                    "faces",
                    "boundary",
                    f"faces: open surface with {topo.n_boundary_loops} boundary loops "
                    f"({topo.n_boundary_edges} boundary edges); Neumann boundary conditions apply",
                )
            )
    return MeshReport(tuple(problems), topo), v, f


def mesh_report(vertices: object, faces: object = None) -> MeshReport:
    """List every problem of a mesh at once, without raising.

    Parameters
    ----------
    vertices : (n, 3) array_like or Mesh
        Vertex coordinates, or a :class:`Mesh` (then ``faces`` must be omitted).
    faces : (m, 3) array_like of int, optional

    Returns
    -------
    MeshReport
    """
    if isinstance(vertices, Mesh):
        if faces is not None:
            raise TypeError("mesh_report: pass either a Mesh or (vertices, faces), not both")
        return vertices.report
    if faces is None:
        raise TypeError("mesh_report: faces are required when vertices is an array")
    report, _, _ = _check(vertices, faces)
    return report


@dataclass(frozen=True, eq=False)
class Mesh:
    """A validated triangle mesh. Build it with :meth:`Mesh.from_arrays` or :func:`load_mesh`.

    Attributes
    ----------
    vertices : (n, 3) float64 ndarray, read-only
    faces : (m, 3) int64 ndarray, read-only, 0-based indices into ``vertices``
    name : str
        Free-form label (a file name, a pose id).
    report : MeshReport
        What the gate found (warnings and information; never errors).
    """

    vertices: np.ndarray
    faces: np.ndarray
    name: str = ""
    report: MeshReport = field(default=MeshReport((), None), repr=False)

    @classmethod
    def from_arrays(cls, vertices: object, faces: object, *, name: str = "") -> Mesh:
        """Validate arrays and build a mesh (the single gate).

        Raises
        ------
        InvalidMeshError
            On any fatal problem; the message lists all of them, the first line in the form
            ``"<argument>: <what> (<observed>); <fix>"``.

        Warns
        -----
        MeshQualityWarning
            Once per recoverable problem (components, unreferenced or bow-tie vertices,
            inconsistent orientation).
        """
        report, v, f = _check(vertices, faces)
        where = f" in {name}" if name else ""
        if report.errors or v is None or f is None:
            lines = [p.message for p in report.errors]
            head = lines[0] + where
            rest = "".join(f"\n  also: {line}" for line in lines[1:])
            raise InvalidMeshError(head + rest)
        for p in report.warnings:
            warnings.warn(p.message + where, MeshQualityWarning, stacklevel=2)
        return cls(readonly(v), readonly(f), name, report)

    # --- basic quantities -------------------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    @cached_property
    def face_areas(self) -> np.ndarray:
        """(m,) float64 triangle areas."""
        return readonly(0.5 * _double_areas(self.vertices, self.faces))

    @property
    def area(self) -> float:
        """Total surface area."""
        return float(self.face_areas.sum())

    @property
    def bbox_diagonal(self) -> float:
        return float(np.linalg.norm(self.vertices.max(axis=0) - self.vertices.min(axis=0)))

    @cached_property
    def topology(self) -> Topology:
        """Topology computed by the C++ core on an OpenMesh ``TriMesh``."""
        return topology_native(self.vertices, self.faces)

    # --- components ---------------------------------------------------------------------------
    @cached_property
    def _face_component(self) -> np.ndarray:
        edges = np.concatenate([self.faces[:, [0, 1]], self.faces[:, [1, 2]]])
        g = sp.coo_matrix(
            (np.ones(edges.shape[0], dtype=np.int8), (edges[:, 0], edges[:, 1])),
            shape=(self.n_vertices, self.n_vertices),
        )
        _, label = connected_components(g, directed=False)
        raw = label[self.faces[:, 0]]
        uniq, first = np.unique(raw, return_index=True)
        remap = np.empty(label.max() + 1, dtype=np.int64)
        remap[uniq[np.argsort(first)]] = np.arange(uniq.size)
        return remap[raw]

    def components(self) -> list[Component]:
        """Connected components, largest area first (ties: the one whose first face comes first).

        Unreferenced vertices belong to no component.
        """
        label = self._face_component
        n_comp = int(label.max()) + 1
        areas = np.bincount(label, weights=self.face_areas, minlength=n_comp)
        order = np.lexsort((np.arange(n_comp), -areas))
        return [self._component(label == c) for c in order]

    def largest_component(self) -> Component:
        """The component of largest surface area, with index maps back to this mesh."""
        label = self._face_component
        areas = np.bincount(label, weights=self.face_areas)
        return self._component(label == int(np.argmax(areas)))

    def main_component(self, *, what: str = "mesh") -> Mesh:
        """This mesh if it is one component without stray vertices, else its largest component
        (with a :class:`MeshQualityWarning` naming ``what``) — the pipeline's default policy."""
        topo = self.report.topology
        if topo is None or (topo.n_components <= 1 and not topo.n_unreferenced_vertices):
            return self
        warnings.warn(
            f"{what}: {topo.n_components} components; analysing the largest",
            MeshQualityWarning,
            stacklevel=3,
        )
        return self.largest_component().mesh

    def _component(self, face_mask: np.ndarray) -> Component:
        face_index = np.flatnonzero(face_mask)
        sub = self.faces[face_index]
        vertex_index = np.unique(sub)
        local = np.searchsorted(vertex_index, sub)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MeshQualityWarning)  # already reported on the whole
            mesh = Mesh.from_arrays(self.vertices[vertex_index], local, name=self.name)
        return Component(mesh, readonly(vertex_index), readonly(face_index))

    def with_vertices(self, vertices: np.ndarray) -> Mesh:
        """The same connectivity with new vertex positions (validated again)."""
        return Mesh.from_arrays(vertices, self.faces, name=self.name)

    def __repr__(self) -> str:
        label = f" {self.name!r}" if self.name else ""
        return f"<Mesh{label}: {self.n_vertices} vertices, {self.n_faces} faces>"


@dataclass(frozen=True, eq=False)
class Component:
    """A connected component of a mesh.

    Attributes
    ----------
    mesh : Mesh
        The component on its own (vertices renumbered in increasing original order).
    vertex_index : (n_c,) int64 ndarray
        ``mesh.vertices[i]`` is vertex ``vertex_index[i]`` of the parent mesh.
    face_index : (m_c,) int64 ndarray
        ``mesh.faces[t]`` is face ``face_index[t]`` of the parent mesh.
    """

    mesh: Mesh
    vertex_index: np.ndarray
    face_index: np.ndarray
