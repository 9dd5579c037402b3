"""BVH (Biovision hierarchy) export of a rig's skeleton and an animation: the root with six
channels (position, then Z X Y rotations), every other joint three (Z X Y), an End Site at
the tip of every leaf bone; angles in degrees, the rotation of a joint ``Rz Rx Ry`` in its
parent's frame (the usual BVH reading)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._files import write_bytes_atomic
from ..errors import RigError
from . import _quat
from .animation import Animation
from .model import Rig

__all__ = ["euler_zxy", "save_bvh"]


def euler_zxy(r: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations -> (..., 3) angles (z, x, y) in degrees with ``R = Rz Rx Ry``."""
    x = np.arcsin(np.clip(r[..., 2, 1], -1.0, 1.0))
    z = np.arctan2(-r[..., 0, 1], r[..., 1, 1])
    y = np.arctan2(-r[..., 2, 0], r[..., 2, 2])
    return np.degrees(np.stack([z, x, y], axis=-1))


def _fmt(v: np.ndarray) -> str:
    return " ".join(f"{float(a):.6f}" for a in v)


def save_bvh(path: str | Path, rig: Rig, animation: Animation | None = None) -> Path:
    """Write the rig's skeleton and ``animation`` (default: the bind pose, one frame) as BVH,
    atomically.

    Raises
    ------
    RigError
        An animation of another rig or with non-finite values (nothing is written).
    """
    if not isinstance(rig, Rig):
        raise RigError(f"rig: expected a Rig (got {type(rig).__name__})")
    roots = np.flatnonzero(rig.parents < 0)
    if roots.size != 1:
        raise RigError(f"rig: BVH needs a single root joint (this rig has {roots.size})")
    if animation is None:
        q = rig.rest_pose().rotations[None]
        rotations, translations, fps = q, np.zeros((1, 3)), 30.0
    else:
        if not isinstance(animation, Animation) or animation.joint_names != rig.joint_names:
            raise RigError("animation: expected an Animation of this rig (interpolate on this rig)")
        rotations, translations, fps = animation.rotations, animation.translations, animation.fps
        if not (np.all(np.isfinite(rotations)) and np.all(np.isfinite(translations))):
            raise RigError("animation: NaN or inf rotations/translations; nothing was written")
    c = rig.joint_positions
    children = {j: [int(k) for k in np.flatnonzero(rig.parents == j)] for j in range(rig.n_joints)}
    lines: list[str] = ["HIERARCHY"]
    order: list[int] = []

    def emit(j: int, depth: int) -> None:
        pad = "\t" * depth
        k = rig.parents[j]
        if k < 0:
            lines.append(f"{pad}ROOT {rig.joint_names[j]}")
        else:
            lines.append(f"{pad}JOINT {rig.joint_names[j]}")
        lines.append(pad + "{")
        off = c[j] - (c[k] if k >= 0 else 0.0)
        lines.append(f"{pad}\tOFFSET {_fmt(off)}")
        if k < 0:
            lines.append(
                f"{pad}\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
            )
        else:
            lines.append(f"{pad}\tCHANNELS 3 Zrotation Xrotation Yrotation")
        order.append(j)
        for ch in children[j]:
            emit(ch, depth + 1)
        if not children[j]:
            lines.append(f"{pad}\tEnd Site")
            lines.append(pad + "\t{")
            lines.append(f"{pad}\t\tOFFSET {_fmt(rig.bone_tails[j] - c[j])}")
            lines.append(pad + "\t}")
        lines.append(pad + "}")

    emit(int(roots[0]), 0)
    angles = euler_zxy(_quat.to_matrix(rotations))  # (F, J, 3)
    root = int(roots[0])
    lines += ["MOTION", f"Frames: {rotations.shape[0]}", f"Frame Time: {1.0 / fps:.6f}"]
    for f in range(rotations.shape[0]):
        vals = [c[root] + translations[f]] + [angles[f, j] for j in order]
        lines.append(" ".join(_fmt(v) for v in vals))
    return write_bytes_atomic(path, ("\n".join(lines) + "\n").encode())
