"""Scores of a result against ground truth: the Rand index of the rigid parts against
face segmentations (Princeton's ``.seg`` files).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["rand_index", "segmentation_scores"]

log = logging.getLogger(__name__)


def rand_index(a: np.ndarray, b: np.ndarray) -> float:
    """Rand index of two labelings of the same items (1 = identical partitions)."""
    a = np.asarray(a)
    b = np.asarray(b)
    n = a.shape[0]
    if n < 2:
        return 1.0
    _, ia = np.unique(a, return_inverse=True)
    _, ib = np.unique(b, return_inverse=True)
    pair = ia.astype(np.int64) * (int(ib.max()) + 1) + ib
    _, nij = np.unique(pair, return_counts=True)

    def c2(x: np.ndarray) -> float:
        x = x.astype(np.float64)
        return float((x * (x - 1.0) / 2.0).sum())

    same_both = c2(nij)
    same_a, same_b = c2(np.bincount(ia)), c2(np.bincount(ib))
    total = n * (n - 1) / 2.0
    return 1.0 - (same_a + same_b - 2.0 * same_both) / total


def _face_labels(faces: np.ndarray, labels: np.ndarray) -> np.ndarray:
    a, b, c = labels[faces].T
    return np.where((a == b) | (a == c), a, np.where(b == c, b, a))


def segmentation_scores(analysis: Any, segmentations: Sequence[Sequence[str]]) -> dict | None:
    """Rand index of the rigid parts (on faces) against every ground-truth segmentation."""
    per_pose = []
    for p, files in enumerate(segmentations):
        if not files:
            continue
        mesh = analysis.meshes[p]
        faces = _face_labels(mesh.faces, analysis.labels_on(p))
        scores = []
        for f in files:
            gt = np.loadtxt(f, dtype=np.int64, ndmin=1)
            if gt.shape[0] != mesh.n_faces:
                continue  # a face count that differs (largest component taken): not comparable
            scores.append(rand_index(faces, gt))
        if scores:
            per_pose.append(
                {
                    "pose": p,
                    "n_segmentations": len(scores),
                    "rand_index_mean": float(np.mean(scores)),
                }
            )
    if not per_pose:
        return None
    return {
        "metric": "Rand index of the rigid parts (articulated band as one more label) against "
        "each Princeton human segmentation, on faces; 1 = identical",
        "n_poses": len(per_pose),
        "rand_index_mean": float(np.mean([r["rand_index_mean"] for r in per_pose])),
        "per_pose": per_pose,
    }
