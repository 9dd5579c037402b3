"""Iso-contour shrinking (paper Section 6.1).

"For each vertex on the mesh, the contour with the same function value of the vertex is
traversed and found. Then, the vertex is moved to the geometric center of the isocontour."
Here the contour through vertex ``v`` is the level set at ``f[v]`` with ``v`` counted above
(vertex order ``(f, index)``), restricted to its components that cross an edge from ``v`` to a
lower neighbour; the centre is the length-weighted centroid. Minima and maxima (zero-length
contour) stay put. Rounds are Jacobi updates: each uses the positions of the previous one.
"""

from __future__ import annotations

import numpy as np

from ..mesh.gate import Mesh
from .isocontour import as_field, halfedges_of

__all__ = ["MAX_SHRINK_ITERATIONS", "shrink"]

#: Upper bound on shrinking rounds (the C++ kernel refuses more).
MAX_SHRINK_ITERATIONS = 1000


def shrink(
    mesh: Mesh, field: object, *, iterations: int = 2, threads: int | None = None
) -> np.ndarray:
    """Move every vertex to the centroid of its iso-contour, ``iterations`` times.

    Parameters
    ----------
    mesh : Mesh
        Oriented manifold surface (open or closed).
    field : (n,) float64 array_like
    iterations : int, default 2
        0 to :data:`MAX_SHRINK_ITERATIONS`.
    threads : int, optional
        Threads tracing the vertices of a round (None: all cores, at most 16; at least ~4k
        vertices each). The result does not depend on it: every vertex is computed alone.

    Returns
    -------
    (n, 3) float64 ndarray
        Shrunk positions; the connectivity (``mesh.faces``) is unchanged.
    """
    f = as_field(mesh, field)
    if isinstance(iterations, bool) or not isinstance(iterations, int | np.integer):
        raise TypeError(f"iterations: expected an int (got {type(iterations).__name__})")
    if not 0 <= int(iterations) <= MAX_SHRINK_ITERATIONS:
        raise ValueError(
            f"iterations: expected 0 to {MAX_SHRINK_ITERATIONS} (got {iterations}); two rounds "
            "are usually enough"
        )
    if threads is not None and (
        isinstance(threads, bool) or not isinstance(threads, int | np.integer) or threads < 1
    ):
        raise ValueError(f"threads: expected a positive int or None (got {threads!r})")
    return np.asarray(
        halfedges_of(mesh).shrink(f, int(iterations), 0 if threads is None else int(threads))
    )
