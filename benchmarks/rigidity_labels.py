"""Issue 11 item 4: the rigidity map's figures against the new CraGL label and the TOSCA oracle.

Run from the repository root (one process, ``jobs=2``, default parameters)::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 PYTHONPATH=. nice .venv/bin/python \
        benchmarks/rigidity_labels.py [cragl] [tosca] [sumner]

Prints, per CraGL rig, the ROC AUC of ``curvature_range``, ``rigidity_residual`` and their rank
fusion (mean of the two normalized ranks) against the old label (largest weight < 0.9) and the
new one (also: two of its bones turn apart by >= 10 degrees in some pose), and, per family with
known correspondence, the Spearman of each signal against the same signal through the true
correspondence (the identity: shared vertex ids).
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr
from tests.realdata._cragl_labels import articulated_label, cragl_transforms
from tests.realdata._skeleton_metrics import read_dmat
from tests.realdata.test_pose_analysis_realdata import auc, load, oracle_range, rank_fusion

from spectralpose import Mesh
from spectralpose.pose.analysis import PoseAnalysis, analyze_poses
from spectralpose.pose.rigidity import rigid_fit_residuals

#: the shared data folder, as the tests find it
DATA = os.environ.get("SPECTRALPOSE_DATA", "../shared/data")


def oracle_residual(a: PoseAnalysis) -> np.ndarray:
    """Rigid-fit residual through the identity map, same neighbourhood and pose scaling."""
    ref = a.reference
    poses = [m.vertices / np.sqrt(m.area / ref.area) for m in a.meshes[1:]]
    return rigid_fit_residuals(ref, poses, size=a.parameters.neighbourhood).max(axis=0)


def signals(a: PoseAnalysis) -> dict[str, np.ndarray]:
    r, s = a.curvature_range, a.rigidity_residual
    return {"range": r, "residual": s, "fusion": rank_fusion(r, s)}


def oracle_signals(a: PoseAnalysis) -> dict[str, np.ndarray]:
    r, s = oracle_range(a), oracle_residual(a)
    return {"range": r, "residual": s, "fusion": rank_fusion(r, s)}


def timed_analysis(meshes: list[Mesh]) -> tuple[PoseAnalysis, float]:
    """The default analysis (jobs 2, warnings silenced) and its wall time in seconds."""
    t = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = analyze_poses(meshes, jobs=2)
    return a, time.perf_counter() - t


def cragl() -> None:
    for name in ("cylinder", "cube", "cheburashka"):
        folder = Path(DATA) / "cragl_skinning" / name
        meshes = [load(folder / f"{name}.obj")]
        meshes += [load(p) for p in sorted(folder.glob("poses/*.obj"))]
        w = read_dmat(folder / f"{name}.DMAT")
        old = w.max(axis=1) < 0.9
        new = articulated_label(w, cragl_transforms(folder, name))
        a, dt = timed_analysis(meshes)
        sig, ora = signals(a), oracle_signals(a)
        row = " ".join(
            f"{k} {auc(v, new):.3f} (old {auc(v, old):.3f}, oracle {auc(ora[k], new):.3f})"
            for k, v in sig.items()
        )
        print(
            f"{name}: label old {old.mean():.3f} new {new.mean():.3f} of vertices; AUC new: "
            f"{row}; {dt:.1f} s",
            flush=True,
        )


def spearman_rows(label: str, meshes: list[Mesh]) -> None:
    a, dt = timed_analysis(meshes)
    sig, ora = signals(a), oracle_signals(a)
    row = " ".join(f"{k} {spearmanr(v, ora[k])[0]:.3f}" for k, v in sig.items())
    print(f"{label}: Spearman vs true map: {row}; {dt:.1f} s", flush=True)


def tosca() -> None:
    for name in ("cat", "horse", "centaur", "victoria"):
        files = sorted(
            (Path(DATA) / "tosca" / name).glob(f"{name}*.off"),
            key=lambda p: int(p.stem[len(name) :]),
        )[:4]
        spearman_rows(f"tosca {name} (4 poses)", [load(p) for p in files])


def sumner() -> None:
    for family in ("horse", "cat"):
        folder = Path(DATA) / "sumner_deftransfer" / f"{family}-poses"
        files = [folder / f"{family}-reference.obj"]
        files += sorted(folder.glob(f"{family}-[0-9]*.obj"))
        spearman_rows(f"sumner {family}", [load(p) for p in files])


if __name__ == "__main__":
    which = sys.argv[1:] or ["cragl", "tosca", "sumner"]
    for w in which:
        {"cragl": cragl, "tosca": tosca, "sumner": sumner}[w]()
