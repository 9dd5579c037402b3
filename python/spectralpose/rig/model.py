"""The rig and its poses: frozen dataclasses, forward kinematics, linear and dual-quaternion
skinning.

Conventions. Joint ``j`` has a rest (bind) position ``c_j`` and no rest rotation (the bind pose
has every joint frame axis-aligned, so a glTF inverse bind matrix is a pure translation
``T(-c_j)``). A :class:`Pose` holds each joint's *local* rotation (relative to its parent's
frame) as a unit quaternion ``(w, x, y, z)`` and the root's translation. Forward kinematics:
``Rw_root = R_root``, ``p_root = c_root + translation``; ``Rw_j = Rw_parent R_j``,
``p_j = p_parent + Rw_parent (c_j - c_parent)``. Joint ``j`` moves a rest point ``x`` to
``Rw_j (x - c_j) + p_j``; linear blend skinning sums these with the vertex's weights.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import scipy.sparse as sps

from ..errors import RigError
from . import _quat

if TYPE_CHECKING:
    from ..mesh import Mesh

__all__ = ["Pose", "Rig", "Skinning"]

Skinning = Literal["lbs", "dqs"]


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Pose:
    """A pose of a :class:`Rig`.

    Attributes
    ----------
    rotations : (J, 4) float64 ndarray
        Local rotation of every joint relative to its parent's frame, unit quaternions
        ``(w, x, y, z)`` (normalized on construction).
    translation : (3,) float64 ndarray
        Displacement of the root joint from its rest position.
    joint_names : tuple of str
        The rig's joint names (a pose of another rig is refused by :meth:`Rig.deform`).
    residual : float
        For a fitted pose, the RMS distance between the skinned rest mesh and the targets it
        was fitted to (NaN otherwise).
    """

    rotations: np.ndarray
    translation: np.ndarray
    joint_names: tuple[str, ...]
    residual: float = float("nan")

    def __post_init__(self) -> None:
        q = np.asarray(self.rotations, dtype=np.float64)
        t = np.asarray(self.translation, dtype=np.float64)
        n = len(self.joint_names)
        if q.shape != (n, 4):
            raise RigError(
                f"rotations: expected ({n}, 4) quaternions, one per joint (got {q.shape}); "
                "pass (w, x, y, z) per joint of the rig"
            )
        if t.shape != (3,):
            raise RigError(f"translation: expected shape (3,) (got {t.shape})")
        bad = ~np.all(np.isfinite(q), axis=1)
        norm = np.linalg.norm(np.where(bad[:, None], 0.0, q), axis=1)
        bad |= norm < 1e-12
        if bad.any():
            raise RigError(
                f"rotations: {int(bad.sum())} joint rotation(s) are NaN/inf or zero (first: "
                f"joint {int(np.flatnonzero(bad)[0])}); pass unit quaternions (w, x, y, z)"
            )
        if not np.all(np.isfinite(t)):
            raise RigError(f"translation: not finite ({t.tolist()}); pass a finite (3,) vector")
        object.__setattr__(self, "rotations", _readonly(q / norm[:, None]))
        object.__setattr__(self, "translation", _readonly(t))
        object.__setattr__(self, "joint_names", tuple(self.joint_names))

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @classmethod
    def identity(cls, joint_names: tuple[str, ...]) -> Pose:
        """The bind pose: identity rotations, no translation."""
        q = np.zeros((len(joint_names), 4))
        q[:, 0] = 1
        return cls(q, np.zeros(3), tuple(joint_names))

    def _index(self, joint: int | str) -> int:
        if isinstance(joint, str):
            if joint not in self.joint_names:
                raise RigError(
                    f"joint: no joint named {joint!r}; use one of rig.joint_names or an index"
                )
            return self.joint_names.index(joint)
        j = int(joint)
        if not -self.n_joints <= j < self.n_joints:
            raise RigError(f"joint: index {j} out of range for {self.n_joints} joints")
        return j % self.n_joints

    def rotated(self, joint: int | str, axis: object, degrees: float) -> Pose:
        """This pose with ``joint`` turned by ``degrees`` about ``axis``.

        Parameters
        ----------
        joint : int or str
            Index or name of the joint.
        axis : (3,) array_like
            Rotation axis in the joint's parent frame (the world frame in the bind pose);
            need not be unit.
        degrees : float

        Returns
        -------
        Pose
            A new pose; its descendants follow the joint.
        """
        j = self._index(joint)
        a = np.asarray(axis, dtype=np.float64)
        if a.shape != (3,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) < 1e-12:
            raise RigError(f"axis: expected a finite non-zero (3,) vector (got {a.tolist()})")
        if not np.isfinite(degrees):
            raise RigError(f"degrees: not finite ({degrees!r}); pass an angle in degrees")
        q = np.array(self.rotations)
        q[j] = _quat.multiply(_quat.from_axis_angle(a, np.radians(degrees)), q[j])
        return Pose(q, self.translation, self.joint_names)


@dataclass(frozen=True, eq=False)
class Rig:
    """A skinned skeleton of a mesh. Build it with :func:`~spectralpose.rig.build_rig`.

    Attributes
    ----------
    rest_vertices : (n, 3) float64 ndarray
        The reference (bind) pose's vertices.
    faces : (m, 3) int64 ndarray
    joint_positions : (J, 3) float64 ndarray
        Rest position of every joint (the pivot its bone turns about); parents come before
        children, joint 0 is the root.
    parents : (J,) int64 ndarray
        Parent joint, ``-1`` at the root.
    joint_names : tuple of str, length J
    bone_tails : (J, 3) float64 ndarray
        Rest position of the far end of each joint's bone (a child's joint, or the end of a
        limb): for drawing and BVH end sites.
    weights : (n, J) float64 scipy.sparse.csr_matrix
        Skin weights: non-negative, each row sums to 1, at most ``max_influences`` per row.
    method : {"poses", "heat"}
        How the weights were obtained.
    info : dict
        Counts and timings of the build.
    """

    rest_vertices: np.ndarray
    faces: np.ndarray
    joint_positions: np.ndarray
    parents: np.ndarray
    joint_names: tuple[str, ...]
    bone_tails: np.ndarray
    weights: sps.csr_matrix
    method: str
    info: dict = field(default_factory=dict, repr=False)
    analysis: Any = field(default=None, repr=False)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def n_vertices(self) -> int:
        return int(self.rest_vertices.shape[0])

    @property
    def diagonal(self) -> float:
        """The rest mesh's bounding-box diagonal."""
        return float(np.linalg.norm(np.ptp(self.rest_vertices, axis=0)))

    # --- kinematics --------------------------------------------------------------------
    def check_pose(self, pose: object) -> Pose:
        if not isinstance(pose, Pose):
            raise RigError(f"pose: expected a rig Pose (got {type(pose).__name__})")
        if pose.joint_names != self.joint_names:
            raise RigError(
                f"pose: made for a rig with {pose.n_joints} joints ({pose.joint_names[:3]}...), "
                f"this one has {self.n_joints}; fit or build the pose on this rig"
            )
        return pose

    def world_transforms(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        """World rotation (J, 3, 3) and position (J, 3) of every joint in ``pose``."""
        pose = self.check_pose(pose)
        return _forward(_quat.to_matrix(pose.rotations), pose.translation, self)

    def skinning_transforms(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        """(J, 3, 3) rotations and (J, 3) translations: joint ``j`` moves rest point ``x`` to
        ``R_j x + t_j``."""
        rw, p = self.world_transforms(pose)
        return rw, p - np.einsum("jab,jb->ja", rw, self.joint_positions)

    def rest_pose(self) -> Pose:
        return Pose.identity(self.joint_names)

    def deform(self, pose: Pose, *, skinning: Skinning = "lbs") -> np.ndarray:
        """The rest mesh skinned into ``pose``.

        Parameters
        ----------
        pose : Pose
        skinning : {"lbs", "dqs"}
            Linear blend skinning, or dual-quaternion skinning (Kavan et al. 2008: keeps the
            volume under twists where LBS collapses).

        Returns
        -------
        (n, 3) float64 ndarray
        """
        if skinning not in ("lbs", "dqs"):
            raise RigError(f"skinning: unknown {skinning!r}; use 'lbs' or 'dqs'")
        r, t = self.skinning_transforms(pose)
        if skinning == "lbs":
            return lbs(self.rest_vertices, self.weights, r, t)
        return dqs(self.rest_vertices, self.weights, r, t)

    def fit_pose(self, target: int | Mesh, **kwargs: object) -> Pose:
        """The pose that best reproduces pose ``target`` of the analysis, or a new mesh.

        See :func:`spectralpose.rig.fit_pose`.
        """
        from .fit import fit_pose

        return fit_pose(self, target, **kwargs)  # type: ignore[arg-type]


def _forward(rot: np.ndarray, translation: np.ndarray, rig: Rig) -> tuple[np.ndarray, np.ndarray]:
    c, par = rig.joint_positions, rig.parents
    rw = np.empty_like(rot)
    p = np.empty_like(c)
    for j in range(c.shape[0]):
        k = par[j]
        if k < 0:
            rw[j] = rot[j]
            p[j] = c[j] + translation
        else:
            rw[j] = rw[k] @ rot[j]
            p[j] = p[k] + rw[k] @ (c[j] - c[k])
    return rw, p


def dominant_joint(w: sps.csr_matrix) -> np.ndarray:
    """(n,) int64: the largest-weight joint of every row (0 for an empty row); vectorized
    (scipy's sparse argmax loops over the rows in Python)."""
    w = sps.csr_matrix(w)
    counts = np.diff(w.indptr)
    rows = np.repeat(np.arange(w.shape[0]), counts)
    order = np.lexsort((-w.data, rows))
    out = np.zeros(w.shape[0], dtype=np.int64)
    has = counts > 0
    out[has] = w.indices[order[w.indptr[:-1][has]]]
    return out


def lbs(x: np.ndarray, w: sps.csr_matrix, r: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear blend skinning: ``sum_j w_ij (r_j x_i + t_j)``, (n, 3) float64."""
    coo = w.tocoo()
    rows, cols, vals = coo.row, coo.col, coo.data
    u = np.einsum("kab,kb->ka", r[cols], x[rows]) + t[cols]
    u *= vals[:, None]
    n = x.shape[0]
    return np.stack([np.bincount(rows, u[:, a], minlength=n) for a in range(3)], axis=1)


def dqs(x: np.ndarray, w: sps.csr_matrix, r: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Dual-quaternion skinning (each vertex's quaternions sign-aligned to its largest-weight
    joint's before blending), (n, 3) float64."""
    qr = _quat.from_matrix(r)  # (J, 4)
    tq = np.concatenate([np.zeros((t.shape[0], 1)), t], axis=1)
    qd = 0.5 * _quat.multiply(tq, qr)
    coo = w.tocoo()
    rows, cols, vals = coo.row, coo.col, coo.data
    n = x.shape[0]
    # each vertex's dominant joint
    order = np.lexsort((-vals, rows))
    first = order[np.unique(rows[order], return_index=True)[1]]
    dom = np.zeros(n, dtype=np.int64)
    dom[rows[first]] = cols[first]
    sign = np.sign(np.sum(qr[cols] * qr[dom[rows]], axis=1))
    sign[sign == 0] = 1
    sv = (vals * sign)[:, None]
    br = np.stack([np.bincount(rows, (sv * qr[cols])[:, a], minlength=n) for a in range(4)], 1)
    bd = np.stack([np.bincount(rows, (sv * qd[cols])[:, a], minlength=n) for a in range(4)], 1)
    norm = np.linalg.norm(br, axis=1, keepdims=True)
    br, bd = br / norm, bd / norm
    rot = _quat.to_matrix(br)
    conj = br * np.array([1.0, -1.0, -1.0, -1.0])
    trans = 2 * _quat.multiply(bd, conj)[:, 1:]
    return np.einsum("nab,nb->na", rot, x) + trans
