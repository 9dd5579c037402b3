"""The mesh layer: the validating gate (:mod:`.gate`), topology (:mod:`.topology`), normals and
other per-vertex geometry (:mod:`.geometry`) and mesh files (:mod:`.io`)."""

from .gate import (
    Component,
    Mesh,
    MeshProblem,
    MeshReport,
    Topology,
    mesh_report,
    topology_numpy,
)

__all__ = [
    "Component",
    "Mesh",
    "MeshProblem",
    "MeshReport",
    "Topology",
    "mesh_report",
    "topology_numpy",
]
