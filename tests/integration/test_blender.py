"""Blender, a real glTF client: its importer reads the rig's GLB headless (PyPI ``bpy`` in its own
virtualenv, made by ``scripts/setup-blender``), and at every key frame the vertices Blender's
armature deforms equal our linear blend skinning within 1e-4 of the diagonal.

Skips with the reason when ``.venv-blender`` is missing; fails under ``CI=true``
(``scripts/test`` makes the virtualenv there).
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

import spectralpose as sp
from spectralpose.samples import figure_poses

REPO = Path(__file__).resolve().parents[2]
BLENDER_PYTHON = REPO / ".venv-blender" / "bin" / "python"
SCRIPT = Path(__file__).with_name("_blender_import.py")
FPS = 30


def _blender_python() -> Path:
    if not BLENDER_PYTHON.is_file():
        reason = f"Blender (bpy) not installed: {BLENDER_PYTHON} missing; run scripts/setup-blender"
        if os.environ.get("CI") == "true":
            pytest.fail(reason, pytrace=False)
        print(f"\nskipped: {reason}")
        pytest.skip(reason)
    return BLENDER_PYTHON


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A rig of the procedural quadruped's 3 poses and its GLB (the poses at 0, 1 and 2 s)."""
    meshes = [f.mesh for f in figure_poses(3, kind="quadruped", seed=0)]
    analysis = sp.analyze_poses(meshes, k_smooth=30, jobs=1)
    rig = sp.build_rig(analysis)
    keys = [rig.fit_pose(p) for p in range(3)]
    anim = sp.interpolate(rig, keys, [0.0, 1.0, 2.0], fps=FPS)
    path = tmp_path_factory.mktemp("blender") / "rig.glb"
    sp.io.save_gltf(path, rig, animation=anim)
    return rig, anim, path


def test_blender_imports_the_rig(exported, tmp_path):
    python = _blender_python()
    rig, anim, glb = exported
    out = tmp_path / "blender.npz"
    proc = subprocess.run(
        [str(python), str(SCRIPT), str(glb), str(out), str(FPS)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = np.load(out)
    names = set(rig.joint_names)
    assert len(got["bones"]) == rig.n_joints and set(got["bones"]) == names
    assert len(got["groups"]) == rig.n_joints and set(got["groups"]) == names
    assert int(got["n_actions"]) == 1
    start, end = got["frame_range"]
    assert end - start == pytest.approx((anim.n_frames - 1), abs=0.5)
    # Blender's vertex order need not be ours: match by the rest positions
    rest = got["rest"]
    assert rest.shape == rig.rest_vertices.shape
    dist, order = cKDTree(rest).query(rig.rest_vertices)
    diag = rig.diagonal
    assert dist.max() < 1e-5 * diag and len(np.unique(order)) == rig.n_vertices
    frames = got["frames"] - start  # key pose p at frame p * FPS of our animation
    assert frames.tolist() == [0, FPS, 2 * FPS]
    for f, posed in zip(frames, got["posed"], strict=True):
        ours = rig.deform(anim.pose(int(f)), skinning="lbs")
        err = np.linalg.norm(posed[order] - ours, axis=1).max() / diag
        print(f"frame {int(f)}: Blender vs our LBS, max {err:.2e} of the diagonal")
        assert err < 1e-4
