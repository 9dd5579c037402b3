"""The rig learnt from Sumner's unregistered horse and cat poses (issue 12); run with -s to see
the figures.

Ground truth the rig never sees: the poses share vertex ids, so the deformed rest mesh can be
compared with every pose's true vertex positions (divided by the pose's relative size, as the
analysis does). Errors are fractions of the rest mesh's bounding-box diagonal, over the poses
other than the reference (the reference is the rest pose: zero error).
"""

from __future__ import annotations

import warnings
from functools import cache

import numpy as np
import pytest

from spectralpose import MeshQualityWarning, load_mesh
from spectralpose.pose.analysis import PoseAnalysis, analyze_poses
from spectralpose.rig import Rig, build_rig
from tests.conftest import require_data

pytestmark = pytest.mark.realdata

# Measured with this file (mean / p95 of the diagonal; benchmarks/RESULTS.md, "Rig"), bones
# split where the poses bend them (build.SPLIT_RATIO, at the best of build.SPLIT_AT: horse
# 26 -> 33 joints, cat 20 -> 27), every pose fitted by articulated point-to-plane ICP on its
# own surface from the fit to the correspondence (rig.fit.ICP_ROUNDS): weights="poses" horse
# 0.0100 / 0.0291, cat 0.0118 / 0.0342 (the first release, middle splits and three
# tangent-plane snaps: horse 0.0111 / 0.0293, cat 0.0137 / 0.0340); weights="heat"
# (restricted to each vertex's candidate joints: no cross-limb heat) horse 0.0102 / 0.0290,
# cat 0.0136 / 0.0371; the correspondence's own matched positions: horse 0.0122 / 0.0332, cat
# 0.0136 / 0.0312. Bounds: measured + 15%. The targets (mean <= 1.0%, p95 <= 3%): the
# horse at the mean's target (0.0100) and under the p95's, the cat NOT yet.
# Session 16, the analysis' maps polished to 120 eigenfunctions: horse 0.0090 / 0.0290 (32
# joints), cat 0.0099 / 0.0295 (29 joints): both within the targets, which are now
# the bounds (the cat's mean 1% over them, its p95 a little over the measured); heat horse
# 0.0095 / 0.0287, cat 0.0127 / 0.0358 (bounds: measured + 15%).
BOUNDS = {"horse": (0.0100, 0.0300), "cat": (0.0101, 0.0305)}
HEAT_BOUNDS = {"horse": (0.0110, 0.0330), "cat": (0.0146, 0.0412)}


@cache
def poses(name: str) -> list:
    root = require_data(f"sumner_deftransfer/{name}-poses/{name}-reference.obj")
    folder = root / "sumner_deftransfer" / f"{name}-poses"
    files = sorted(folder.glob("*.obj"))
    files = [f for f in files if "reference" in f.name] + [
        f for f in files if "reference" not in f.name
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        return [load_mesh(f) for f in files]


@cache
def analysis(name: str) -> PoseAnalysis:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return analyze_poses(poses(name), jobs=2)


def errors(rig: Rig, a: PoseAnalysis) -> np.ndarray:
    out = []
    for p in range(1, len(a.meshes)):
        truth = a.meshes[p].vertices / np.sqrt(a.meshes[p].area / a.reference.area)
        out.append(np.linalg.norm(rig.deform(rig.fit_pose(p)) - truth, axis=1) / rig.diagonal)
    return np.concatenate(out)


@pytest.mark.parametrize("name", ["horse", "cat"])
def test_rig_reproduces_the_unregistered_poses(name):
    a = analysis(name)
    rig = build_rig(a)
    w = rig.weights
    assert np.diff(w.indptr).max() <= 4 and w.data.min() >= 0
    np.testing.assert_allclose(np.asarray(w.sum(axis=1)).ravel(), 1, atol=1e-6)
    e = errors(rig, a)
    mean, p95 = e.mean(), np.percentile(e, 95)
    print(f"\n{name} poses: {rig.n_joints} joints, mean {mean:.4f} p95 {p95:.4f} of the diagonal")
    assert mean <= BOUNDS[name][0] and p95 <= BOUNDS[name][1], (mean, p95)
    matched = np.concatenate(
        [
            np.linalg.norm(
                a.matched_positions()[p]
                - a.meshes[p].vertices / np.sqrt(a.meshes[p].area / a.reference.area),
                axis=1,
            )
            for p in range(1, len(a.meshes))
        ]
    )
    m = matched / rig.diagonal
    print(f"{name} correspondence alone: mean {m.mean():.4f} p95 {np.percentile(m, 95):.4f}")


@pytest.mark.parametrize("name", ["horse", "cat"])
def test_heat_rig_figures(name):
    a = analysis(name)
    rig = build_rig(a, weights="heat")
    e = errors(rig, a)
    mean, p95 = e.mean(), np.percentile(e, 95)
    print(f"\n{name} heat: mean {mean:.4f} p95 {p95:.4f} of the diagonal")
    assert mean <= HEAT_BOUNDS[name][0] and p95 <= HEAT_BOUNDS[name][1], (mean, p95)


#: Leave one pose out, mean error of the held-out pose (the first non-reference one; each
#: costs a whole analysis of the other poses: the full leave-one-out is in
#: benchmarks/RESULTS.md, "Rig", not in CI). Measured: horse 0.0120, cat 0.0142 (pose 1; all
#: nine cat poses held out in turn: see RESULTS.md). The issue's target, 0.015, is asserted
#: for both (a margin of 25% and 6%).
LOO_BOUNDS = {"horse": 0.015, "cat": 0.015}


@pytest.mark.parametrize("name", ["horse", "cat"])
def test_leave_one_pose_out(name):
    """Rig from the other poses, the held-out one given as a new unregistered mesh (matched by
    the rig's own correspondence, then fitted by articulated ICP on its surface)."""
    meshes = poses(name)
    p = 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = analyze_poses([m for i, m in enumerate(meshes) if i != p], jobs=2)
    rig = build_rig(a)
    pose = rig.fit_pose(meshes[p])
    truth = meshes[p].vertices / np.sqrt(meshes[p].area / a.reference.area)
    e = np.linalg.norm(rig.deform(pose) - truth, axis=1) / rig.diagonal
    print(f"\n{name} leave-one-out (pose {p}): mean {e.mean():.4f}")
    assert e.mean() <= LOO_BOUNDS[name], e.mean()


#: TOSCA cat and victoria (open surfaces: 2 and 3 holes; genus 0 once capped): their
#: skeletons have a loop round the holes (the cat's and victoria's heads), removed as the
#: capped surface's skeleton would have it (rig.build._acyclic, noted in rig.info["warnings"])
#: instead of refused. First TOSCA_RIG_POSES poses of each (the reference and two more: each
#: family's analysis costs ~1 min here). Measured with this test: see TOSCA_BOUNDS' comment.
TOSCA_RIG_POSES = 3

#: Measured with this file (mean / p95 of the diagonal, benchmarks/RESULTS.md, "Rig", "Other
#: characters"): cat 0.0134 / 0.0335 (31 joints), victoria 0.0083 / 0.0258 (28 joints).
#: Bounds: measured + 15%, as above. All poses (script, not CI): cat 6 poses 0.0129 / 0.0368
#: (heat 0.0138 / 0.0372), victoria 4 poses 0.0075 / 0.0218 (heat 0.0075 / 0.0245). The
#: issue's targets (1.0% / 3%): victoria met, the cat NOT (like Sumner's cat).
TOSCA_BOUNDS = {"cat": (0.0154, 0.0385), "victoria": (0.0095, 0.0297)}


@cache
def tosca_poses(name: str) -> list:
    root = require_data(f"tosca/{name}/{name}0.off")
    files = sorted(
        (root / "tosca" / name).glob(f"{name}*.off"), key=lambda p: int(p.stem[len(name) :])
    )[:TOSCA_RIG_POSES]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        return [load_mesh(f) for f in files]


@pytest.mark.parametrize("name", ["cat", "victoria"])
def test_tosca_rig_with_holes_in_the_head(name):
    meshes = tosca_poses(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = analyze_poses(meshes, jobs=2)
    rig = build_rig(a)
    assert any("open holes" in w for w in rig.info["warnings"]), rig.info["warnings"]
    w = rig.weights
    assert np.diff(w.indptr).max() <= 4 and w.data.min() >= 0
    e = errors(rig, a)
    mean, p95 = e.mean(), np.percentile(e, 95)
    print(f"\ntosca {name} poses: {rig.n_joints} joints, mean {mean:.4f} p95 {p95:.4f}")
    assert mean <= TOSCA_BOUNDS[name][0] and p95 <= TOSCA_BOUNDS[name][1], (mean, p95)
