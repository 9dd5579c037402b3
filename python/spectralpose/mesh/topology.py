"""Combinatorial topology of a triangle mesh: the :class:`Topology` record and the C++ kernel
that computes it on OpenMesh (its NumPy twin, :func:`~spectralpose.mesh.gate.topology_numpy`,
shares the gate's edge table). The gate and :mod:`spectralpose._native` both depend on this
module, never on each other."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .._native import topology_counts_native

__all__ = ["Topology", "topology_native"]


@dataclass(frozen=True)
class Topology:
    """Combinatorial topology of a triangle mesh.

    ``component_genus[c]`` is ``(2 - chi_c - b_c) / 2`` for component ``c`` with Euler
    characteristic ``chi_c`` and ``b_c`` boundary loops (orientable surfaces); it is only
    meaningful for manifold components.
    """

    n_vertices: int
    n_faces: int
    n_edges: int
    n_boundary_edges: int
    n_boundary_loops: int
    n_nonmanifold_edges: int
    n_nonmanifold_vertices: int
    n_unreferenced_vertices: int
    n_components: int
    euler_characteristic: int
    component_n_faces: tuple[int, ...]
    component_euler: tuple[int, ...]
    component_boundary_loops: tuple[int, ...]
    component_genus: tuple[int, ...]
    n_rejected_faces: int = 0
    """Faces the OpenMesh kernel could not attach (always 0 for the NumPy twin)."""

    @property
    def closed(self) -> bool:
        """True when the mesh has no boundary edge."""
        return self.n_boundary_edges == 0

    @property
    def genus(self) -> int:
        """Sum of the genera of all components."""
        return int(sum(self.component_genus))


def topology_native(vertices: Any, faces: Any) -> Topology:
    """Topology computed by the C++ core on an OpenMesh ``TriMesh``.

    Twin of :func:`spectralpose.mesh.gate.topology_numpy`; faces OpenMesh refuses (non-manifold
    or inconsistently oriented) are counted in ``Topology.n_rejected_faces``.
    """
    raw = topology_counts_native(vertices, faces)
    tuples: dict[str, Any] = {
        k: tuple(int(x) for x in v) for k, v in raw.items() if isinstance(v, list)
    }
    scalars: dict[str, Any] = {k: int(v) for k, v in raw.items() if not isinstance(v, list)}
    return Topology(**scalars, **tuples)
