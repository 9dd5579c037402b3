"""Procedural sample meshes: primitives with known topology and an articulated figure in poses.

Everything here is deterministic and built from NumPy alone (no file, no network), so unit tests
and the demo can rely on it:

* primitives with a known genus, boundary and (approximately) known area: :func:`icosphere`,
  :func:`torus`, :func:`capsule`, :func:`double_torus` (genus 2), :func:`open_tube` (two boundary
  loops) and :func:`plane` (one boundary loop);
* :func:`articulated_figure` / :func:`figure_poses`: a watertight genus-0 quadruped or humanoid
  posed by joint rotations, meshed independently per pose (so triangulations differ between poses
  as they do between scans), with the ground truth that later stages are tested against: the
  skeleton, the rigid part of every vertex, the articulated band around the joints and the
  rest-to-pose rigid transform of every bone.

Implicit surfaces (the double torus, the figures) are meshed by marching tetrahedra on a Kuhn
(Freudenthal) subdivision of a regular grid: a level set of a piecewise-linear function, hence a
closed manifold; edge-crossing vertices are shared through their grid-edge key. Triangle quality
is then improved by alternating tangential smoothing (with a Newton projection back onto the
implicit surface) and Delaunay-criterion edge flips, neither of which changes the topology.

All lengths are in the figure's own units (a quadruped is about 2.45 long, a humanoid about 2.0
tall); angles are in radians.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike

from ._arrays import readonly
from .mesh.gate import Mesh, topology_numpy

__all__ = [
    "ArticulatedFigure",
    "FigureKind",
    "FigureProportions",
    "articulated_figure",
    "capsule",
    "double_torus",
    "figure_joint_names",
    "figure_pose_names",
    "figure_poses",
    "icosphere",
    "open_tube",
    "plane",
    "torus",
]

FigureKind = Literal["quadruped", "humanoid"]

#: Grid values closer to zero than this fraction of the grid spacing are pushed to
#: ``±CLAMP_FRACTION * h``: crossing points then stay off the grid vertices, so marching
#: tetrahedra never emits a zero-area triangle.
CLAMP_FRACTION = 1e-3

#: Two faces are flipped only when their normals make less than ~53 degrees (cosine 0.6):
#: flipping across a sharper fold would change the shape, not just the triangulation.
FLIP_MAX_DIHEDRAL_COS = 0.6

#: A smoothing step is undone at the vertices of any face that it tilts more than ~60 degrees
#: (cosine 0.5) away from the surface normal, unless the face was tilted more before; faces
#: can improve but never fold over.
FOLD_COS = 0.5

_SDF = Callable[[np.ndarray], np.ndarray]


def _positive_int(value: object, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name}: expected an integer (got {type(value).__name__}); pass an int")
    if value < minimum:
        raise ValueError(f"{name}: must be at least {minimum} (got {value}); pass a larger value")
    return int(value)


def _positive_float(value: object, name: str) -> float:
    x = float(value)  # type: ignore[arg-type]
    if not np.isfinite(x) or x <= 0:
        raise ValueError(f"{name}: must be a positive finite number (got {value}); pass e.g. 1.0")
    return x


# --------------------------------------------------------------------------------------------
# Parametric primitives
# --------------------------------------------------------------------------------------------


def _grid_quads(n_u: int, n_v: int, *, wrap_u: bool, wrap_v: bool) -> np.ndarray:
    """Triangles of a ``n_u × n_v`` vertex grid (vertex ``i * n_v + j``), two per quad.

    Each quad ``(i, j)–(i+1, j+1)`` is split along its ``(i, j)–(i+1, j+1)`` diagonal; the
    triangles are ordered counter-clockwise in the ``(u, v)`` parameter plane.
    """
    iu = np.arange(n_u if wrap_u else n_u - 1)
    jv = np.arange(n_v if wrap_v else n_v - 1)
    i, j = (a.ravel() for a in np.meshgrid(iu, jv, indexing="ij"))
    i1 = (i + 1) % n_u
    j1 = (j + 1) % n_v
    v00, v10, v01, v11 = i * n_v + j, i1 * n_v + j, i * n_v + j1, i1 * n_v + j1
    return np.concatenate(
        [np.stack([v00, v10, v11], axis=1), np.stack([v00, v11, v01], axis=1)]
    ).astype(np.int64)


def icosphere(subdivisions: int = 3, *, radius: float = 1.0) -> Mesh:
    """Geodesic sphere: a subdivided icosahedron with every vertex exactly on the sphere.

    Parameters
    ----------
    subdivisions : int, default 3
        Number of 1-to-4 midpoint subdivisions (0 to 8); ``10 * 4**s + 2`` vertices
        (642 for 3, 2562 for 4, 10242 for 5).
    radius : float, default 1.0

    Returns
    -------
    Mesh
        Closed, genus 0, outward-oriented. ``vertices`` is (10·4^s + 2, 3) float64 with
        ``|v| == radius`` to round-off; ``faces`` is (20·4^s, 3) int64.
    """
    s = _positive_int(subdivisions, "subdivisions", 0)
    if s > 8:
        raise ValueError(f"subdivisions: at most 8 (got {s}, {10 * 4**s + 2} vertices); pass <= 8")
    r = _positive_float(radius, "radius")
    t = (1.0 + 5.0**0.5) / 2.0
    v = np.array(
        [
            [-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0],
            [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
            [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1],
        ],
        dtype=np.float64,
    )  # fmt: skip
    f = np.array(
        [
            [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
            [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
            [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
            [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
        ],
        dtype=np.int64,
    )  # fmt: skip
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(s):
        corner = np.stack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=1)  # (m, 3, 2)
        key = np.sort(corner, axis=2).reshape(-1, 2)
        edges, inverse = np.unique(key, axis=0, return_inverse=True)
        mid = v[edges[:, 0]] + v[edges[:, 1]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        e = inverse.reshape(-1, 3) + v.shape[0]  # midpoint of edges (01, 12, 20)
        v = np.concatenate([v, mid])
        f = np.concatenate(
            [
                np.stack([f[:, 0], e[:, 0], e[:, 2]], axis=1),
                np.stack([f[:, 1], e[:, 1], e[:, 0]], axis=1),
                np.stack([f[:, 2], e[:, 2], e[:, 1]], axis=1),
                e,
            ]
        )
    v = r * (v / np.linalg.norm(v, axis=1, keepdims=True))
    return Mesh.from_arrays(v, f, name=f"icosphere-{s}")


def torus(n_major: int = 48, n_minor: int = 24, *, major: float = 1.0, minor: float = 0.35) -> Mesh:
    """Ring torus around the z axis, sampled on a regular ``(u, v)`` grid.

    Parameters
    ----------
    n_major, n_minor : int, default 48, 24
        Vertices around the z axis and around the tube (each at least 3).
    major, minor : float, default 1.0, 0.35
        Radii ``R`` (centre of the tube) and ``r`` (tube), ``0 < r < R``. The smooth torus has
        area ``4 π² R r``; the inscribed polyhedron is slightly smaller.

    Returns
    -------
    Mesh
        Closed, genus 1 (Euler characteristic 0), outward-oriented; ``n_major * n_minor``
        vertices (n, 3) float64 and ``2 * n_major * n_minor`` faces (m, 3) int64.
    """
    nu = _positive_int(n_major, "n_major", 3)
    nv = _positive_int(n_minor, "n_minor", 3)
    big = _positive_float(major, "major")
    small = _positive_float(minor, "minor")
    if small >= big:
        raise ValueError(
            f"minor: must be smaller than major (got minor={small}, major={big}); a horn or "
            "spindle torus self-intersects"
        )
    u = 2 * np.pi * np.arange(nu) / nu
    w = 2 * np.pi * np.arange(nv) / nv
    uu, ww = (a.ravel() for a in np.meshgrid(u, w, indexing="ij"))
    ring = big + small * np.cos(ww)
    v = np.stack([ring * np.cos(uu), ring * np.sin(uu), small * np.sin(ww)], axis=1)
    f = _grid_quads(nu, nv, wrap_u=True, wrap_v=True)
    return Mesh.from_arrays(v, f, name="torus")


def _revolve(profile_r: np.ndarray, profile_z: np.ndarray, n_around: int) -> np.ndarray:
    """Vertices of rings ``(r_k cos φ, r_k sin φ, z_k)``, ring-major, ``n_around`` per ring."""
    phi = 2 * np.pi * np.arange(n_around) / n_around
    x = profile_r[:, None] * np.cos(phi)[None, :]
    y = profile_r[:, None] * np.sin(phi)[None, :]
    z = np.broadcast_to(profile_z[:, None], x.shape)
    return np.stack([x, y, z], axis=-1).reshape(-1, 3)


def open_tube(
    n_around: int = 32, n_length: int = 16, *, radius: float = 0.5, length: float = 2.0
) -> Mesh:
    """Cylinder without caps along the z axis, centred at the origin.

    Parameters
    ----------
    n_around : int, default 32
        Vertices per ring (at least 3).
    n_length : int, default 16
        Number of quad rows along the axis (at least 1); ``n_length + 1`` rings.
    radius, length : float, default 0.5, 2.0
        The smooth tube has area ``2 π r L``; the inscribed prism has
        ``n_around * 2 r sin(π / n_around) * L``.

    Returns
    -------
    Mesh
        Genus 0 with two boundary loops (the rims at ``z = ±length/2``), outward-oriented;
        ``(n_length + 1) * n_around`` vertices, ``2 * n_length * n_around`` faces.
    """
    na = _positive_int(n_around, "n_around", 3)
    nl = _positive_int(n_length, "n_length", 1)
    r = _positive_float(radius, "radius")
    h = _positive_float(length, "length")
    z = np.linspace(-h / 2, h / 2, nl + 1)
    v = _revolve(np.full(nl + 1, r), z, na)
    # ring-major grid (ring i, angle j): (i, j) -> (i+1, j) goes up, (i, j+1) goes around
    f = _grid_quads(nl + 1, na, wrap_u=False, wrap_v=True)[:, [0, 2, 1]]
    return Mesh.from_arrays(v, f, name="open-tube")


def capsule(
    n_around: int = 32,
    n_cap: int = 8,
    n_length: int = 8,
    *,
    radius: float = 0.5,
    length: float = 1.0,
) -> Mesh:
    """Capsule (cylinder with hemispherical caps) along the z axis, centred at the origin.

    Parameters
    ----------
    n_around : int, default 32
        Vertices per ring (at least 3).
    n_cap : int, default 8
        Latitude bands per hemisphere (at least 2), the pole band being a fan of triangles.
    n_length : int, default 8
        Quad rows along the cylinder (at least 1).
    radius, length : float, default 0.5, 1.0
        Cap radius ``r`` and cylinder length ``L`` (``L > 0``); the smooth capsule has area
        ``2 π r L + 4 π r²``.

    Returns
    -------
    Mesh
        Closed, genus 0, outward-oriented; ``n_around * (2 n_cap + n_length - 1) + 2``
        vertices (the two poles last).
    """
    na = _positive_int(n_around, "n_around", 3)
    nc = _positive_int(n_cap, "n_cap", 2)
    nl = _positive_int(n_length, "n_length", 1)
    r = _positive_float(radius, "radius")
    h = _positive_float(length, "length")
    lat = np.linspace(-np.pi / 2, 0.0, nc + 1)[1:]  # bottom cap rings, the last at the equator
    cyl = np.linspace(-h / 2, h / 2, nl + 1)[1:-1]
    pr = np.concatenate([r * np.cos(lat), np.full(cyl.size, r), r * np.cos(lat[::-1])])
    pz = np.concatenate([-h / 2 + r * np.sin(lat), cyl, h / 2 - r * np.sin(lat[::-1])])
    rings = pr.size
    v = np.concatenate([_revolve(pr, pz, na), [[0.0, 0.0, -h / 2 - r], [0.0, 0.0, h / 2 + r]]])
    f_side = _grid_quads(rings, na, wrap_u=False, wrap_v=True)[:, [0, 2, 1]]
    j = np.arange(na)
    south, north = rings * na, rings * na + 1
    top = (rings - 1) * na
    f_south = np.stack([np.full(na, south), (j + 1) % na, j], axis=1)
    f_north = np.stack([np.full(na, north), top + j, top + (j + 1) % na], axis=1)
    f = np.concatenate([f_side, f_south, f_north]).astype(np.int64)
    return Mesh.from_arrays(v, f, name="capsule")


def plane(n: int = 16, *, size: float = 1.0) -> Mesh:
    """Flat square ``[-size/2, size/2]²`` in the ``z = 0`` plane, normal ``+z``.

    Parameters
    ----------
    n : int, default 16
        Quads per side (at least 1): ``(n + 1)²`` vertices, ``2 n²`` faces.
    size : float, default 1.0
        Side length; the area is ``size²`` exactly.

    Returns
    -------
    Mesh
        Genus 0 with one boundary loop.
    """
    k = _positive_int(n, "n", 1)
    s = _positive_float(size, "size")
    t = np.linspace(-s / 2, s / 2, k + 1)
    x, y = (a.ravel() for a in np.meshgrid(t, t, indexing="ij"))
    v = np.stack([x, y, np.zeros_like(x)], axis=1)
    f = _grid_quads(k + 1, k + 1, wrap_u=False, wrap_v=False)
    return Mesh.from_arrays(v, f, name="plane")


# --------------------------------------------------------------------------------------------
# Implicit surfaces: marching tetrahedra, smoothing with projection, Delaunay flips
# --------------------------------------------------------------------------------------------


def _kuhn_tetrahedra() -> np.ndarray:
    """(6, 4, 3) int64 corner offsets of the 6 tetrahedra of the Kuhn subdivision of a cube.

    Tetrahedron ``π`` walks from corner (0,0,0) to (1,1,1) along the axes in the order of the
    permutation ``π``. The subdivision is translation invariant, so neighbouring cubes agree
    on their shared faces and the tetrahedra form a simplicial complex.
    """
    tets = []
    for perm in itertools.permutations(range(3)):
        corner = np.zeros(3, dtype=np.int64)
        tet = [corner.copy()]
        for axis in perm:
            corner[axis] += 1
            tet.append(corner.copy())
        tets.append(tet)
    return np.array(tets, dtype=np.int64)


def _crossing_table() -> tuple[np.ndarray, np.ndarray]:
    """For each of the 16 sign codes of a tetrahedron, the tet edges its level set crosses.

    Returns ``(pairs, count)``: ``pairs[code]`` is (4, 2) local vertex pairs, ``count[code]``
    is 0, 3 (a triangle) or 4 (a quadrilateral, listed as a cycle: consecutive pairs share a
    vertex). Bit ``i`` of ``code`` is set when corner ``i`` is inside (negative).
    """
    pairs = np.zeros((16, 4, 2), dtype=np.int64)
    count = np.zeros(16, dtype=np.int64)
    for code in range(16):
        inside = [i for i in range(4) if code >> i & 1]
        outside = [i for i in range(4) if not code >> i & 1]
        if len(inside) in (1, 3):
            lone = inside[0] if len(inside) == 1 else outside[0]
            for j, other in enumerate(i for i in range(4) if i != lone):
                pairs[code, j] = (lone, other)
            count[code] = 3
        elif len(inside) == 2:
            a, b = inside
            c, d = outside
            pairs[code] = [(a, c), (a, d), (b, d), (b, c)]
            count[code] = 4
    return pairs, count


def _marching_tetrahedra(
    values: np.ndarray, origin: np.ndarray, spacing: float
) -> tuple[np.ndarray, np.ndarray]:
    """Zero level set of grid samples, as a closed manifold triangle mesh.

    Parameters
    ----------
    values : (nx, ny, nz) float64 ndarray
        Samples of a function that is negative inside; grid point ``(i, j, k)`` lies at
        ``origin + spacing * (i, j, k)``. The function must be positive on the grid boundary.
    origin : (3,) float64 ndarray
    spacing : float

    Returns
    -------
    vertices : (n, 3) float64 ndarray
        One vertex per crossed grid edge, at the linear-interpolation crossing point.
    faces : (m, 3) int64 ndarray
        Oriented with normals pointing to the positive side.
    """
    nx, ny, nz = values.shape
    f = values.astype(np.float64).ravel()
    delta = CLAMP_FRACTION * spacing
    near = np.abs(f) < delta
    f[near] = np.where(f[near] < 0, -delta, delta)
    inside = (f < 0).reshape(nx, ny, nz)
    any_in = np.zeros((nx - 1, ny - 1, nz - 1), dtype=bool)
    all_in = np.ones((nx - 1, ny - 1, nz - 1), dtype=bool)
    for dx, dy, dz in itertools.product((0, 1), repeat=3):
        s = inside[dx : nx - 1 + dx, dy : ny - 1 + dy, dz : nz - 1 + dz]
        any_in |= s
        all_in &= s
    cube = np.stack(np.nonzero(any_in & ~all_in), axis=1)  # (c, 3) cubes the surface crosses
    corners = (cube[:, None, None, :] + _kuhn_tetrahedra()[None]).reshape(-1, 4, 3)
    gid = (corners[..., 0] * ny + corners[..., 1]) * nz + corners[..., 2]  # (t, 4)
    ft = f[gid]
    code = (ft < 0).astype(np.int64) @ np.array([1, 2, 4, 8], dtype=np.int64)
    table, count = _crossing_table()
    keep = count[code] > 0
    gid, ft, code = gid[keep], ft[keep], code[keep]
    pairs = table[code]  # (t, 4, 2)
    npts = count[code]
    g0 = np.take_along_axis(gid, pairs[..., 0], axis=1)
    g1 = np.take_along_axis(gid, pairs[..., 1], axis=1)
    n_grid = nx * ny * nz
    key = np.minimum(g0, g1) * n_grid + np.maximum(g0, g1)
    used = np.ones(key.shape, dtype=bool)
    used[npts == 3, 3] = False
    ukey, inverse = np.unique(key[used], return_inverse=True)
    vid = np.zeros(key.shape, dtype=np.int64)
    vid[used] = inverse

    def position(g: np.ndarray) -> np.ndarray:
        ijk = np.stack([g // (ny * nz), (g // nz) % ny, g % nz], axis=-1)
        return origin + spacing * ijk.astype(np.float64)

    lo, hi = ukey // n_grid, ukey % n_grid
    t = f[lo] / (f[lo] - f[hi])
    p_lo = position(lo)
    vertices = p_lo + t[:, None] * (position(hi) - p_lo)

    tri = vid[npts == 3, :3]
    quad = vid[npts == 4]
    qp = vertices[quad]
    short02 = np.linalg.norm(qp[:, 0] - qp[:, 2], axis=1) <= np.linalg.norm(
        qp[:, 1] - qp[:, 3], axis=1
    )  # split each quadrilateral along its shorter diagonal
    half_a = np.where(short02[:, None], quad[:, [0, 1, 2]], quad[:, [0, 1, 3]])
    half_b = np.where(short02[:, None], quad[:, [0, 2, 3]], quad[:, [1, 2, 3]])
    faces = np.concatenate([tri, half_a, half_b])

    # orient along (outside corners' mean) - (inside corners' mean): within a tetrahedron the
    # level set is a plane separating the two groups, so this is a robust outward direction
    cp = position(gid)
    out = ft > 0
    direction = (cp * out[..., None]).sum(axis=1) / out.sum(axis=1)[:, None] - (
        cp * ~out[..., None]
    ).sum(axis=1) / (~out).sum(axis=1)[:, None]
    direction = np.concatenate([direction[npts == 3], direction[npts == 4], direction[npts == 4]])
    p0, p1, p2 = (vertices[faces[:, j]] for j in range(3))
    flip = np.einsum("ij,ij->i", np.cross(p1 - p0, p2 - p0), direction) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return vertices, faces


def _face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    p0, p1, p2 = (vertices[faces[:, j]] for j in range(3))
    n = np.cross(p1 - p0, p2 - p0)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _corner_angles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m, 3) float64 interior angle at each corner of each face, in radians."""
    p = vertices[faces]
    out = np.empty(faces.shape, dtype=np.float64)
    for j in range(3):
        u = p[:, (j + 1) % 3] - p[:, j]
        w = p[:, (j + 2) % 3] - p[:, j]
        out[:, j] = np.arctan2(np.linalg.norm(np.cross(u, w), axis=1), np.einsum("ij,ij->i", u, w))
    return out


def _value_and_gradient(sdf: _SDF, x: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """``sdf(x)`` (N,) and its forward-difference gradient (N, 3) from 4 evaluations."""
    n = x.shape[0]
    offsets = np.concatenate([np.zeros((1, 3)), step * np.eye(3)])
    values = sdf((x[None, :, :] + offsets[:, None, :]).reshape(-1, 3)).reshape(4, n)
    return values[0], (values[1:] - values[0]).T / step


def _project(
    sdf: _SDF, x: np.ndarray, step: float, iterations: int
) -> tuple[np.ndarray, np.ndarray]:
    """Newton steps ``x -= f(x) ∇f / |∇f|²`` onto the zero level of ``sdf``.

    Returns the projected points and the gradient at the start of the last step (a normal
    direction good to the size of that step).
    """
    g = np.zeros_like(x)
    for _ in range(iterations):
        f, g = _value_and_gradient(sdf, x, step)
        x = x - (f / np.maximum(np.einsum("ij,ij->i", g, g), 1e-12))[:, None] * g
    return x, g


def _tangential_smoothing(
    vertices: np.ndarray,
    faces: np.ndarray,
    sdf: _SDF,
    gradient: np.ndarray,
    *,
    iterations: int,
    step: float,
    weight: float = 0.6,
) -> tuple[np.ndarray, np.ndarray]:
    """Move each vertex towards its neighbours' centroid within the tangent plane, then project.

    ``gradient`` (n, 3) is the SDF gradient at ``vertices``. A step is undone at the vertices of
    any face it tilts away from the surface normal beyond ``FOLD_COS`` (and beyond the face's
    tilt before the step), so faces improve but never fold. Returns the new vertices and the
    gradient there.
    """
    n = vertices.shape[0]
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    adj = sp.csr_matrix((np.ones(e.shape[0]), (e[:, 0], e[:, 1])), shape=(n, n))
    adj = ((adj + adj.T) > 0).astype(np.float64)
    degree = np.asarray(adj.sum(axis=1)).ravel()
    v, g = vertices, gradient

    def alignment(x: np.ndarray, grad: np.ndarray) -> np.ndarray:
        """Cosine between each face normal and the surface normal averaged over its corners."""
        unit = grad / np.linalg.norm(grad, axis=1, keepdims=True)
        surface = unit[faces].sum(axis=1)
        surface /= np.linalg.norm(surface, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.einsum("ij,ij->i", _face_normals(x, faces), surface)

    for _ in range(iterations):
        normal = g / np.linalg.norm(g, axis=1, keepdims=True)
        d = (adj @ v) / degree[:, None] - v
        d -= np.einsum("ij,ij->i", d, normal)[:, None] * normal
        moved, g_moved = _project(sdf, v + weight * d, step, iterations=1)
        limit = np.minimum(alignment(v, g), FOLD_COS)
        for _ in range(8):  # undo the step around faces that tilt away from the surface
            bad = ~(alignment(moved, g_moved) >= limit)
            if not bad.any():
                break
            revert = np.unique(faces[bad])
            moved[revert] = v[revert]
            g_moved[revert] = g[revert]
        else:
            moved, g_moved = v, g
        v, g = moved, g_moved
    return v, g


def _interior_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For a closed manifold mesh: the two face-edges of every edge, and the edge keys.

    Face-edge ``3 t + j`` joins ``faces[t, j]`` and ``faces[t, (j + 1) % 3]``.
    """
    a = faces.reshape(-1)
    b = np.roll(faces, -1, axis=1).reshape(-1)
    base = int(faces.max()) + 1
    key = np.minimum(a, b) * base + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    first, second = order[0::2], order[1::2]
    if first.size != second.size or np.any(key[first] != key[second]):
        raise RuntimeError("faces: internal error, the implicit mesh is not closed and manifold")
    return first, second, key[first]


def _delaunay_flips(vertices: np.ndarray, faces: np.ndarray, *, rounds: int = 20) -> np.ndarray:
    """Flip edges whose opposite angles sum to more than π (the Delaunay criterion).

    Each round flips an independent set of violating edges (no two share a face), skipping a
    flip that would fold a face, cross a fold sharper than ``FLIP_MAX_DIHEDRAL_COS``, create an
    edge that already exists, or leave a vertex with fewer than 4 neighbours, so the topology
    and the manifold property are preserved. Vertex positions never change.
    """
    f = faces.copy()
    n = vertices.shape[0]
    for _ in range(rounds):
        fe1, fe2, keys = _interior_edges(f)
        t1, j1 = np.divmod(fe1, 3)
        t2, j2 = np.divmod(fe2, 3)
        a = f[t1, j1]
        b = f[t1, (j1 + 1) % 3]
        c = f[t1, (j1 + 2) % 3]
        d = f[t2, (j2 + 2) % 3]
        angle = _corner_angles(vertices, f)
        excess = angle[t1, (j1 + 2) % 3] + angle[t2, (j2 + 2) % 3] - np.pi
        normal = _face_normals(vertices, f)
        ok = excess > 1e-9
        ok &= np.einsum("ij,ij->i", normal[t1], normal[t2]) > FLIP_MAX_DIHEDRAL_COS
        mean_normal = normal[t1] + normal[t2]
        for x, y, z in ((a, d, c), (d, b, c)):
            new = np.cross(vertices[y] - vertices[x], vertices[z] - vertices[x])
            ok &= np.einsum("ij,ij->i", new, mean_normal) > 0
        base = int(f.max()) + 1
        new_key = np.minimum(c, d) * base + np.maximum(c, d)
        ok &= ~np.isin(new_key, keys)
        cand = np.flatnonzero(ok)
        if cand.size == 0:
            break
        # independent set: an edge is taken when it is the worst violator of both its faces
        worst = np.full(f.shape[0], -np.inf)
        np.maximum.at(worst, t1[cand], excess[cand])
        np.maximum.at(worst, t2[cand], excess[cand])
        sel = cand[(worst[t1[cand]] == excess[cand]) & (worst[t2[cand]] == excess[cand])]
        used, used_count = np.unique(np.concatenate([t1[sel], t2[sel]]), return_counts=True)
        shared = used[used_count > 1]  # exact ties
        sel = sel[~(np.isin(t1[sel], shared) | np.isin(t2[sel], shared))]
        _, first, key_count = np.unique(new_key[sel], return_inverse=True, return_counts=True)
        sel = sel[key_count[first] == 1]
        valence = np.bincount(f.ravel(), minlength=n)
        lost = np.bincount(np.concatenate([a[sel], b[sel]]), minlength=n)
        left = valence - lost
        sel = sel[(left[a[sel]] >= 4) & (left[b[sel]] >= 4)]
        if sel.size == 0:
            break
        f[t1[sel]] = np.stack([a[sel], d[sel], c[sel]], axis=1)
        f[t2[sel]] = np.stack([d[sel], b[sel], c[sel]], axis=1)
    return f


def _mesh_implicit(
    sdf: _SDF,
    lower: np.ndarray,
    upper: np.ndarray,
    spacing: float,
    *,
    offset: np.ndarray,
    rounds: int = 5,
    smoothing: int = 3,
) -> tuple[np.ndarray, np.ndarray]:
    """Mesh ``{sdf = 0}`` inside the box ``[lower, upper]`` (padded by two grid cells).

    ``offset`` (3,) in ``[0, spacing)`` shifts the grid: different offsets give different
    triangulations of the same surface. Returns ``(vertices, faces)``, closed, manifold,
    consistently oriented outwards, every vertex on the surface to Newton accuracy.
    """
    origin = lower - 2 * spacing - offset
    shape = np.ceil((upper - origin) / spacing).astype(np.int64) + 3
    axes = [origin[k] + spacing * np.arange(shape[k]) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    values = sdf(grid).reshape(tuple(shape))
    v, f = _marching_tetrahedra(values, origin, spacing)
    step = 1e-5 * spacing
    v, g = _project(sdf, v, step, iterations=3)
    for _ in range(rounds):
        v, g = _tangential_smoothing(v, f, sdf, g, iterations=smoothing, step=step)
        f = _delaunay_flips(v, f)
    v, _ = _project(sdf, v, step, iterations=2)
    return v, f


def _checked_surface(
    vertices: np.ndarray, faces: np.ndarray, *, genus: int, name: str, what: str
) -> Mesh:
    topo = topology_numpy(vertices, faces)
    if not (topo.closed and topo.n_components == 1 and topo.genus == genus):
        raise ValueError(
            f"resolution: the {what} did not mesh as one closed surface of genus {genus} (got "
            f"{topo.n_components} components, genus {topo.genus}, {topo.n_boundary_edges} "
            "boundary edges); pass a larger resolution, or a pose whose limbs do not touch"
        )
    return Mesh.from_arrays(vertices, faces, name=name)


def _torus_sdf(p: np.ndarray, centre: np.ndarray, major: float, minor: float) -> np.ndarray:
    q = p - centre
    ring = np.hypot(q[:, 0], q[:, 1]) - major
    return np.hypot(ring, q[:, 2]) - minor


def _smooth_min(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum: ``min(a, b)`` where ``|a - b| >= k``, a C¹ fillet otherwise."""
    if k <= 0:
        return np.minimum(a, b)
    h = np.maximum(k - np.abs(a - b), 0.0) / k
    return np.minimum(a, b) - 0.25 * k * h * h


def double_torus(
    resolution: int = 32,
    *,
    major: float = 1.0,
    minor: float = 0.35,
    seed: int | None = 0,
) -> Mesh:
    """Closed genus-2 surface: the smooth union of two ring tori side by side.

    The tori lie in the ``z = 0`` plane, centred at ``(±0.9 major, 0, 0)``; their tubes cross
    near ``x = 0`` and are blended with a fillet of size ``minor / 2``. The implicit surface is
    meshed by marching tetrahedra and then smoothed (see the module docstring).

    Parameters
    ----------
    resolution : int, default 32
        Grid cells along the longest side (``x``, length ``3.8 major + 2 minor``); about
        ``5 * resolution²`` vertices (5.2k at 32).
    major, minor : float, default 1.0, 0.35
        Radii of each torus, ``0 < minor < major / 2`` so that both holes stay open.
    seed : int or None, default 0
        Seeds the sub-cell shift of the grid (``None``: no shift); the triangulation changes
        with it, the surface does not.

    Returns
    -------
    Mesh
        Closed, one component, Euler characteristic −2, outward-oriented.
    """
    res = _positive_int(resolution, "resolution", 8)
    big = _positive_float(major, "major")
    small = _positive_float(minor, "minor")
    if small >= big / 2:
        raise ValueError(
            f"minor: must be below major / 2 (got minor={small}, major={big}); thicker tubes "
            "close the holes"
        )
    c = np.array([0.9 * big, 0.0, 0.0])

    def sdf(p: np.ndarray) -> np.ndarray:
        return _smooth_min(_torus_sdf(p, -c, big, small), _torus_sdf(p, c, big, small), small / 2)

    upper = np.array([c[0] + big + small, big + small, small])
    h = 2 * upper[0] / res
    offset = _grid_offset(seed, h)
    v, f = _mesh_implicit(sdf, -upper, upper, h, offset=offset)
    return _checked_surface(v, f, genus=2, name="double-torus", what="double torus")


def _grid_offset(seed: int | None, spacing: float) -> np.ndarray:
    if seed is None:
        return np.zeros(3)
    return np.random.default_rng(seed).uniform(0.0, spacing, size=3)


# --------------------------------------------------------------------------------------------
# Articulated figures
# --------------------------------------------------------------------------------------------


_Vec3 = tuple[float, float, float]
_Piece = tuple[_Vec3, _Vec3, float, float]  # round cone (a, b, radius at a, radius at b)


@dataclass(frozen=True)
class _Bone:
    """One rigid part in the rest pose: pivot ``head``, far end ``tail``, round-cone pieces.

    ``radius`` is the body's half-thickness at the joint (it scales the articulated band).
    """

    name: str
    parent: str | None
    head: _Vec3
    tail: _Vec3
    radius: float
    pieces: tuple[_Piece, ...]


def _limb(
    side: str,
    names: tuple[str, str],
    parent: str,
    points: tuple[_Vec3, _Vec3, _Vec3],
    radii: tuple[float, float, float],
) -> tuple[_Bone, _Bone]:
    """Upper and lower segment of a limb through ``points`` (hip, knee, foot)."""
    (hip, knee, foot), (r0, r1, r2) = points, radii
    upper = _Bone(f"{names[0]}_{side}", parent, hip, knee, r0, ((hip, knee, r0, r1),))
    lower = _Bone(f"{names[1]}_{side}", upper.name, knee, foot, r1, ((knee, foot, r1, r2),))
    return upper, lower


def _quadruped() -> tuple[_Bone, ...]:
    """About 2.45 long (x), 0.56 wide, 1.7 tall, standing on z = 0, facing +x."""
    bones = [
        _Bone("spine", None, (-0.5, 0.0, 1.0), (0.5, 0.0, 1.0), 0.26,
              (((-0.55, 0.0, 1.0), (0.55, 0.0, 1.02), 0.26, 0.28),)),
        _Bone("neck", "spine", (0.55, 0.0, 1.12), (0.8, 0.0, 1.4), 0.14,
              (((0.5, 0.0, 1.08), (0.8, 0.0, 1.4), 0.14, 0.12),)),
        _Bone("head", "neck", (0.8, 0.0, 1.4), (1.14, 0.0, 1.32), 0.12,
              (((0.85, 0.0, 1.42), (1.12, 0.0, 1.32), 0.17, 0.09),)),
        _Bone("tail", "spine", (-0.7, 0.0, 1.1), (-0.95, 0.0, 1.22), 0.09,
              (((-0.7, 0.0, 1.1), (-0.95, 0.0, 1.22), 0.09, 0.075),)),
        _Bone("tail_tip", "tail", (-0.95, 0.0, 1.22), (-1.2, 0.0, 1.28), 0.075,
              (((-0.95, 0.0, 1.22), (-1.2, 0.0, 1.28), 0.075, 0.06),)),
    ]  # fmt: skip
    for end, x, names in (("f", 0.42, ("shoulder", "elbow")), ("h", -0.42, ("hip", "knee"))):
        for side, y in (("l", 0.15), ("r", -0.15)):
            leg = ((x, y, 0.8), (x, y, 0.4), (x, y, 0.06))
            bones += _limb(f"{end}{side}", names, "spine", leg, (0.1, 0.085, 0.07))
    return tuple(bones)


def _humanoid() -> tuple[_Bone, ...]:
    """About 1.99 tall (z), arms in an A-pose 35 degrees from the body, facing +x.

    Feet and a nose point forward (+x), as on a real human: without them every limb lies in
    the x = 0 plane and the figure is front/back symmetric too, so that a correspondence could
    come out turned about the vertical axis as well as mirrored left/right (measured: 0.30 of
    the vertices matched within 0.05·√area). With them its only symmetry is left/right.
    """
    bones = [
        _Bone("spine", None, (0.0, 0.0, 0.95), (0.0, 0.0, 1.4), 0.17,
              (((0.0, 0.0, 0.95), (0.0, 0.0, 1.38), 0.17, 0.18),)),
        _Bone("neck", "spine", (0.0, 0.0, 1.5), (0.0, 0.0, 1.68), 0.065,
              (((0.0, 0.0, 1.5), (0.0, 0.0, 1.68), 0.065, 0.065),)),
        _Bone("head", "neck", (0.0, 0.0, 1.68), (0.03, 0.0, 1.9), 0.065,
              (((0.0, 0.0, 1.78), (0.03, 0.0, 1.86), 0.11, 0.12),
               ((0.06, 0.0, 1.8), (0.15, 0.0, 1.78), 0.06, 0.05))),
    ]  # fmt: skip
    s, c = float(np.sin(np.radians(35.0))), float(np.cos(np.radians(35.0)))
    for side, sign in (("l", 1.0), ("r", -1.0)):
        arm = (
            (0.0, sign * 0.2, 1.42),
            (0.0, sign * (0.2 + 0.3 * s), 1.42 - 0.3 * c),
            (0.0, sign * (0.2 + 0.58 * s), 1.42 - 0.58 * c),
        )
        bones += _limb(side, ("shoulder", "elbow"), "spine", arm, (0.075, 0.065, 0.055))
    for side, sign in (("l", 1.0), ("r", -1.0)):
        leg = ((0.0, sign * 0.12, 0.92), (0.0, sign * 0.13, 0.5), (0.0, sign * 0.14, 0.08))
        hip, shin = _limb(side, ("hip", "knee"), "spine", leg, (0.095, 0.08, 0.065))
        toe = (0.25, sign * 0.14, 0.06)
        foot = ((-0.02, sign * 0.14, 0.07), toe, 0.065, 0.06)
        # the limb now ends at the toe: the shin's far end (bone_tails) is the foot's tip
        bones += (hip, replace(shin, tail=toe, pieces=(*shin.pieces, foot)))
    return tuple(bones)


@dataclass(frozen=True)
class FigureProportions:
    """Proportions of an articulated figure relative to its standard build (all 1: today's
    figure), for two characters of one kind that differ in shape but share their joints.

    Each factor scales the bones of one group along their own axis (a leg gets longer, not
    thicker), ``girth`` scales every radius and every offset across a bone's axis (a stockier
    body with its legs further apart). A child bone stays attached to the same point of its
    parent, so the same joint rotations (:func:`articulated_figure`'s ``pose``) give the same
    pose on both figures: the ground truth of a pose transfer.

    Attributes
    ----------
    body : float, default 1
        Length of the trunk (``spine``).
    neck : float, default 1
        Length of the neck and head.
    limbs : float, default 1
        Length of the legs (and the humanoid's arms).
    arms : float, default 1
        Length of the humanoid's arms and the quadruped's front legs, on top of ``limbs``
        (1.45: a humanoid whose arms are as long as its legs, like a great ape's).
    tail : float, default 1
        Length of the quadruped's tail (no effect on the humanoid).
    girth : float, default 1
        Thickness of every part.
    """

    body: float = 1.0
    neck: float = 1.0
    limbs: float = 1.0
    tail: float = 1.0
    girth: float = 1.0
    arms: float = 1.0

    def __post_init__(self) -> None:
        for name in ("body", "neck", "limbs", "tail", "girth", "arms"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise ValueError(f"proportions.{name}: expected a number (got {value!r})")
            if not np.isfinite(value) or not 0.5 <= value <= 2.0:
                raise ValueError(
                    f"proportions.{name}: expected a factor in [0.5, 2] (got {value!r}); "
                    "larger changes make limbs overlap or break up on the grid"
                )

    def length_of(self, bone: str) -> float:
        """The length factor of a bone, by its name (:func:`figure_joint_names`)."""
        group = bone.split("_")[0]
        if group == "spine":
            return float(self.body)
        if group in ("neck", "head"):
            return float(self.neck)
        if group == "tail":
            return float(self.tail)
        if group in ("shoulder", "elbow"):
            return float(self.limbs * self.arms)
        return float(self.limbs)


def _proportioned(bones: tuple[_Bone, ...], prop: FigureProportions) -> tuple[_Bone, ...]:
    """``bones`` re-proportioned: bone ``i``'s geometry moves by the affine map
    ``x -> head'_i + A_i (x - head_i)``, ``A_i = g I + (L_i - g) u u^T`` (``u`` its rest axis,
    ``L_i`` its length factor, ``g`` the girth); a child's head follows its parent's map."""
    index = {bn.name: i for i, bn in enumerate(bones)}
    g = float(prop.girth)
    maps: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (old head, new head, A)
    out = []
    for bn in bones:
        head = np.array(bn.head, dtype=np.float64)
        axis = np.array(bn.tail, dtype=np.float64) - head
        u = axis / np.linalg.norm(axis)
        a = g * np.eye(3) + (prop.length_of(bn.name) - g) * np.outer(u, u)
        if bn.parent is None:
            new_head = head
        else:
            ph, pnh, pa = maps[index[bn.parent]]
            new_head = pnh + pa @ (head - ph)
        maps.append((head, new_head, a))

        def move(
            x: _Vec3, head: np.ndarray = head, nh: np.ndarray = new_head, a: np.ndarray = a
        ) -> _Vec3:
            y = nh + a @ (np.asarray(x, dtype=np.float64) - head)
            return (float(y[0]), float(y[1]), float(y[2]))

        pieces = tuple((move(p0), move(p1), g * r0, g * r1) for p0, p1, r0, r1 in bn.pieces)
        out.append(_Bone(bn.name, bn.parent, move(bn.head), move(bn.tail), g * bn.radius, pieces))
    return tuple(out)


_FIGURES: dict[str, Callable[[], tuple[_Bone, ...]]] = {
    "quadruped": _quadruped,
    "humanoid": _humanoid,
}

# Standard poses: joint name -> rotation vector (axis * angle, radians) in the rest frame.
# x points forward, y to the figure's left, z up; a positive rotation about y swings a
# downward limb backwards, a positive rotation about x swings it to the left (+y).
_POSES: dict[str, tuple[tuple[str, dict[str, tuple[float, float, float]]], ...]] = {
    "quadruped": (
        ("rest", {}),
        ("walk", {
            "shoulder_fl": (0, -0.4, 0), "elbow_fl": (0, 0.5, 0), "shoulder_fr": (0, 0.35, 0),
            "hip_hl": (0, 0.35, 0), "hip_hr": (0, -0.4, 0), "knee_hr": (0, 0.5, 0),
            "neck": (0, -0.2, 0), "tail": (0, 0.3, 0.2),
        }),
        ("gallop", {
            "shoulder_fl": (0, -0.7, 0), "shoulder_fr": (0, -0.6, 0), "elbow_fl": (0, 0.3, 0),
            "hip_hl": (0, 0.7, 0), "hip_hr": (0, 0.6, 0), "knee_hl": (0, -0.3, 0),
            "neck": (0, 0.4, 0), "tail": (0, 0.5, 0), "tail_tip": (0, 0.3, 0),
        }),
        ("look", {
            "neck": (0, 0, 0.8), "head": (0, 0, 0.3),
            "shoulder_fl": (0, -1.0, 0), "elbow_fl": (0, 1.6, 0),
            "tail": (0, 0, 0.6), "tail_tip": (0, 0, 0.5),
        }),
        ("crouch", {
            "shoulder_fl": (0, -0.5, 0), "elbow_fl": (0, 1.0, 0),
            "shoulder_fr": (0, -0.5, 0), "elbow_fr": (0, 1.0, 0),
            "hip_hl": (0, 0.5, 0), "knee_hl": (0, -1.0, 0),
            "hip_hr": (0, 0.5, 0), "knee_hr": (0, -1.0, 0),
            "neck": (0, 0.5, 0), "head": (0, -0.4, 0), "tail": (0, 0.8, 0), "tail_tip": (0, 0.8, 0),
        }),
    ),
    "humanoid": (
        ("rest", {}),
        ("walk", {
            "hip_l": (0, -0.45, 0), "knee_l": (0, 0.5, 0), "hip_r": (0, 0.35, 0),
            "knee_r": (0, 0.2, 0), "shoulder_l": (0, 0.4, 0), "shoulder_r": (0, -0.4, 0),
            "elbow_l": (0, -0.3, 0), "elbow_r": (0, -0.5, 0), "neck": (0, 0.1, 0),
        }),
        ("wave", {
            "shoulder_r": (-1.6, 0, 0), "elbow_r": (-1.0, 0, 0), "shoulder_l": (0.3, 0, 0),
            "elbow_l": (0, -0.8, 0), "neck": (0, 0, 0.4), "head": (0.2, 0, 0),
        }),
        ("sit", {
            "hip_l": (0, -1.2, 0), "knee_l": (0, 1.2, 0), "hip_r": (0, -1.2, 0),
            "knee_r": (0, 1.2, 0), "shoulder_l": (0, -0.8, 0), "shoulder_r": (0, -0.8, 0),
            "elbow_l": (0, -0.5, 0), "elbow_r": (0, -0.5, 0), "neck": (0, 0.3, 0),
        }),
        ("star", {
            "shoulder_l": (1.0, 0, 0), "shoulder_r": (-1.0, 0, 0), "elbow_l": (0.3, 0, 0),
            "elbow_r": (-0.3, 0, 0), "hip_l": (0.3, 0, 0), "hip_r": (-0.3, 0, 0),
            "knee_l": (-0.15, 0, 0), "knee_r": (0.15, 0, 0), "head": (0, -0.3, 0),
        }),
    ),
}  # fmt: skip


def figure_joint_names(kind: FigureKind = "quadruped") -> tuple[str, ...]:
    """Names of the joints (one per bone, parents first) of a figure kind.

    Joint 0 is the root (``"spine"``); then come ``neck``, ``head``, for the quadruped
    ``tail`` and ``tail_tip``, and per limb the upper and lower joint: ``shoulder_fl``,
    ``elbow_fl``, ``shoulder_fr``, ``elbow_fr``, ``hip_hl``, ``knee_hl``, ``hip_hr``,
    ``knee_hr`` for the quadruped's front/hind left/right legs (13 joints), ``shoulder_l``,
    ``elbow_l``, ``shoulder_r``, ``elbow_r``, ``hip_l``, ``knee_l``, ``hip_r``, ``knee_r`` for
    the humanoid (11 joints).
    """
    return tuple(b.name for b in _bones(kind))


def figure_pose_names(kind: FigureKind = "quadruped") -> tuple[str, ...]:
    """Names of the standard poses of a figure kind, the rest pose first.

    ``("rest", "walk", "gallop", "look", "crouch")`` for the quadruped,
    ``("rest", "walk", "wave", "sit", "star")`` for the humanoid.
    """
    _bones(kind)
    return tuple(name for name, _ in _POSES[kind])


def _bones(kind: object) -> tuple[_Bone, ...]:
    if kind not in _FIGURES:
        raise ValueError(
            f"kind: unknown figure kind (got {kind!r}); pass one of {', '.join(_FIGURES)}"
        )
    return _FIGURES[str(kind)]()


def _rotation_matrices(rotvec: np.ndarray) -> np.ndarray:
    """(b, 3, 3) rotation matrices of (b, 3) rotation vectors (Rodrigues' formula)."""
    theta = np.linalg.norm(rotvec, axis=1)
    axis = rotvec / np.where(theta > 0, theta, 1.0)[:, None]
    kx, ky, kz = axis.T
    zero = np.zeros_like(kx)
    cross = np.stack(
        [
            np.stack([zero, -kz, ky], axis=1),
            np.stack([kz, zero, -kx], axis=1),
            np.stack([-ky, kx, zero], axis=1),
        ],
        axis=1,
    )
    s, c = np.sin(theta)[:, None, None], np.cos(theta)[:, None, None]
    return np.eye(3)[None] + s * cross + (1 - c) * (cross @ cross)


def _apply(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ transform[:3, :3].T + transform[:3, 3]


def _round_cone_distances(
    p: np.ndarray, a: np.ndarray, b: np.ndarray, ra: np.ndarray, rb: np.ndarray
) -> np.ndarray:
    """(N, c) exact signed distances from points (N, 3) to c round cones.

    A round cone is the convex hull of the balls ``(a, ra)`` and ``(b, rb)`` (a capsule when
    ``ra == rb``; needs ``|ra - rb| < |b - a|``). Quílez's formula, rewritten with two matrix
    products and no (N, c, 3) temporary: with ``l² = |b - a|²``, ``y = (p - a)·(b - a)`` and
    ``q = l² |p - a|² - y²`` (``l²`` times the squared distance to the axis), the point is
    nearest the ball at ``b``, the ball at ``a`` or the conical side.
    """
    ba = b - a
    l2 = np.einsum("ij,ij->i", ba, ba)
    rr = ra - rb
    a2 = l2 - rr * rr  # l² cos² of the half-angle
    y = p @ ba.T - np.einsum("ij,ij->i", a, ba)
    pa2 = np.einsum("ij,ij->i", p, p)[:, None] - 2.0 * (p @ a.T) + np.einsum("ij,ij->i", a, a)
    pa2 = np.maximum(pa2, 0.0)
    q = np.maximum(l2 * pa2 - y * y, 0.0)
    t = (np.sign(rr) * rr * rr) * q
    z = y - l2
    far = z * np.abs(z) * a2 > t
    near = y * np.abs(y) * a2 < t
    side = (np.sqrt(q * a2) + y * rr) / l2 - ra
    end = np.where(far, np.sqrt(np.maximum(pa2 - 2.0 * y + l2, 0.0)) - rb, np.sqrt(pa2) - ra)
    return np.where(far | near, end, side)


@dataclass(frozen=True)
class _Body:
    """The posed figure as round-cone pieces, blended in order by smooth minima."""

    a: np.ndarray  # (c, 3)
    b: np.ndarray  # (c, 3)
    ra: np.ndarray  # (c,)
    rb: np.ndarray  # (c,)
    blend: np.ndarray  # (c,) fillet size when piece p joins pieces 0..p-1
    bone: np.ndarray  # (c,) int64 bone of each piece

    def distances(self, points: np.ndarray) -> np.ndarray:
        return _round_cone_distances(points, self.a, self.b, self.ra, self.rb)

    def sdf(self, points: np.ndarray) -> np.ndarray:
        out = np.empty(points.shape[0])
        for start in range(0, points.shape[0], _CHUNK):
            d = self.distances(points[start : start + _CHUNK])
            acc = d[:, 0]
            for p in range(1, d.shape[1]):
                acc = _smooth_min(acc, d[:, p], float(self.blend[p]))
            out[start : start + d.shape[0]] = acc
        return out

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lower = np.minimum(self.a - self.ra[:, None], self.b - self.rb[:, None]).min(axis=0)
        upper = np.maximum(self.a + self.ra[:, None], self.b + self.rb[:, None]).max(axis=0)
        return lower, upper


#: Points per block when evaluating the body: blocks of (2048, c) stay in cache (4x faster
#: than 32k-point blocks on a 2-core laptop-class machine).
_CHUNK = 2048

#: Fillet size where a piece joins the body, as a fraction of the piece's radius at its joint.
FIGURE_BLEND = 0.75


def _pose_angles(pose: object, kind: str, names: tuple[str, ...]) -> tuple[str, np.ndarray]:
    b = len(names)
    if pose is None:
        return "rest", np.zeros((b, 3))
    if isinstance(pose, str):
        table = dict(_POSES[kind])
        if pose not in table:
            raise ValueError(
                f"pose: unknown {kind} pose (got {pose!r}); pass one of "
                f"{', '.join(name for name, _ in _POSES[kind])}, a mapping or a ({b}, 3) array"
            )
        return pose, _pose_angles(table[pose], kind, names)[1]
    if isinstance(pose, Mapping):
        angles = np.zeros((b, 3))
        for joint, rotvec in pose.items():
            if joint not in names:
                raise ValueError(
                    f"pose: unknown {kind} joint (got {joint!r}); joints are {', '.join(names)}"
                )
            r = np.asarray(rotvec, dtype=np.float64)
            if r.shape != (3,) or not np.isfinite(r).all():
                raise ValueError(
                    f"pose: rotation of {joint!r} must be a finite rotation vector of shape (3,) "
                    f"(got {r.tolist()}); pass axis * angle in radians"
                )
            angles[names.index(joint)] = r
        return "custom", angles
    angles = np.asarray(pose, dtype=np.float64)
    if angles.shape != (b, 3) or not np.isfinite(angles).all():
        raise ValueError(
            f"pose: expected a finite ({b}, 3) array of rotation vectors (got shape "
            f"{angles.shape}); pass one axis * angle row per joint of {kind}"
        )
    return "custom", angles.copy()


@dataclass(frozen=True, eq=False)
class ArticulatedFigure:
    """A posed articulated figure with its ground truth. Build it with :func:`articulated_figure`.

    ``b`` is the number of bones (= joints: bone ``i`` is the rigid part that turns about
    joint ``i``), ``n`` the number of mesh vertices. Positions are in the figure's units
    (quadruped ~2.45 long, humanoid ~2.0 tall; x forward, y left, z up), arrays read-only.

    Attributes
    ----------
    mesh : Mesh
        Closed, genus 0, one component, outward-oriented; vertices on the implicit surface.
    kind : {"quadruped", "humanoid"}
    pose_name : str
        Standard pose name, or ``"custom"``.
    joint_names : tuple of str, length b
        Parents come before children; joint 0 is the root (``"spine"``).
    joint_parent : (b,) int64 ndarray
        Index of the parent joint, ``-1`` at the root.
    joint_positions : (b, 3) float64 ndarray
        Posed pivot of each bone (the root's is the lower end of the spine: the quadruped's
        rump, the humanoid's pelvis).
    rest_joint_positions : (b, 3) float64 ndarray
        The same in the rest pose.
    bone_tails : (b, 3) float64 ndarray
        Posed far end of each bone's axis (a foot, the tip of the snout, the top of the spine);
        bone ``i``'s axis is the segment ``joint_positions[i] → bone_tails[i]``.
    joint_radii : (b,) float64 ndarray
        Radius of the limb at each joint (the body's half-thickness there).
    angles : (b, 3) float64 ndarray
        The local rotation at each joint, a rotation vector (axis × angle, radians) in the
        rest frame about the rest joint position.
    bone_transforms : (b, 4, 4) float64 ndarray
        Rigid rest → pose transform of each bone (homogeneous, acting on column vectors):
        ``T[i] = T[parent] · Tr(j_i) · R(angles[i]) · Tr(−j_i)``. It maps the rest joint
        ``rest_joint_positions[i]`` to ``joint_positions[i]``, as does ``T[parent]``.
    bone_of_vertex : (n,) int64 ndarray
        The bone whose round-cone piece is nearest each vertex: the rigid part it moves with.
    articulated : (n,) bool ndarray
        Ground-truth articulated band: vertices closer than ``band * joint_radii[j]`` to the
        posed position of some non-root joint ``j`` (every non-root joint can bend; at the
        default ``band = 2`` the band covers the fillets, which deform between poses, and
        about half the surface; short bones such as necks lie inside it entirely). Every limb
        segment keeps a rigid part outside it, whose vertices lie on their bone's rest surface
        moved by ``bone_transforms`` (within 1.3 mean edge lengths of a rest vertex, measured
        over the standard poses).
    band : float
        The band width, in joint radii.
    """

    mesh: Mesh
    kind: str
    pose_name: str
    joint_names: tuple[str, ...]
    joint_parent: np.ndarray
    joint_positions: np.ndarray
    rest_joint_positions: np.ndarray
    bone_tails: np.ndarray
    joint_radii: np.ndarray
    angles: np.ndarray
    bone_transforms: np.ndarray
    bone_of_vertex: np.ndarray
    articulated: np.ndarray
    band: float

    @property
    def n_bones(self) -> int:
        return len(self.joint_names)

    _ARRAYS: ClassVar[tuple[str, ...]] = (
        "joint_parent",
        "joint_positions",
        "rest_joint_positions",
        "bone_tails",
        "joint_radii",
        "angles",
        "bone_transforms",
        "bone_of_vertex",
        "articulated",
    )

    def save(self, path: str | Path) -> None:
        """Write to ``.npz`` (arrays) with a JSON header for the names; no pickle."""
        meta = {
            "kind": self.kind,
            "pose_name": self.pose_name,
            "joint_names": list(self.joint_names),
            "band": self.band,
            "mesh_name": self.mesh.name,
        }
        np.savez(
            path,
            vertices=self.mesh.vertices,
            faces=self.mesh.faces,
            meta=np.array(json.dumps(meta)),
            **{k: getattr(self, k) for k in self._ARRAYS},
        )

    @classmethod
    def load(cls, path: str | Path) -> ArticulatedFigure:
        """Read what :meth:`save` wrote (the mesh passes the gate again)."""
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            mesh = Mesh.from_arrays(data["vertices"], data["faces"], name=meta["mesh_name"])
            arrays = {k: _frozen_copy(data[k]) for k in cls._ARRAYS}
        return cls(
            mesh=mesh,
            kind=meta["kind"],
            pose_name=meta["pose_name"],
            joint_names=tuple(meta["joint_names"]),
            band=float(meta["band"]),
            **arrays,
        )


def _frozen_copy(a: np.ndarray) -> np.ndarray:
    return readonly(np.array(a, copy=True))


#: Default figure resolution: grid cells along the longest side of the rest pose.
FIGURE_RESOLUTION = 38


def articulated_figure(
    pose: str | Mapping[str, ArrayLike] | ArrayLike | None = None,
    *,
    kind: FigureKind = "quadruped",
    resolution: int = FIGURE_RESOLUTION,
    seed: int | None = 0,
    band: float = 2.0,
    proportions: FigureProportions | None = None,
) -> ArticulatedFigure:
    """A watertight genus-0 articulated figure in a pose, meshed on its own grid.

    The body is the smooth union (polynomial smooth minimum, fillet ``FIGURE_BLEND`` times the
    joining limb's radius) of round cones attached to the bones, posed by forward kinematics.
    Its zero level set is meshed by marching tetrahedra on a grid shifted by a seeded sub-cell
    offset, then smoothed and Delaunay-flipped (module docstring), so two poses, or one pose
    with two seeds, have different vertex counts and triangulations. Bending a joint moves rigid
    parts and reshapes only the fillets: poses are near-isometric (bone lengths exact, areas
    within ~2%, the standard poses measured at 1.5% for the quadruped, 2.1% for the humanoid).

    Parameters
    ----------
    pose : str, mapping, (b, 3) array_like or None, default None
        ``None`` for the rest pose, a name from :func:`figure_pose_names`, a mapping from
        joint name (:func:`figure_joint_names`) to a rotation vector (3,), or a (b, 3) array
        of rotation vectors (axis × angle, radians, rest frame, about the rest joint).
        Large rotations can make limbs touch and change the topology (then ``ValueError``).
    kind : {"quadruped", "humanoid"}, default "quadruped"
    resolution : int, default 38
        Grid cells along the longest side of the rest pose's bounding box; the vertex count
        grows as ``resolution²``: quadruped about 5.2k at 38 and 21k at 76, humanoid 4k at
        38 and 16k at 76. Below about 30 thin limbs may break up (``ValueError``).
    seed : int or None, default 0
        Seeds the grid offset (``None``: no offset). Same arguments, same arrays.
    band : float, default 2.0
        Width of the ground-truth articulated band, in joint radii.
    proportions : FigureProportions, optional
        Another build of the same kind (longer legs, a shorter neck, a stockier body): the
        same joints and the same ``pose`` give the same joint rotations, so two figures of
        different proportions in one pose are a pose transfer's ground truth. Default: the
        standard build (``None`` and ``FigureProportions()`` give identical arrays).

    Returns
    -------
    ArticulatedFigure

    Raises
    ------
    ValueError
        Unknown kind, pose or joint; badly shaped rotations; a resolution too coarse (or a pose
        so extreme) that the mesh is not one closed genus-0 surface.
    """
    bones = _bones(kind)
    if proportions is not None:
        if not isinstance(proportions, FigureProportions):
            raise ValueError(
                f"proportions: expected a FigureProportions (got {type(proportions).__name__})"
            )
        if proportions != FigureProportions():
            bones = _proportioned(bones, proportions)
    res = _positive_int(resolution, "resolution", 16)
    width = _positive_float(band, "band")
    names = tuple(bn.name for bn in bones)
    parent = np.array([-1 if bn.parent is None else names.index(bn.parent) for bn in bones])
    pose_name, angles = _pose_angles(pose, str(kind), names)
    rest = np.array([bn.head for bn in bones], dtype=np.float64)
    rotation = _rotation_matrices(angles)
    transforms = np.zeros((len(bones), 4, 4))
    for i in range(len(bones)):
        local = np.eye(4)
        local[:3, :3] = rotation[i]
        local[:3, 3] = rest[i] - rotation[i] @ rest[i]
        transforms[i] = local if parent[i] < 0 else transforms[parent[i]] @ local

    pieces = [(i, piece) for i, bn in enumerate(bones) for piece in bn.pieces]
    bone_of_piece = np.array([i for i, _ in pieces], dtype=np.int64)
    a = np.array([pc[0] for _, pc in pieces], dtype=np.float64)
    b = np.array([pc[1] for _, pc in pieces], dtype=np.float64)
    ra = np.array([pc[2] for _, pc in pieces], dtype=np.float64)
    rb = np.array([pc[3] for _, pc in pieces], dtype=np.float64)
    rest_body = _Body(a, b, ra, rb, FIGURE_BLEND * ra, bone_of_piece)
    lower, upper = rest_body.bounds()
    h = float((upper - lower).max()) / res
    posed_a = np.einsum("cij,cj->ci", transforms[bone_of_piece, :3, :3], a)
    posed_b = np.einsum("cij,cj->ci", transforms[bone_of_piece, :3, :3], b)
    shift = transforms[bone_of_piece, :3, 3]
    body = _Body(posed_a + shift, posed_b + shift, ra, rb, FIGURE_BLEND * ra, bone_of_piece)
    lower, upper = body.bounds()
    v, f = _mesh_implicit(body.sdf, lower, upper, h, offset=_grid_offset(seed, h))
    label = f"{kind}-{pose_name}"
    mesh = _checked_surface(v, f, genus=0, name=label, what=f"{kind} in pose {pose_name!r}")

    joints = np.einsum("bij,bj->bi", transforms[:, :3, :3], rest) + transforms[:, :3, 3]
    tails = np.array([bn.tail for bn in bones], dtype=np.float64)
    tails = np.einsum("bij,bj->bi", transforms[:, :3, :3], tails) + transforms[:, :3, 3]
    radii = np.array([bn.radius for bn in bones], dtype=np.float64)
    bone_of_vertex = bone_of_piece[np.argmin(body.distances(mesh.vertices), axis=1)]
    bending = np.flatnonzero(parent >= 0)
    dist = np.linalg.norm(mesh.vertices[:, None, :] - joints[None, bending, :], axis=2)
    articulated = (dist < width * radii[bending][None, :]).any(axis=1)
    return ArticulatedFigure(
        mesh=mesh,
        kind=str(kind),
        pose_name=pose_name,
        joint_names=names,
        joint_parent=_frozen_copy(parent.astype(np.int64)),
        joint_positions=_frozen_copy(joints),
        rest_joint_positions=_frozen_copy(rest),
        bone_tails=_frozen_copy(tails),
        joint_radii=_frozen_copy(radii),
        angles=_frozen_copy(angles),
        bone_transforms=_frozen_copy(transforms),
        bone_of_vertex=_frozen_copy(bone_of_vertex),
        articulated=_frozen_copy(articulated),
        band=width,
    )


def figure_poses(
    n: int = 4,
    *,
    kind: FigureKind = "quadruped",
    seed: int | None = 0,
    resolution: int = FIGURE_RESOLUTION,
    band: float = 2.0,
    proportions: FigureProportions | None = None,
) -> list[ArticulatedFigure]:
    """The first ``n`` standard poses of a figure (pose 0 is the rest pose), each meshed anew.

    Pose ``i`` is ``articulated_figure(figure_pose_names(kind)[i], seed=seed + i, ...)``
    (``seed=None``: no grid offset for any), so the grids differ between poses.

    Parameters
    ----------
    n : int, default 4
        Number of poses, 1 to ``len(figure_pose_names(kind))`` (5).
    kind, seed, resolution, band, proportions
        As in :func:`articulated_figure`.

    Returns
    -------
    list of ArticulatedFigure
    """
    names = figure_pose_names(kind)
    count = _positive_int(n, "n", 1)
    if count > len(names):
        raise ValueError(
            f"n: only {len(names)} standard {kind} poses exist (got n={count}); pass n <= "
            f"{len(names)} or build more with articulated_figure(pose=...)"
        )
    return [
        articulated_figure(
            names[i],
            kind=kind,
            resolution=resolution,
            seed=None if seed is None else seed + i,
            band=band,
            proportions=proportions,
        )
        for i in range(count)
    ]
