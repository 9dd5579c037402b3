"""The only importer of the compiled extension :mod:`spectralpose._core`."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core  # type: ignore[attr-defined]  # compiled extension, no stub

__all__ = [
    "halfedge_mesh_native",
    "topology_counts_native",
]


def topology_counts_native(vertices: np.ndarray, faces: np.ndarray) -> dict[str, Any]:
    """Raw topology counts from the C++ core (OpenMesh); :func:`spectralpose.mesh.topology.
    topology_native` turns them into a ``Topology``."""
    return dict(
        _core.topology(
            np.ascontiguousarray(vertices, dtype=np.float64),
            np.ascontiguousarray(faces, dtype=np.int64),
        )
    )


def halfedge_mesh_native(vertices: np.ndarray, faces: np.ndarray) -> Any:
    """The C++ half-edge arrays of a mesh (built once by OpenMesh), whose ``iso_contours``,
    ``iso_contours_levels``, ``shrink`` and ``reeb_graph`` methods take a contiguous float64
    field and return raw pieces (dicts of arrays) that :mod:`spectralpose.skeleton` assembles."""
    return _core.HalfedgeMesh(
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.int64),
    )
