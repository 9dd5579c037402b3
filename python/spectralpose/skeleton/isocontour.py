"""Iso-contours of a per-vertex field (the level sets the skeleton is built from).

Conventions (shared with :mod:`.shrink` and :mod:`.reeb`, implemented in the C++ core):

* a vertex is *above* a level ``c`` when ``f[v] >= c``: a vertex exactly at the level is
  treated as lying infinitesimally above it (simulation of simplicity), so degenerate cases
  (vertices at the level, flat triangles, saddles) have one deterministic answer;
* a crossing lies on edge ``(a, b)`` with ``a`` below and ``b`` above, at
  ``t = (c - f[a]) / (f[b] - f[a])`` in ``(0, 1]``, point ``(1 - t) V[a] + t V[b]``;
* inside a face the contour runs from the crossing of the half-edge that goes below → above to
  the one that goes above → below, following the face orientation;
* a loop starts at its lexicographically smallest edge, a chain where it enters from the
  boundary; polylines are sorted by their smallest edge.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._arrays import readonly
from .._native import halfedge_mesh_native
from ..mesh.gate import Mesh

__all__ = ["Contours", "as_field", "halfedges_of", "iso_contour_levels", "iso_contours"]

#: The C++ half-edge arrays of each live Mesh (meshes are immutable, so they stay valid): built
#: once by OpenMesh, reused by every contour, shrinking and Reeb-graph call on that mesh.
_HALFEDGES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def halfedges_of(mesh: Mesh) -> Any:
    """The cached C++ half-edge structure of ``mesh`` (a ``_core.HalfedgeMesh``, built on first
    use)."""
    he = _HALFEDGES.get(mesh)
    if he is None:
        he = halfedge_mesh_native(mesh.vertices, mesh.faces)
        _HALFEDGES[mesh] = he
    return he


def as_field(mesh: Mesh, field: object, name: str = "field") -> np.ndarray:
    """Check a per-vertex scalar field: (n,) finite float64 (a copy, read-only)."""
    try:
        f = np.asarray(field, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{name}: cannot be read as float64 ({exc}); pass one real value per vertex"
        ) from None
    if f.shape != (mesh.n_vertices,):
        raise ValueError(
            f"{name}: expected shape ({mesh.n_vertices},) (got {f.shape}); pass one value per "
            "mesh vertex"
        )
    bad = np.flatnonzero(~np.isfinite(f))
    if bad.size:
        raise ValueError(
            f"{name}: {bad.size} values are NaN or infinite (first at vertex {bad[0]}); pass a "
            "finite field"
        )
    return readonly(f.copy())


@dataclass(frozen=True, eq=False)
class Contours:
    """The iso-contour polylines of one level.

    Attributes
    ----------
    level : float
    edges : (k, 2) int64 ndarray
        Crossed edge of each crossing, ``(below, above)``.
    t : (k,) float64 ndarray
        Position on the edge, in ``(0, 1]``.
    points : (k, 3) float64 ndarray
        ``(1 - t) V[a] + t V[b]``.
    offsets : (p + 1,) int64 ndarray
        Polyline ``i`` is crossings ``offsets[i]:offsets[i + 1]``.
    closed : (p,) bool ndarray
        Loop (the last point joins the first) or chain (both ends on the boundary).
    """

    level: float
    edges: np.ndarray
    t: np.ndarray
    points: np.ndarray
    offsets: np.ndarray
    closed: np.ndarray

    @property
    def n_polylines(self) -> int:
        return int(self.closed.shape[0])

    def polyline(self, i: int) -> np.ndarray:
        """(k_i, 3) float64 points of polyline ``i`` (a loop does not repeat its first point)."""
        return self.points[self.offsets[i] : self.offsets[i + 1]]

    def _segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Segment endpoints (s, 3), (s, 3) and the polyline of each segment (s,)."""
        k = self.points.shape[0]
        counts = np.diff(self.offsets)
        poly = np.repeat(np.arange(self.n_polylines), counts)
        nxt = np.arange(1, k + 1)
        last = self.offsets[1:] - 1
        nxt[last] = np.where(self.closed, self.offsets[:-1], -1)
        keep = nxt >= 0
        return self.points[keep], self.points[nxt[keep]], poly[keep]

    @property
    def lengths(self) -> np.ndarray:
        """(p,) float64 length of every polyline."""
        a, b, poly = self._segments()
        return np.bincount(poly, weights=np.linalg.norm(b - a, axis=1), minlength=self.n_polylines)

    @property
    def centroids(self) -> np.ndarray:
        """(p, 3) float64 length-weighted centroid of every polyline (its points' mean if the
        polyline has zero length)."""
        a, b, poly = self._segments()
        w = np.linalg.norm(b - a, axis=1)
        mid = 0.5 * (a + b)
        total = np.bincount(poly, weights=w, minlength=self.n_polylines)
        # float64: weighted bincounts always are (the stub types them as intp)
        out: np.ndarray = np.stack(
            [
                np.bincount(poly, weights=w * mid[:, d], minlength=self.n_polylines)
                for d in range(3)
            ],
            axis=1,
        )
        counts = np.maximum(np.diff(self.offsets), 1)
        plain = (
            np.stack(
                [
                    np.bincount(
                        np.repeat(np.arange(self.n_polylines), np.diff(self.offsets)),
                        weights=self.points[:, d],
                        minlength=self.n_polylines,
                    )
                    for d in range(3)
                ],
                axis=1,
            )
            / counts[:, None]
        )
        ok = total > 0
        out[ok] /= total[ok, None]
        out[~ok] = plain[~ok]
        return out


def iso_contours(mesh: Mesh, field: object, level: float) -> Contours:
    """Iso-contour polylines of a per-vertex field at one level (C++ kernel over OpenMesh).

    Parameters
    ----------
    mesh : Mesh
        An oriented manifold surface (bow-tie vertices and inconsistently oriented faces are
        refused with ``ValueError``).
    field : (n,) float64 array_like
    level : float

    Returns
    -------
    Contours
        See the module docstring for the conventions (vertex at the level counts as above).
    """
    f = as_field(mesh, field)
    c = float(level)
    if not np.isfinite(c):
        raise ValueError(f"level: must be finite (got {level!r}); pass a real number")
    return _contours(c, halfedges_of(mesh).iso_contours(f, c))


def iso_contour_levels(mesh: Mesh, field: object, levels: Sequence[float]) -> list[Contours]:
    """Iso-contours of one field at several levels in one kernel call (see
    :func:`iso_contours`); ``levels`` : (k,) finite float64 array_like."""
    f = as_field(mesh, field)
    lv = np.ascontiguousarray(levels, dtype=np.float64).reshape(-1)
    bad = np.flatnonzero(~np.isfinite(lv))
    if bad.size:
        raise ValueError(
            f"levels: {bad.size} levels are not finite (first at {bad[0]}); pass real numbers"
        )
    raws = halfedges_of(mesh).iso_contours_levels(f, lv)
    return [_contours(float(c), raw) for c, raw in zip(lv, raws, strict=True)]


def _contours(level: float, raw: dict) -> Contours:
    return Contours(
        level=level,
        edges=readonly(raw["edges"]),
        t=readonly(raw["t"]),
        points=readonly(raw["points"]),
        offsets=readonly(raw["offsets"]),
        closed=readonly(raw["closed"]),
    )
