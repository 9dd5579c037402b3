"""The only importer of the compiled extension :mod:`spectralpose._core`."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core  # type: ignore[attr-defined]  # compiled extension, no stub
from .mesh.gate import Topology

__all__ = [
    "halfedge_mesh_native",
    "iso_contours_native",
    "reeb_graph_native",
    "shrink_native",
    "topology_native",
]


def topology_native(vertices: np.ndarray, faces: np.ndarray) -> Topology:
    """Topology computed by the C++ core on an OpenMesh ``TriMesh``.

    Twin of :func:`spectralpose.mesh.topology_numpy`; faces OpenMesh refuses (non-manifold or
    inconsistently oriented) are counted in ``Topology.n_rejected_faces``.
    """
    raw = _core.topology(
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.int64),
    )
    tuples: dict[str, Any] = {
        k: tuple(int(x) for x in v) for k, v in raw.items() if isinstance(v, list)
    }
    scalars: dict[str, Any] = {k: int(v) for k, v in raw.items() if not isinstance(v, list)}
    return Topology(**scalars, **tuples)


def iso_contours_native(
    vertices: np.ndarray, faces: np.ndarray, field: np.ndarray, level: float
) -> dict[str, np.ndarray]:
    """Raw iso-contour pieces from the C++ kernel (see :mod:`spectralpose.skeleton.isocontour`)."""
    return dict(_core.iso_contours(*_prepare(vertices, faces, field), float(level)))


def shrink_native(
    vertices: np.ndarray, faces: np.ndarray, field: np.ndarray, iterations: int
) -> np.ndarray:
    """(n, 3) float64 shrunk positions from the C++ kernel (paper Section 6.1)."""
    return np.asarray(_core.shrink(*_prepare(vertices, faces, field), int(iterations)))


def reeb_graph_native(
    vertices: np.ndarray, faces: np.ndarray, field: np.ndarray
) -> dict[str, np.ndarray | int]:
    """Raw Reeb graph pieces from the C++ kernel (see :mod:`spectralpose.skeleton.reeb`)."""
    return dict(_core.reeb_graph(*_prepare(vertices, faces, field)))


def halfedge_mesh_native(vertices: np.ndarray, faces: np.ndarray) -> Any:
    """The C++ half-edge arrays of a mesh (built once by OpenMesh), whose ``iso_contours``,
    ``iso_contours_levels``, ``shrink`` and ``reeb_graph`` methods take a contiguous float64
    field and return the same raw pieces as the functions above."""
    return _core.HalfedgeMesh(
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.int64),
    )


def _prepare(
    vertices: np.ndarray, faces: np.ndarray, field: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.int64),
        np.ascontiguousarray(field, dtype=np.float64),
    )
