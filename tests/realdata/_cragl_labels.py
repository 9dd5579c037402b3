"""Ground truth "articulated in these poses" for CraGL's skinned rigs (issue 11, item 4).

A vertex is articulated when its largest skinning weight is below 0.9 **and** two of its bones
with weight >= 0.1 turn relative to each other by >= 10 degrees in at least one pose. The old
label (largest weight < 0.9 alone) also marked blend regions whose bones never move apart in the
given poses (cheburashka), which capped the figures that could be reached.

Rotation of a bone = polar part of the 3x3 block of its ``.Tmat`` transform (the blocks of the
cube's and the cylinder's poses carry a little scale/shear); the angle between two bones is that
of ``R_a R_b^T``, which does not depend on the row/column-vector convention.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: The issue's definition: blend (largest weight below this), bones that count (weight at least
#: this), relative turn that counts as articulation (degrees).
MAX_WEIGHT = 0.9
MIN_BONE_WEIGHT = 0.1
MIN_TURN_DEG = 10.0


def read_tmat(path: Path) -> np.ndarray:
    """A CraGL ``.Tmat`` file (``4*B`` rows x 3 columns) as (B, 4, 3) row-vector transforms:
    ``v' = [v 1] @ T[b]``."""
    values = np.array(Path(path).read_text().split(), dtype=float)
    if values.size % 12:
        raise ValueError(f"{path}: {values.size} numbers, not a multiple of 12 (4x3 per bone)")
    return values.reshape(-1, 4, 3)


def polar_rotation(blocks: np.ndarray) -> np.ndarray:
    """The rotation factor of the polar decomposition of each (…, 3, 3) block."""
    u, _, vt = np.linalg.svd(blocks)
    r = u @ vt
    flip = np.linalg.det(r) < 0  # a reflection: flip the least singular direction
    if np.any(flip):
        u = u.copy()
        u[flip, :, -1] *= -1
        r = u @ vt
    return r


def relative_turn_deg(transforms: list[np.ndarray]) -> np.ndarray:
    """(B, B) largest relative rotation angle (degrees) of each pair of bones over the poses."""
    out = None
    for t in transforms:
        r = polar_rotation(t[:, :3, :3])
        tr = np.einsum("aij,bij->ab", r, r)  # trace(R_a R_b^T)
        ang = np.degrees(np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0)))
        out = ang if out is None else np.maximum(out, ang)
    assert out is not None, "no poses"
    return out


def articulated_label(weights: np.ndarray, transforms: list[np.ndarray]) -> np.ndarray:
    """(n,) bool: blend vertex whose weighted bones turn apart in at least one pose."""
    w = np.asarray(weights, dtype=float)
    if any(t.shape[0] != w.shape[1] for t in transforms):
        raise ValueError("transforms and weights disagree on the number of bones")
    turns = (relative_turn_deg(transforms) >= MIN_TURN_DEG).astype(float)
    m = (w >= MIN_BONE_WEIGHT).astype(float)
    pair_turns = np.einsum("na,ab,nb->n", m, turns, m) > 0
    return (w.max(axis=1) < MAX_WEIGHT) & pair_turns


def cragl_transforms(folder: Path, name: str) -> list[np.ndarray]:
    """Each pose's bone transforms, in the order of the sorted ``poses/*.obj``."""
    return [read_tmat(p.with_suffix(".Tmat")) for p in sorted(folder.glob("poses/*.obj"))]
