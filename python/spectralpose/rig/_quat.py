"""Quaternion and rotation helpers (vectorized; quaternions are (w, x, y, z), unit norm)."""

from __future__ import annotations

import numpy as np


def normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions -> (..., 3, 3) rotation matrices."""
    q = normalize(q)
    w, x, y, z = np.moveaxis(q, -1, 0)
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def from_matrix(r: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions with w >= 0 (Shepperd's
    method: the largest of the four candidates' denominators, for accuracy)."""
    r = np.asarray(r, dtype=np.float64)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack([tr, m00, m11, m22], axis=-1)
    k = np.argmax(cand, axis=-1)
    q = np.empty(r.shape[:-2] + (4,))
    # case w largest
    s = np.sqrt(
        np.maximum(
            1.0 + np.stack([tr, m00 - m11 - m22, m11 - m00 - m22, m22 - m00 - m11], -1), 1e-300
        )
    )
    w0 = 0.5 * s[..., 0]
    qw = np.stack(
        [
            w0,
            (r[..., 2, 1] - r[..., 1, 2]) / (4 * w0),
            (r[..., 0, 2] - r[..., 2, 0]) / (4 * w0),
            (r[..., 1, 0] - r[..., 0, 1]) / (4 * w0),
        ],
        -1,
    )
    x1 = 0.5 * s[..., 1]
    qx = np.stack(
        [
            (r[..., 2, 1] - r[..., 1, 2]) / (4 * x1),
            x1,
            (r[..., 0, 1] + r[..., 1, 0]) / (4 * x1),
            (r[..., 0, 2] + r[..., 2, 0]) / (4 * x1),
        ],
        -1,
    )
    y2 = 0.5 * s[..., 2]
    qy = np.stack(
        [
            (r[..., 0, 2] - r[..., 2, 0]) / (4 * y2),
            (r[..., 0, 1] + r[..., 1, 0]) / (4 * y2),
            y2,
            (r[..., 1, 2] + r[..., 2, 1]) / (4 * y2),
        ],
        -1,
    )
    z3 = 0.5 * s[..., 3]
    qz = np.stack(
        [
            (r[..., 1, 0] - r[..., 0, 1]) / (4 * z3),
            (r[..., 0, 2] + r[..., 2, 0]) / (4 * z3),
            (r[..., 1, 2] + r[..., 2, 1]) / (4 * z3),
            z3,
        ],
        -1,
    )
    allq = np.stack([qw, qx, qy, qz], axis=-2)
    q = np.take_along_axis(allq, k[..., None, None], axis=-2)[..., 0, :]
    q = normalize(q)
    return np.where(q[..., :1] < 0, -q, q)


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of (..., 4) quaternions."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def from_axis_angle(axis: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * np.asarray(angle, dtype=np.float64)
    return np.concatenate([np.cos(half)[..., None], np.sin(half)[..., None] * axis], axis=-1)


def rotvec_to_matrix(v: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors -> (..., 3, 3) (Rodrigues, accurate near 0)."""
    v = np.asarray(v, dtype=np.float64)
    th = np.linalg.norm(v, axis=-1)
    small = th < 1e-8
    a = np.where(small, 1 - th**2 / 6, np.sin(th) / np.where(small, 1, th))
    b = np.where(small, 0.5 - th**2 / 24, (1 - np.cos(th)) / np.where(small, 1, th**2))
    k = skew(v)
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


def skew(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Spherical interpolation of (..., 4) unit quaternions along the shorter arc."""
    a, b = normalize(a), normalize(b)
    t = np.asarray(t, dtype=np.float64)[..., None]
    d = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(d < 0, -b, b)
    d = np.abs(d)
    th = np.arccos(np.clip(d, -1.0, 1.0))
    sin = np.sin(th)
    near = sin < 1e-9
    wa = np.where(near, 1 - t, np.sin((1 - t) * th) / np.where(near, 1, sin))
    wb = np.where(near, t, np.sin(t * th) / np.where(near, 1, sin))
    return normalize(wa * a + wb * b)


def kabsch(x: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Rotation R (3, 3) minimising sum w |R x - y|^2 over already-centred points (proper
    rotation, det +1)."""
    h = (x * w[:, None]).T @ y
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    return vt.T @ np.diag([1.0, 1.0, d]) @ u.T


def kabsch_batch(h: np.ndarray) -> np.ndarray:
    """Rotations from (..., 3, 3) cross-covariances sum w x y^T."""
    u, _, vt = np.linalg.svd(h)
    v = np.swapaxes(vt, -1, -2)
    ut = np.swapaxes(u, -1, -2)
    d = np.sign(np.linalg.det(v @ ut))
    d = np.where(d == 0, 1.0, d)
    diag = np.zeros(h.shape[:-2] + (3, 3))
    diag[..., 0, 0] = 1
    diag[..., 1, 1] = 1
    diag[..., 2, 2] = d
    return v @ diag @ ut
