"""Fitting a rig pose to target positions of the rest vertices (robust Gauss-Newton on the
skinned mesh), and getting those targets from an analysis pose or a new, unregistered mesh."""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sps
from threadpoolctl import threadpool_limits

from ..errors import RigError
from ..mesh import Mesh
from . import _quat
from .model import Pose, Rig, dominant_joint

__all__ = ["fit_pose", "pose_targets"]

#: Gauss-Newton iterations of a pose fit (each one a 3J + 3 linear solve); the energy usually
#: stops falling after 5-10.
FIT_ITERATIONS = 15

#: A fit stops when an iteration lowers the robust energy by less than this fraction.
FIT_TOL = 1e-5

#: Residuals beyond this many robust standard deviations (1.4826 median absolute residual)
#: are down-weighted (Cauchy weights): a correspondence's few wrong matches must not pull
#: the pose.
ROBUST_SCALE = 3.0


@dataclass(frozen=True)
class _Kinematics:
    """What a fit needs of a rig (so that the weight learning can fit before a Rig exists)."""

    rest: np.ndarray  # (n, 3)
    joints: np.ndarray  # (J, 3)
    parents: np.ndarray  # (J,)
    subtree: np.ndarray  # (J, J) float: S[j, k] = 1 if j is k or a descendant of k

    @classmethod
    def of(cls, rest: np.ndarray, joints: np.ndarray, parents: np.ndarray) -> _Kinematics:
        nj = joints.shape[0]
        s = np.eye(nj)
        for j in range(nj):  # parents come before children
            k = parents[j]
            while k >= 0:
                s[j, k] = 1.0
                k = parents[k]
        return cls(rest, joints, parents, s)


def _fk(kin: _Kinematics, rot: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c, par = kin.joints, kin.parents
    rw = np.empty_like(rot)
    p = np.empty_like(c)
    for j in range(c.shape[0]):
        k = par[j]
        if k < 0:
            rw[j], p[j] = rot[j], c[j] + trans
        else:
            rw[j] = rw[k] @ rot[j]
            p[j] = p[k] + rw[k] @ (c[j] - c[k])
    return rw, p


def _cauchy(res: np.ndarray) -> np.ndarray:
    r = np.linalg.norm(res, axis=-1)
    sigma = max(ROBUST_SCALE * 1.4826 * float(np.median(r)), 1e-12 * float(r.max()), 1e-300)
    return 1.0 / (1.0 + (r / sigma) ** 2)


def _initial(kin: _Kinematics, label: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Top-down rigid fit: the root's vertices by a free rigid motion, every other joint's by a
    rotation about its (already placed) pivot; joints with fewer than 6 vertices keep their
    parent's frame."""
    x, c, par = kin.rest, kin.joints, kin.parents
    nj = c.shape[0]
    rot = np.broadcast_to(np.eye(3), (nj, 3, 3)).copy()
    rw = np.empty_like(rot)
    p = np.empty_like(c)
    for j in range(nj):
        sel = np.flatnonzero(label == j)
        if par[j] < 0:
            if sel.size < 6:
                sel = np.arange(x.shape[0])
            xm, ym = x[sel].mean(axis=0), y[sel].mean(axis=0)
            r = _quat.kabsch(x[sel] - xm, y[sel] - ym, np.ones(sel.size))
            rot[j], rw[j] = r, r
            p[j] = r @ (c[j] - xm) + ym
            continue
        k = par[j]
        p[j] = p[k] + rw[k] @ (c[j] - c[k])
        if sel.size >= 6:
            rw[j] = _quat.kabsch(x[sel] - c[j], y[sel] - p[j], np.ones(sel.size))
        else:
            rw[j] = rw[k]
        rot[j] = rw[k].T @ rw[j]
    root = int(np.flatnonzero(par < 0)[0])
    return rot, p[root] - c[root]


def _skin(
    kin: _Kinematics, w: sps.csr_matrix, rw: np.ndarray, p: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Skinned vertices (n, 3), each non-zero's transformed point (nnz, 3) and the
    non-zeros' rows, columns and values (in CSR order)."""
    rows = np.repeat(np.arange(w.shape[0]), np.diff(w.indptr))
    cols, vals = w.indices, w.data
    x = kin.rest
    u = np.einsum("kab,kb->ka", rw[cols], x[rows] - kin.joints[cols]) + p[cols]
    n = x.shape[0]
    v = np.stack([np.bincount(rows, vals * u[:, a], minlength=n) for a in range(3)], axis=1)
    return v, u, rows, cols, vals


#: A pose has 3J + 3 unknowns: its Gauss-Newton iterations run on this many vertices (every
#: k-th vertex, plus up to 50 of each joint's own so that small bones stay determined); the
#: residuals returned are over all vertices.
FIT_SAMPLES = 2500


def _sample(w: sps.csr_matrix) -> np.ndarray | None:
    n = w.shape[0]
    if n <= FIT_SAMPLES:
        return None
    own = dominant_joint(w)
    order = np.argsort(own, kind="stable")
    first = np.searchsorted(own[order], np.arange(w.shape[1]))
    rank = np.arange(n) - first[own[order]]
    per_joint = order[rank < 50]
    stride = np.arange(0, n, int(np.ceil(n / FIT_SAMPLES)))
    return np.union1d(stride, per_joint)


def fit_targets(
    kin: _Kinematics,
    w: sps.csr_matrix,
    y: np.ndarray,
    *,
    init: tuple[np.ndarray, np.ndarray] | None = None,
    iterations: int = FIT_ITERATIONS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local rotations (J, 3, 3), root translation (3,) and per-vertex residual vectors (n, 3)
    of the skinned rest mesh best matching ``y`` (robust, Levenberg-Marquardt damped; on
    :data:`FIT_SAMPLES` vertices)."""
    w = sps.csr_matrix(w)
    w.sum_duplicates()
    w.sort_indices()
    sample = _sample(w)
    if sample is None:
        return _fit_targets(kin, w, y, init=init, iterations=iterations)
    sub = _Kinematics(kin.rest[sample], kin.joints, kin.parents, kin.subtree)
    rot, trans, _ = _fit_targets(sub, w[sample], y[sample], init=init, iterations=iterations)
    rw, p = _fk(kin, rot, trans)
    v = _skin(kin, w, rw, p)[0]
    return rot, trans, v - y


def _point_equations(a: np.ndarray, rho: np.ndarray, res: np.ndarray) -> tuple:
    """Gauss-Newton normal equations (H (3J+3, 3J+3), g (3J+3,)) of ``sum_i rho_i |r_i|^2``
    over world rotation increments about the pivots and the root translation, from the lever
    arms ``a`` (n, J, 3) (:func:`_lever_arms`) and residuals ``res`` (n, 3), without forming
    the Jacobian: d v_i / d delta_k = -[a_ik]x and d v_i / d t = I give
    H_kl = sum rho ((a_ik . a_il) I - a_il a_ik^T), H_kt = [sum rho a_ik]x, H_tt = sum rho I,
    g_k = sum rho a_ik x r_i, g_t = sum rho r_i."""
    n, nj, _ = a.shape
    af = a.reshape(n, 3 * nj)
    m = (af * rho[:, None]).T @ af  # (3J, 3J)
    mb = m.reshape(nj, 3, nj, 3).transpose(0, 2, 1, 3)  # (J, J, 3, 3): M_kl
    tr = np.trace(mb, axis1=2, axis2=3)
    hb = tr[:, :, None, None] * np.eye(3) - np.swapaxes(mb, 2, 3)
    h = np.zeros((3 * nj + 3, 3 * nj + 3))
    h[: 3 * nj, : 3 * nj] = hb.transpose(0, 2, 1, 3).reshape(3 * nj, 3 * nj)
    sk = _quat.skew(np.einsum("i,ika->ka", rho, a))  # (J, 3, 3)
    h[: 3 * nj, 3 * nj :] = sk.reshape(3 * nj, 3)
    h[3 * nj :, : 3 * nj] = h[: 3 * nj, 3 * nj :].T
    h[3 * nj :, 3 * nj :] = rho.sum() * np.eye(3)
    rr = res * rho[:, None]
    c = (af.T @ rr).reshape(nj, 3, 3)  # sum_i a_ik r_i^T
    cross = np.stack([c[:, 1, 2] - c[:, 2, 1], c[:, 2, 0] - c[:, 0, 2], c[:, 0, 1] - c[:, 1, 0]], 1)
    return h, np.concatenate([cross.reshape(-1), rr.sum(axis=0)])


def _fit_targets(
    kin: _Kinematics,
    w: sps.csr_matrix,
    y: np.ndarray,
    *,
    init: tuple[np.ndarray, np.ndarray] | None = None,
    iterations: int = FIT_ITERATIONS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local rotations (J, 3, 3), root translation (3,) and per-vertex residual vectors (n, 3)
    of the skinned rest mesh best matching ``y`` (robust, Levenberg-Marquardt damped)."""
    nj = kin.joints.shape[0]
    n = kin.rest.shape[0]
    w = sps.csr_matrix(w)
    w.sum_duplicates()
    w.sort_indices()
    if init is None:
        label = dominant_joint(w)
        rot, trans = _initial(kin, label, y)
    else:
        rot, trans = init[0].copy(), init[1].copy()
    rw, p = _fk(kin, rot, trans)
    v, u, _rows, cols, vals = _skin(kin, w, rw, p)
    res = v - y
    rho = _cauchy(res)
    energy = float(np.sum(rho * np.sum(res**2, axis=1)))
    lam = 1e-6
    ws = w @ sps.csr_matrix(kin.subtree)  # (n, J): weight of each joint's subtree
    ws = ws.toarray()
    for _ in range(iterations):
        # a[i, k] = sum_{j in subtree(k)} w_ij (u_ij - p_k)
        wu = [sps.csr_matrix((vals * u[:, d], cols, w.indptr), shape=(n, nj)) for d in range(3)]
        a = np.stack([(m @ kin.subtree) - ws * p[None, :, d] for d, m in enumerate(wu)], -1)
        h, g = _point_equations(a, rho, res)
        scale = np.maximum(np.diag(h), 1e-12 * (np.trace(h) + 1e-300))
        improved = False
        for _try in range(6):
            step = np.linalg.solve(h + lam * np.diag(scale), -g)
            d_rot = _quat.rotvec_to_matrix(step[: 3 * nj].reshape(nj, 3))
            new_rot = np.empty_like(rot)
            for j in range(nj):
                k = kin.parents[j]
                if k < 0:
                    new_rot[j] = d_rot[j] @ rot[j]
                else:
                    new_rot[j] = rw[k].T @ d_rot[j] @ rw[k] @ rot[j]
            new_trans = trans + step[3 * nj :]
            nrw, np_ = _fk(kin, new_rot, new_trans)
            nv, nu, *_ = _skin(kin, w, nrw, np_)
            nres = nv - y
            e = float(np.sum(rho * np.sum(nres**2, axis=1)))
            if e < energy:
                rot, trans, rw, p, u, res = new_rot, new_trans, nrw, np_, nu, nres
                lam = max(lam / 10, 1e-9)
                improved = True
                break
            lam *= 10
        if not improved:
            break
        rho = _cauchy(res)
        e_new = float(np.sum(rho * np.sum(res**2, axis=1)))
        if abs(energy - e_new) <= FIT_TOL * max(energy, 1e-300):
            energy = e_new
            break
        energy = e_new
    # re-orthonormalize
    rot = _quat.to_matrix(_quat.from_matrix(rot))
    return rot, trans, res


#: Rounds of articulated ICP after the fit to the correspondence's targets: each round finds
#: every (sampled) skinned vertex's nearest point of the target surface and takes one damped
#: Gauss-Newton step of the point-to-plane energy (plus the correspondence prior below). A
#: correspondence's matches slide along the surface by up to a few percent of the diagonal,
#: which no pose explains; the target surface itself says where the skin must lie.
ICP_ROUNDS = 15

#: A closest point is used only where the skinned normal and the surface normal there agree
#: within this angle (degrees): not onto the facing side of a touching limb.
SNAP_MAX_ANGLE = 60.0


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals of (vertices, faces), (n, 3) float64."""
    fn = np.cross(
        vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]
    )
    idx = faces.reshape(-1)
    rep = np.repeat(fn, 3, axis=0)
    nv = vertices.shape[0]
    n = np.stack([np.bincount(idx, rep[:, a], minlength=nv) for a in range(3)], axis=1)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


@dataclass(frozen=True)
class Surface:
    """A target pose's surface, scaled to the reference's size, for the closest points."""

    vertices: np.ndarray
    normals: np.ndarray
    tree: object

    @classmethod
    def of(cls, vertices: np.ndarray, faces: np.ndarray) -> Surface:
        from scipy.spatial import cKDTree

        return cls(vertices, vertex_normals(vertices, faces), cKDTree(vertices))

    def closest(
        self, points: np.ndarray, normals: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For every point: the surface normal ``n`` (of the nearest surface vertex), the
        point's projection on that vertex's tangent plane, and whether the normals agree
        within :data:`SNAP_MAX_ANGLE` (shapes (p, 3), (p, 3), (p,))."""
        _, k = self.tree.query(points)  # type: ignore[attr-defined]
        nk = self.normals[k]
        q = points - nk * np.sum(nk * (points - self.vertices[k]), axis=1, keepdims=True)
        ok = np.sum(nk * normals, axis=1) > np.cos(np.radians(SNAP_MAX_ANGLE))
        return nk, q, ok


def _robust_scale(r: np.ndarray) -> float:
    return max(ROBUST_SCALE * 1.4826 * float(np.median(r)), 1e-12 * float(r.max()), 1e-300)


def _lever_arms(
    kin: _Kinematics, w: sps.csr_matrix, u: np.ndarray, p: np.ndarray, cols: np.ndarray
) -> np.ndarray:
    """a[i, k] = sum_{j in subtree(k)} w_ij (u_ij - p_k), (n, J, 3): a small world rotation
    ``delta`` of joint k about its pivot moves skinned vertex i by ``delta x a[i, k]``."""
    n, nj = w.shape
    ws = (w @ sps.csr_matrix(kin.subtree)).toarray()
    out = np.empty((n, nj, 3))
    for d in range(3):
        m = sps.csr_matrix((w.data * u[:, d], cols, w.indptr), shape=(n, nj))
        out[:, :, d] = (m @ kin.subtree) - ws * p[None, :, d]
    return out


def _update(
    kin: _Kinematics, rot: np.ndarray, trans: np.ndarray, rw: np.ndarray, step: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Apply world-frame rotation increments (3 per joint, about its pivot) and a root
    translation increment to local rotations."""
    nj = rot.shape[0]
    d_rot = _quat.rotvec_to_matrix(step[: 3 * nj].reshape(nj, 3))
    new = np.empty_like(rot)
    for j in range(nj):
        k = kin.parents[j]
        new[j] = d_rot[j] @ rot[j] if k < 0 else rw[k].T @ d_rot[j] @ rw[k] @ rot[j]
    return new, trans + step[3 * nj :]


def _icp_energy(
    v: np.ndarray,
    normals: np.ndarray,
    q: np.ndarray,
    rho_n: np.ndarray,
    y: np.ndarray,
    rho_p: np.ndarray,
) -> float:
    e_n = np.sum(rho_n * np.sum(normals * (v - q), axis=1) ** 2)
    return float(e_n + np.sum(rho_p * np.sum((v - y) ** 2, axis=1)))


def _icp(
    kin: _Kinematics,
    w: sps.csr_matrix,
    faces: np.ndarray,
    y: np.ndarray,
    surface: Surface,
    rot: np.ndarray,
    trans: np.ndarray,
    rounds: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Articulated point-to-plane ICP from (rot, trans).

    Energy: ``sum_i rho_i (n_i . (v_i - q_i))^2 / s_n^2 + sum_i rho'_i |v_i - y_i|^2 / s_p^2``
    with ``q_i, n_i`` the skinned vertex's closest surface point and normal (pairs whose normals
    disagree dropped), ``y_i`` the correspondence's target, Cauchy weights ``rho`` and each term
    divided by its robust variance at the start (``s_n``, ``s_p``: :data:`ROBUST_SCALE` times
    the robust standard deviation): the surface fixes the skin's normal position, the
    correspondence only the slides the surface leaves free (inverse-variance weighting: no
    constant to choose). One Levenberg-Marquardt step per round on :data:`FIT_SAMPLES`
    vertices, closest points found anew every round.
    """
    sample = _sample(w)
    if sample is None:
        sample = np.arange(w.shape[0])
    ws = w[sample]
    sub = _Kinematics(kin.rest[sample], kin.joints, kin.parents, kin.subtree)
    ys = y[sample]
    nj = kin.joints.shape[0]
    lam = 1e-4
    s_n = s_p = 0.0
    for it in range(rounds):
        rw, p = _fk(kin, rot, trans)
        v_full = _skin(kin, w, rw, p)[0]
        v = v_full[sample]
        normals, q, ok = surface.closest(v, vertex_normals(v_full, faces)[sample])
        dn = np.sum(normals * (v - q), axis=1)  # signed distance to the tangent plane
        dist = np.abs(dn)
        dp = v - ys
        if it == 0:
            s_n = _robust_scale(dist[ok]) if ok.any() else 1.0
            s_p = _robust_scale(np.linalg.norm(dp, axis=1))
        rho_n = ok / (1.0 + (dist / s_n) ** 2) / s_n**2
        rho_p = 1.0 / (1.0 + (np.linalg.norm(dp, axis=1) / s_p) ** 2) / s_p**2

        _, u, _rows, cols, _vals = _skin(sub, ws, rw, p)
        a = _lever_arms(sub, ws, u, p, cols)  # (s, J, 3)
        # plane rows: d(n . v)/d delta_k = a_k x n, d/dt = n
        jac = np.concatenate([np.cross(a, normals[:, None, :]).reshape(-1, 3 * nj), normals], 1)
        h, g = _point_equations(a, rho_p, dp)
        h += (jac * rho_n[:, None]).T @ jac
        g += jac.T @ (rho_n * dn)
        e0 = _icp_energy(v, normals, q, rho_n, ys, rho_p)
        scale = np.maximum(np.diag(h), 1e-12 * (np.trace(h) + 1e-300))
        for _try in range(6):
            step = np.linalg.solve(h + lam * np.diag(scale), -g)
            new_rot, new_trans = _update(kin, rot, trans, rw, step)
            nrw, npos = _fk(kin, new_rot, new_trans)
            if _icp_energy(_skin(sub, ws, nrw, npos)[0], normals, q, rho_n, ys, rho_p) < e0:
                rot, trans = new_rot, new_trans
                lam = max(lam / 10, 1e-9)
                break
            lam *= 10
        else:
            break
    return _quat.to_matrix(_quat.from_matrix(rot)), trans


def fit_surface(
    kin: _Kinematics,
    w: sps.csr_matrix,
    faces: np.ndarray,
    y: np.ndarray,
    surface: Surface | None,
    *,
    init: tuple[np.ndarray, np.ndarray] | None = None,
    iterations: int = FIT_ITERATIONS,
    rounds: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`fit_targets` to the correspondence's targets ``y`` (skipped when ``init`` is
    given), then ``rounds`` (default :data:`ICP_ROUNDS`) of articulated ICP on ``surface``.

    Returns rotations, translation, residuals against the final targets and those targets:
    every skinned vertex moved onto the tangent plane of its closest surface point (the
    correspondence's target where the normals disagree) — the pose's positions the weights
    are learnt from.
    """
    w = sps.csr_matrix(w)
    w.sum_duplicates()
    w.sort_indices()
    if init is None or surface is None:
        rot, trans, res = fit_targets(kin, w, y, init=init, iterations=iterations)
        if surface is None:
            return rot, trans, res, y
    else:
        rot, trans = init[0].copy(), init[1].copy()
    rot, trans = _icp(
        kin, w, faces, y, surface, rot, trans, ICP_ROUNDS if rounds is None else rounds
    )
    rw, p = _fk(kin, rot, trans)
    v = _skin(kin, w, rw, p)[0]
    _, q, ok = surface.closest(v, vertex_normals(v, faces))
    target = np.where(ok[:, None], q, y)
    return rot, trans, v - target, target


def pose_targets(rig: Rig, target: object) -> np.ndarray:
    """Where every rest vertex of ``rig`` lies in ``target``, (n, 3) float64.

    ``target`` is a pose index of the rig's analysis (its matched positions), a new
    unregistered :class:`~spectralpose.mesh.Mesh` of the same model (matched to the reference
    with the analysis' correspondence: its spectrum, a Shape-DNA check, the spectral map and
    the mirror fix; scaled to the reference's size), or an (n, 3) array of positions.
    """
    analysis = rig.analysis
    if isinstance(target, (int, np.integer)) and not isinstance(target, bool):
        if analysis is None:
            raise RigError(
                "target: a pose index needs the rig's analysis (this rig has none); pass a Mesh "
                "or an (n, 3) array of positions"
            )
        n_poses = len(analysis.meshes)
        if not -n_poses <= int(target) < n_poses:
            raise RigError(f"target: pose index {int(target)} out of range for {n_poses} poses")
        return analysis.matched_positions()[int(target)]
    if isinstance(target, Mesh):
        return _match_mesh(rig, target)
    y = np.asarray(target, dtype=np.float64)
    if y.shape != rig.rest_vertices.shape:
        raise RigError(
            f"target: expected a pose index, a Mesh or ({rig.n_vertices}, 3) positions (got "
            f"{type(target).__name__} of shape {getattr(y, 'shape', None)})"
        )
    if not np.all(np.isfinite(y)):
        raise RigError("target: positions contain NaN or inf; pass finite positions")
    return y


def _surface_of(rig: Rig, target: object) -> Surface | None:
    """The target's own surface (scaled like its targets), None for bare positions."""
    analysis = rig.analysis
    if isinstance(target, (int, np.integer)) and not isinstance(target, bool):
        mesh = analysis.meshes[int(target)]
    elif isinstance(target, Mesh):
        mesh = target.main_component(what="target")
    else:
        return None
    scale = np.sqrt(mesh.area / analysis.reference.area)
    return Surface.of(mesh.vertices / scale, mesh.faces)


def _match_mesh(rig: Rig, mesh: Mesh) -> np.ndarray:
    from ..pose import analysis as an
    from ..pose.correspondence import (
        POLISH_K,
        intrinsic_symmetry,
        map_orientation,
        polish_correspondence,
    )
    from ..spectral.dna import shape_dna, shape_dna_distance
    from ..spectral.spectrum import LaplaceOperator

    analysis = rig.analysis
    if analysis is None:
        raise RigError(
            "target: matching a new mesh needs the rig's analysis (build_rig(analysis)); "
            "pass (n, 3) positions instead"
        )
    ref_mesh = analysis.reference
    params = analysis.parameters
    schedules = params.schedules
    pose = mesh.main_component(what="target")
    k = max(max(kk for kk, _ in schedules), 11)
    if k >= pose.n_vertices:
        raise RigError(f"target: {pose.n_vertices} vertices are too few for {k} eigenpairs")
    k = max(k, min(POLISH_K, pose.n_vertices - 1, ref_mesh.n_vertices - 1))  # as the analysis
    with threadpool_limits(1):
        ref_spec = _reference_spectrum(rig, k)
        spec = LaplaceOperator(pose).spectrum(k, tol=an.SPECTRUM_TOL, threads=an.SPECTRUM_THREADS)
    dna_ref = shape_dna(ref_spec, 10, normalization="area")
    norm = shape_dna_distance(dna_ref, np.zeros_like(dna_ref))
    dist = shape_dna_distance(dna_ref, shape_dna(spec, 10, normalization="area")) / norm
    if dist > an.DIFFERENT_MODEL_RTOL:
        raise RigError(
            f"target: its Shape-DNA differs from the rig's reference by {dist:.2f} (relative; "
            f"poses of one model stay below {an.DIFFERENT_MODEL_RTOL}); pass a pose of the "
            "model the rig was built from"
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        corr, _ = an._match(
            an._for_matching(ref_spec, schedules),
            an._for_matching(spec, schedules),
            ref_mesh,
            pose,
            schedules,
        )
    # as the analysis does: a map far more distorted than the analysis' (or any map of a
    # rotationally symmetric reference) gets the wider search (rotations of near-degenerate
    # eigenfunction pairs); the least distorted map wins
    ref_index = params.reference
    others = [d for i, d in enumerate(analysis.map_distortion) if i != ref_index]
    med = float(np.median(others)) if others else np.inf
    ref_head = an._for_matching(ref_spec, schedules)
    pose_head = an._for_matching(spec, schedules)
    if corr.distortion > an.RETRY_DISTORTION * med or an._has_degenerate_pair(
        ref_head, an.RETRY_D_INIT
    ):
        pairs = tuple(an._near_degenerate_pairs(ref_head, pose_head, an.RETRY_D_INIT))
        grids = itertools.product(an.RETRY_ANGLES, repeat=len(pairs)) if pairs else [()]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for angles in grids:
                c, _ = an._match(
                    ref_head,
                    pose_head,
                    ref_mesh,
                    pose,
                    schedules,
                    an.RETRY_D_INIT,
                    pairs,
                    tuple(angles),
                )
                if c.distortion < corr.distortion:
                    corr = c
    with threadpool_limits(1):  # the analysis' last step on its maps
        match = polish_correspondence(
            ref_spec, spec, corr.match, pose_mesh=pose, k_start=max(kk for kk, _ in schedules)
        )
    if map_orientation(ref_mesh, pose, match) < an.MIRRORED_BELOW:
        with threadpool_limits(1):
            sym = intrinsic_symmetry(ref_spec, ref_mesh)
        if sym is not None:
            match = match[sym]
    return pose.vertices[match] / np.sqrt(spec.area / ref_spec.area)


def _reference_spectrum(rig: Rig, k: int) -> Any:
    from ..spectral.spectrum import LaplaceOperator

    cache = rig.info.setdefault("_cache", {})
    spectra = getattr(rig.analysis, "spectra", None)
    ref = rig.analysis.parameters.reference
    if spectra is not None and spectra[ref].k >= k:
        return spectra[ref]
    if "spectrum" not in cache:
        from ..pose import analysis as an

        cache["spectrum"] = LaplaceOperator(rig.analysis.reference).spectrum(
            k, tol=an.SPECTRUM_TOL, threads=an.SPECTRUM_THREADS
        )
    return cache["spectrum"]


def fit_pose(rig: Rig, target: object, *, iterations: int = FIT_ITERATIONS) -> Pose:
    """The rig pose that best reproduces ``target``.

    Parameters
    ----------
    rig : Rig
    target : int, Mesh or (n, 3) array_like
        A pose index of the rig's analysis, a new unregistered mesh of the model, or the
        positions of the rest vertices (see :func:`pose_targets`).
    iterations : int, default FIT_ITERATIONS
        Gauss-Newton iterations.

    Returns
    -------
    Pose
        Local rotations and root translation; ``residual`` is the RMS distance between the
        skinned mesh and the targets.

    Raises
    ------
    RigError
        An index out of range, a mesh of another model (Shape-DNA check), positions of the
        wrong shape or not finite.
    """
    y = pose_targets(rig, target)
    surface = _surface_of(rig, target)
    kin = _Kinematics.of(rig.rest_vertices, rig.joint_positions, rig.parents)
    rot, trans, res, _ = fit_surface(kin, rig.weights, rig.faces, y, surface, iterations=iterations)
    return Pose(
        _quat.from_matrix(rot),
        trans,
        rig.joint_names,
        residual=float(np.sqrt(np.mean(np.sum(res**2, axis=1)))),
    )
