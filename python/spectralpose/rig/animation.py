"""Key-frame animation of a rig: quaternion slerp between key poses, sampled at a frame rate."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import RigError
from . import _quat
from .model import Pose, Rig, _readonly

__all__ = ["Animation", "interpolate"]


@dataclass(frozen=True, eq=False)
class Animation:
    """Poses of a rig sampled over time.

    Attributes
    ----------
    times : (F,) float64 ndarray
        Seconds, increasing.
    rotations : (F, J, 4) float64 ndarray
        Local joint rotations (unit quaternions ``(w, x, y, z)``), sign-continuous from frame
        to frame (consecutive quaternions of a joint have a non-negative dot product).
    translations : (F, 3) float64 ndarray
        Root translation of every frame.
    joint_names : tuple of str
    fps : float
    """

    times: np.ndarray
    rotations: np.ndarray
    translations: np.ndarray
    joint_names: tuple[str, ...]
    fps: float

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    def pose(self, frame: int) -> Pose:
        """Frame ``frame`` as a :class:`Pose`."""
        if not -self.n_frames <= int(frame) < self.n_frames:
            raise RigError(f"frame: index {frame} out of range for {self.n_frames} frames")
        return Pose(self.rotations[frame], self.translations[frame], self.joint_names)


def _sign_continuous(q: np.ndarray) -> np.ndarray:
    """(F, J, 4) with each quaternion's sign chosen to agree with the previous frame's."""
    out = np.array(q)
    for f in range(1, out.shape[0]):
        flip = np.sum(out[f] * out[f - 1], axis=1) < 0
        out[f, flip] *= -1
    return out


def interpolate(
    rig: Rig, key_poses: Sequence[Pose], times: Sequence[float], *, fps: float = 30.0
) -> Animation:
    """An animation through ``key_poses`` at ``times``, sampled every ``1 / fps`` seconds.

    Parameters
    ----------
    rig : Rig
    key_poses : sequence of Pose
        At least one pose of ``rig``.
    times : sequence of float
        Strictly increasing key times (seconds), one per key pose.
    fps : float, default 30
        Frames per second; frames run from the first key time to the last (included).

    Returns
    -------
    Animation
        Rotations slerped along the shorter arc between consecutive keys (signs made
        continuous first), root translation linearly interpolated; every key pose is a frame
        when its time is a multiple of the frame step from the first key.
    """
    if not isinstance(rig, Rig):
        raise RigError(f"rig: expected a Rig (got {type(rig).__name__})")
    keys = [rig.check_pose(k) for k in key_poses]
    t = np.asarray(times, dtype=np.float64)
    if not keys:
        raise RigError("key_poses: pass at least one pose")
    if t.shape != (len(keys),):
        raise RigError(f"times: expected {len(keys)} key times, one per key pose (got {t.shape})")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise RigError(f"times: expected finite, strictly increasing seconds (got {t.tolist()})")
    if not np.isfinite(fps) or fps <= 0:
        raise RigError(f"fps: expected a positive frame rate (got {fps!r})")
    kq = _sign_continuous(np.stack([k.rotations for k in keys]))
    kt = np.stack([k.translation for k in keys])
    n_frames = int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    ft = t[0] + np.arange(n_frames) / fps
    seg = np.clip(np.searchsorted(t, ft, side="right") - 1, 0, max(len(keys) - 2, 0))
    if len(keys) == 1:
        rot = np.broadcast_to(kq[0], (n_frames,) + kq[0].shape).copy()
        tr = np.broadcast_to(kt[0], (n_frames, 3)).copy()
    else:
        u = np.clip((ft - t[seg]) / (t[seg + 1] - t[seg]), 0, 1)
        rot = _quat.slerp(kq[seg], kq[seg + 1], np.broadcast_to(u[:, None], kq[seg].shape[:2]))
        tr = (1 - u)[:, None] * kt[seg] + u[:, None] * kt[seg + 1]
    return Animation(
        _readonly(ft), _readonly(_sign_continuous(rot)), _readonly(tr), rig.joint_names, float(fps)
    )
