"""The only importer of the compiled extension :mod:`spectralpose._core`."""

from __future__ import annotations

import numpy as np

from . import _core
from .mesh import Topology

__all__ = ["topology_native"]


def topology_native(vertices: np.ndarray, faces: np.ndarray) -> Topology:
    """Topology computed by the C++ core on an OpenMesh ``TriMesh``.

    Twin of :func:`spectralpose.mesh.topology_numpy`; faces OpenMesh refuses (non-manifold or
    inconsistently oriented) are counted in ``Topology.n_rejected_faces``.
    """
    raw = _core.topology(
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.int64),
    )
    tuples = {k: tuple(int(x) for x in v) for k, v in raw.items() if isinstance(v, list)}
    scalars = {k: int(v) for k, v in raw.items() if not isinstance(v, list)}
    return Topology(**scalars, **tuples)
