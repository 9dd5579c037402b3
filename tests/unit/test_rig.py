"""The rig (issue 12): kinematics, skinning, fitting, weights, animation, glTF/BVH export."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import warnings

import numpy as np
import pytest
import scipy.sparse as sps

import spectralpose as sp
from spectralpose.errors import RigError
from spectralpose.rig import (
    Pose,
    Rig,
    _quat,
    build_rig,
    build_rig_from_mesh,
    interpolate,
    read_glb,
    save_bvh,
    save_gltf,
)
from spectralpose.samples import capsule, figure_poses, torus


# --- a hand-made two-joint tube ---------------------------------------------------------------
def _tube_rig() -> Rig:
    """A capsule along z from -1 to 1 with two joints (at z = -1 and z = 0) and weights that
    ramp from the first to the second over the middle."""
    mesh = capsule()
    v = mesh.vertices
    z = v[:, 2]
    lo, hi = z.min(), z.max()
    v = v.copy()
    v[:, 2] = 2 * (z - lo) / (hi - lo) - 1
    mesh = sp.Mesh.from_arrays(v, mesh.faces)
    s = np.clip((v[:, 2] + 0.5) / 1.0, 0, 1)  # 0 below z=-0.5, 1 above z=0.5
    w = sps.csr_matrix(np.stack([1 - s, s], axis=1))
    w.eliminate_zeros()
    return Rig(
        rest_vertices=mesh.vertices,
        faces=mesh.faces,
        joint_positions=np.array([[0.0, 0, -1], [0.0, 0, 0]]),
        parents=np.array([-1, 0]),
        joint_names=("root", "tip"),
        bone_tails=np.array([[0.0, 0, 0], [0.0, 0, 1]]),
        weights=w,
        method="manual",
    )


def _volume(v: np.ndarray, f: np.ndarray) -> float:
    return float(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6)


def test_bind_pose_is_the_rest_mesh():
    rig = _tube_rig()
    for skinning in ("lbs", "dqs"):
        np.testing.assert_allclose(
            rig.deform(rig.rest_pose(), skinning=skinning), rig.rest_vertices, atol=1e-12
        )


def test_dqs_keeps_the_volume_of_a_twist_lbs_loses_it():
    rig = _tube_rig()
    pose = rig.rest_pose().rotated("tip", [0, 0, 1], 90)
    v0 = _volume(rig.rest_vertices, rig.faces)
    lbs = _volume(rig.deform(pose, skinning="lbs"), rig.faces) / v0
    dqs = _volume(rig.deform(pose, skinning="dqs"), rig.faces) / v0
    assert dqs >= 0.99, dqs
    assert lbs < 0.95, lbs  # the candy-wrapper collapse (measured 0.90)


def test_rigid_motion_moves_every_skinning_alike():
    rig = _tube_rig()
    q = _quat.from_axis_angle(np.array([1.0, 2, 3]), 0.7)
    pose = Pose(np.stack([q, [1, 0, 0, 0]]), np.array([0.3, -1, 2]), rig.joint_names)
    r = _quat.to_matrix(q)
    expect = (
        (rig.rest_vertices - rig.joint_positions[0]) @ r.T + rig.joint_positions[0] + [0.3, -1, 2]
    )
    for skinning in ("lbs", "dqs"):
        np.testing.assert_allclose(rig.deform(pose, skinning=skinning), expect, atol=1e-10)


def test_fit_pose_recovers_a_known_pose():
    rig = _tube_rig()
    pose = rig.rest_pose().rotated("tip", [1, 0, 0], 40).rotated("root", [0, 1, 1], -25)
    pose = Pose(pose.rotations, np.array([0.2, 0.1, -0.3]), rig.joint_names)
    target = rig.deform(pose)
    fit = rig.fit_pose(target)
    assert np.abs(rig.deform(fit) - target).max() < 1e-6 * rig.diagonal
    assert fit.residual < 1e-6 * rig.diagonal


def test_pose_errors():
    rig = _tube_rig()
    names = rig.joint_names
    with pytest.raises(RigError, match="rotations: 1 joint"):
        Pose(np.array([[1.0, 0, 0, 0], [np.nan, 0, 0, 0]]), np.zeros(3), names)
    with pytest.raises(RigError, match="rotations: expected"):
        Pose(np.ones((3, 4)), np.zeros(3), names)
    with pytest.raises(RigError, match="translation: not finite"):
        Pose(np.ones((2, 4)), np.array([0, np.inf, 0]), names)
    with pytest.raises(RigError, match="translation: expected"):
        Pose(np.ones((2, 4)), np.zeros(2), names)
    pose = rig.rest_pose()
    with pytest.raises(RigError, match="axis"):
        pose.rotated(0, [0, 0, 0], 10)
    with pytest.raises(RigError, match="degrees"):
        pose.rotated(0, [0, 0, 1], np.nan)
    with pytest.raises(RigError, match="no joint named"):
        pose.rotated("elbow", [0, 0, 1], 10)
    with pytest.raises(RigError, match="out of range"):
        pose.rotated(5, [0, 0, 1], 10)
    other = Pose.identity(("a", "b", "c"))
    with pytest.raises(RigError, match="made for a rig"):
        rig.deform(other)
    with pytest.raises(RigError, match="expected a rig Pose"):
        rig.deform("pose")  # type: ignore[arg-type]
    with pytest.raises(RigError, match="skinning: unknown"):
        rig.deform(pose, skinning="cor")  # type: ignore[arg-type]
    with pytest.raises(RigError, match="target: expected"):
        rig.fit_pose(np.zeros((3, 3)))
    with pytest.raises(RigError, match="NaN or inf"):
        rig.fit_pose(np.full(rig.rest_vertices.shape, np.nan))
    with pytest.raises(RigError, match="needs the rig's analysis"):
        rig.fit_pose(0)
    with pytest.raises(RigError, match="needs the rig's analysis"):
        rig.fit_pose(torus(24, 12))


def test_interpolate_slerps_sign_continuously():
    rig = _tube_rig()
    a = rig.rest_pose()
    b = a.rotated("tip", [1, 0, 0], 120)
    # the same rotation with the opposite sign: the animation must not take the long way
    b = Pose(b.rotations * np.array([[1.0], [-1.0]]), np.array([1.0, 0, 0]), rig.joint_names)
    anim = interpolate(rig, [a, b], [0.0, 2.0], fps=30)
    assert anim.n_frames == 61
    np.testing.assert_allclose(anim.times[[0, -1]], [0, 2])
    dots = np.sum(anim.rotations[1:] * anim.rotations[:-1], axis=2)
    assert np.all(dots > 0.99)
    mid = _quat.to_matrix(anim.rotations[30, 1])
    np.testing.assert_allclose(
        mid,
        _quat.to_matrix(_quat.from_axis_angle(np.array([1.0, 0, 0]), np.radians(60))),
        atol=1e-12,
    )
    np.testing.assert_allclose(anim.translations[30], [0.5, 0, 0])
    np.testing.assert_allclose(rig.deform(anim.pose(60)), rig.deform(b), atol=1e-12)
    with pytest.raises(RigError, match="times: expected 2"):
        interpolate(rig, [a, b], [0.0])
    with pytest.raises(RigError, match="strictly increasing"):
        interpolate(rig, [a, b], [1.0, 1.0])
    with pytest.raises(RigError, match="fps"):
        interpolate(rig, [a, b], [0.0, 1.0], fps=0)
    with pytest.raises(RigError, match="at least one"):
        interpolate(rig, [], [])
    with pytest.raises(RigError, match="out of range"):
        anim.pose(61)


def _gltf_skin(path, frame: int) -> np.ndarray:
    """LBS evaluated from the parsed .glb alone at one animation frame (glTF's skinning
    equation: sum_k w_k * world(joint_k) * inverseBind_k * position)."""
    doc, acc = read_glb(path)
    prim = doc["meshes"][0]["primitives"][0]
    pos = acc[prim["attributes"]["POSITION"]]
    skin = doc["skins"][0]
    ibm = acc[skin["inverseBindMatrices"]].reshape(-1, 4, 4).transpose(0, 2, 1)
    nodes = doc["nodes"]
    trs = {
        i: {
            "t": np.array(n.get("translation", [0, 0, 0]), float),
            "r": np.array(n.get("rotation", [0, 0, 0, 1]), float),
        }
        for i, n in enumerate(nodes)
    }
    anim = doc["animations"][0]
    for ch in anim["channels"]:
        out = acc[anim["samplers"][ch["sampler"]]["output"]]
        key = "t" if ch["target"]["path"] == "translation" else "r"
        trs[ch["target"]["node"]][key] = out[frame]
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    world: dict[int, np.ndarray] = {}

    def get(i: int) -> np.ndarray:
        if i not in world:
            m = np.eye(4)
            x, y, z, w = trs[i]["r"]
            m[:3, :3] = _quat.to_matrix(np.array([w, x, y, z]))
            m[:3, 3] = trs[i]["t"]
            world[i] = get(parent[i]) @ m if i in parent else m
        return world[i]

    mats = np.stack([get(j) @ ibm[k] for k, j in enumerate(skin["joints"])])
    out = np.zeros_like(pos)
    s = 0
    while f"JOINTS_{s}" in prim["attributes"]:
        jj = acc[prim["attributes"][f"JOINTS_{s}"]].astype(int)
        ww = acc[prim["attributes"][f"WEIGHTS_{s}"]]
        for c in range(4):
            m = mats[jj[:, c]]
            out += ww[:, c, None] * (np.einsum("nab,nb->na", m[:, :3, :3], pos) + m[:, :3, 3])
        s += 1
    return out


def test_glb_round_trip(tmp_path):
    rig = _tube_rig()
    a = rig.rest_pose().rotated("root", [0, 1, 0], 30)
    b = a.rotated("tip", [1, 0, 0], 70)
    anim = interpolate(rig, [a, b], [0.0, 1.0], fps=10)
    path = save_gltf(tmp_path / "rig.glb", rig, animation=anim)
    doc, acc = read_glb(path)
    skin = doc["skins"][0]
    assert len(set(skin["joints"])) == len(skin["joints"]) == rig.n_joints
    assert [doc["nodes"][j]["name"] for j in skin["joints"]] == list(rig.joint_names)
    # inverse bind matrices = inverse of each joint's world matrix in the bind pose
    ibm = acc[skin["inverseBindMatrices"]].reshape(-1, 4, 4).transpose(0, 2, 1)
    for k, j in enumerate(skin["joints"]):
        m, i = np.eye(4), j
        parent = {c: p for p, n in enumerate(doc["nodes"]) for c in n.get("children", [])}
        chain = []
        while True:
            chain.append(i)
            if i not in parent:
                break
            i = parent[i]
        for i in reversed(chain):
            t = np.eye(4)
            t[:3, 3] = doc["nodes"][i]["translation"]
            m = m @ t
        np.testing.assert_allclose(ibm[k] @ m, np.eye(4), atol=1e-6)
    prim = doc["meshes"][0]["primitives"][0]
    w = acc[prim["attributes"]["WEIGHTS_0"]]
    np.testing.assert_allclose(w.sum(axis=1), 1, atol=1e-6)
    assert np.all(w >= 0)
    for frame in (0, 5, 10):
        np.testing.assert_allclose(
            _gltf_skin(path, frame), rig.deform(anim.pose(frame)), atol=1e-5 * rig.diagonal
        )
    # no leftovers, nothing written for a bad animation
    bad = dataclasses.replace(anim, rotations=np.full_like(anim.rotations, np.nan))
    with pytest.raises(RigError, match="NaN"):
        save_gltf(tmp_path / "bad.glb", rig, animation=bad)
    with pytest.raises(RigError, match="another rig"):
        save_gltf(
            tmp_path / "bad.glb", rig, animation=dataclasses.replace(anim, joint_names=("x", "y"))
        )
    with pytest.raises(RigError, match="expected a Rig"):
        save_gltf(tmp_path / "bad.glb", "rig")  # type: ignore[arg-type]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rig.glb"]
    (tmp_path / "junk.glb").write_bytes(b"not a glb at all")
    with pytest.raises(RigError, match="not a glTF"):
        read_glb(tmp_path / "junk.glb")


def _parse_bvh(text: str) -> tuple[list[str], np.ndarray]:
    names = [
        ln.split()[1] for ln in text.splitlines() if ln.strip().split()[:1] in (["ROOT"], ["JOINT"])
    ]
    motion = text.split("MOTION")[1].strip().splitlines()[2:]
    return names, np.array([[float(x) for x in ln.split()] for ln in motion])


def _rz_rx_ry(z: float, x: float, y: float) -> np.ndarray:
    def rot(axis: list[float], deg: float) -> np.ndarray:
        return _quat.to_matrix(_quat.from_axis_angle(np.array(axis), np.radians(deg)))

    return rot([0, 0, 1], z) @ rot([1, 0, 0], x) @ rot([0, 1, 0], y)


def test_bvh_round_trip(tmp_path):
    rig = _tube_rig()
    a = rig.rest_pose()
    b = a.rotated("tip", [1, 1, 0], 50).rotated("root", [0, 0, 1], -30)
    b = Pose(b.rotations, np.array([0.0, 0.5, 0]), rig.joint_names)
    anim = interpolate(rig, [a, b], [0.0, 1.0], fps=4)
    path = save_bvh(tmp_path / "rig.bvh", rig, anim)
    names, frames = _parse_bvh(path.read_text())
    assert names == list(rig.joint_names)
    assert frames.shape == (5, 3 + 3 * rig.n_joints)
    np.testing.assert_allclose(frames[-1, :3], rig.joint_positions[0] + [0, 0.5, 0], atol=1e-6)
    for j in range(rig.n_joints):
        z, x, y = frames[-1, 3 + 3 * j : 6 + 3 * j]
        np.testing.assert_allclose(_rz_rx_ry(z, x, y), _quat.to_matrix(b.rotations[j]), atol=1e-5)
    assert "End Site" in path.read_text()
    save_bvh(tmp_path / "rest.bvh", rig)
    assert "Frames: 1" in (tmp_path / "rest.bvh").read_text()
    with pytest.raises(RigError, match="animation"):
        save_bvh(
            tmp_path / "bad.bvh", rig, dataclasses.replace(anim, rotations=anim.rotations * np.nan)
        )
    assert not (tmp_path / "bad.bvh").exists()


@pytest.mark.skipif(
    shutil.which("assimp") is None and os.environ.get("CI") != "true",
    reason="assimp (Debian assimp-utils) not installed",
)
def test_assimp_reads_the_glb(tmp_path):
    assert shutil.which("assimp"), "assimp (Debian assimp-utils) is missing under CI=true"
    rig = _tube_rig()
    anim = interpolate(
        rig, [rig.rest_pose(), rig.rest_pose().rotated("tip", [1, 0, 0], 45)], [0, 1]
    )
    path = save_gltf(tmp_path / "rig.glb", rig, animation=anim)
    out = subprocess.run(["assimp", "info", str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    text = out.stdout
    bones = [ln for ln in text.splitlines() if "Bones" in ln]
    anims = [ln for ln in text.splitlines() if "Animations" in ln]
    assert bones and int(bones[0].split(":")[1]) == rig.n_joints, text
    assert anims and int(anims[0].split(":")[1]) == 1, text


# --- rigs from analyses ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def figures():
    return figure_poses(3, kind="quadruped", seed=0)


@pytest.fixture(scope="module")
def analysis(figures):
    return sp.analyze_poses([f.mesh for f in figures], jobs=2)


@pytest.fixture(scope="module")
def rig(analysis):
    return build_rig(analysis)


def _check_weights(rig: Rig, k: int) -> None:
    w = rig.weights
    assert isinstance(w, sps.csr_matrix) and w.shape == (rig.n_vertices, rig.n_joints)
    assert np.diff(w.indptr).max() <= k
    assert w.data.min() >= 0
    np.testing.assert_allclose(np.asarray(w.sum(axis=1)).ravel(), 1, atol=1e-6)
    assert rig.parents.dtype == np.int64 and rig.parents[0] == -1
    assert np.all(rig.parents[1:] < np.arange(1, rig.n_joints))  # parents first


def _limb_of(figure) -> np.ndarray:
    """Figure bone -> its limb (the child of the root it hangs from; -1 for the root)."""
    par = figure.joint_parent
    limb = np.full(par.shape[0], -1)
    for b in range(1, par.shape[0]):
        a = b
        while par[a] != 0:
            a = par[a]
        limb[b] = a
    return limb


def _bleed(rig: Rig, fig) -> np.ndarray:
    """Per limb vertex of the figure's rest pose, the weight it takes from joints of another
    limb (each rig joint's limb: the true limb of most of the vertices it carries most of)."""
    limb = _limb_of(fig)[fig.bone_of_vertex]  # true limb of every rest vertex
    own = np.asarray(rig.weights.argmax(axis=1)).ravel()
    joint_limb = np.array(
        [
            np.bincount(limb[own == j] + 1).argmax() - 1 if np.any(own == j) else -1
            for j in range(rig.n_joints)
        ]
    )
    w = rig.weights.tocoo()
    other = (joint_limb[w.col] >= 0) & (limb[w.row] >= 0) & (joint_limb[w.col] != limb[w.row])
    bleed = np.bincount(w.row, w.data * other, minlength=rig.n_vertices)
    return bleed[limb >= 0]


def test_pose_weights_stay_on_their_limb(rig, analysis, figures):
    _check_weights(rig, 4)
    bleed = _bleed(rig, figures[0])
    print(f"\nposes: bleed mean {bleed.mean():.4f}, above 1% {np.mean(bleed > 0.01):.4f}")
    # measured: mean 0.18%, 1.2% of the limb vertices above 1% (seed 0; seeds 1 and 2: 0.35% /
    # 1.8% and 0.11% / 0.9%: a hind leg's vertices that the skeleton puts in the hip bone, or
    # in the other leg's upper bone, blending there); bounds kept from the first release
    assert bleed.mean() < 0.01, bleed.mean()
    assert np.mean(bleed > 0.01) < 0.03, np.mean(bleed > 0.01)
    # bone heat on the same skeleton, restricted to the same candidate joints: measured mean
    # 0.10%, 2.5% above 1% (seed 0; without the restriction 5.2% above 1%,
    # benchmarks/RESULTS.md, "Rig"); the same bounds
    bleed = _bleed(build_rig(analysis, weights="heat"), figures[0])
    print(f"heat: bleed mean {bleed.mean():.4f}, above 1% {np.mean(bleed > 0.01):.4f}")
    assert bleed.mean() < 0.01, bleed.mean()
    assert np.mean(bleed > 0.01) < 0.03, np.mean(bleed > 0.01)


def test_pose_rig_reproduces_its_poses(rig, analysis, figures):
    for p in range(1, len(figures)):
        truth = analysis.matched_positions()[p]
        fit = rig.fit_pose(p)
        v = rig.deform(fit)
        scale = np.sqrt(analysis.meshes[p].area / analysis.reference.area)
        # the figure poses are meshed anew: compare with the true surface (nearest vertex)
        from scipy.spatial import cKDTree

        d, _ = cKDTree(analysis.meshes[p].vertices / scale).query(v)
        assert np.mean(d) < 0.01 * rig.diagonal, (p, np.mean(d) / rig.diagonal)
        assert np.isfinite(fit.residual)
        assert truth.shape == v.shape


def test_heat_rig_on_one_mesh(figures):
    rig = build_rig_from_mesh(figures[0].mesh)
    _check_weights(rig, 4)
    assert rig.method == "heat" and rig.analysis is None
    with pytest.raises(RigError, match="max_influences"):
        build_rig_from_mesh(figures[0].mesh, max_influences=0)
    with pytest.raises(RigError, match=r"expected a spectralpose\.Mesh"):
        build_rig_from_mesh("mesh")  # type: ignore[arg-type]


def test_heat_weights_from_an_analysis(analysis):
    rig = build_rig(analysis, weights="heat", max_influences=3)
    _check_weights(rig, 3)


def test_torus_skeleton_has_a_cycle():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh = torus(48, 24)
    with pytest.raises(RigError, match="cycle"):
        build_rig_from_mesh(mesh)


def _with_holes(mesh: sp.Mesh, centres: list, radius: float) -> sp.Mesh:
    """``mesh`` without the faces whose centroid lies within ``radius`` of a centre."""
    v, f = mesh.vertices, mesh.faces
    c = v[f].mean(axis=1)
    keep = np.all([np.linalg.norm(c - np.asarray(p), axis=1) > radius for p in centres], axis=0)
    used, inverse = np.unique(f[keep], return_inverse=True)
    return sp.Mesh.from_arrays(v[used], inverse.reshape(-1, 3))


def test_a_loop_round_holes_is_cut_like_the_capped_surface():
    """Two holes facing each other across a tube (genus 0 once capped) split its contours in
    two: the skeleton gets a loop round them. The rig drops the thinner strand, as the capped
    tube's skeleton would, and says so; a torus with a hole (genus 1 once capped) is a handle
    and stays refused."""
    from spectralpose.skeleton import extract_skeleton

    closed = capsule()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the gate's open-surface warning
        holed = _with_holes(closed, [(0.5, 0, 0), (-0.5, 0, 0)], 0.25)
        assert holed.topology.n_boundary_loops == 2 and holed.topology.genus == 0
        assert extract_skeleton(holed).n_cycles == 1
        rig = build_rig_from_mesh(holed)
        ring = _with_holes(torus(48, 24), [(1.35, 0, 0)], 0.15)
    assert rig.n_joints == build_rig_from_mesh(closed).n_joints
    assert len(rig.info["warnings"]) == 1 and "open holes" in rig.info["warnings"][0]
    assert build_rig_from_mesh(closed).info["warnings"] == []
    _check_weights(rig, 4)
    assert ring.topology.n_boundary_loops == 1
    with pytest.raises(RigError, match="genus 1"):
        build_rig_from_mesh(ring)


def test_build_errors(analysis, rig):
    # one rigid part is handled (the joints come from the skeleton's bending): same joints
    one_part = dataclasses.replace(analysis, parts=np.zeros_like(analysis.parts))
    assert build_rig(one_part, weights="heat").n_joints == rig.n_joints
    with pytest.raises(RigError, match="expected a PoseAnalysis"):
        build_rig(analysis.reference)
    with pytest.raises(RigError, match="weights: unknown"):
        build_rig(analysis, weights="bbw")  # type: ignore[arg-type]
    with pytest.raises(RigError, match="max_influences"):
        build_rig(analysis, max_influences=True)  # type: ignore[arg-type]
    with pytest.raises(RigError, match="out of range"):
        rig.fit_pose(7)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(RigError, match="Shape-DNA"):
            rig.fit_pose(torus(48, 24))


def test_fit_pose_of_a_new_unregistered_mesh(rig, analysis):
    new = figure_poses(4, kind="quadruped", seed=7)[3]
    pose = rig.fit_pose(new.mesh)
    v = rig.deform(pose)
    from scipy.spatial import cKDTree

    scale = np.sqrt(new.mesh.area / analysis.reference.area)
    d, _ = cKDTree(new.mesh.vertices / scale).query(v)
    assert np.mean(d) < 0.015 * rig.diagonal, np.mean(d) / rig.diagonal


def test_glb_of_a_learnt_rig_is_json_clean(tmp_path, rig):
    anim = interpolate(rig, [rig.rest_pose(), rig.fit_pose(1)], [0.0, 1.0], fps=5)
    path = save_gltf(tmp_path / "r.glb", rig, animation=anim)
    doc, _ = read_glb(path)
    json.dumps(doc)
    np.testing.assert_allclose(
        _gltf_skin(path, 5), rig.deform(anim.pose(5)), atol=1e-5 * rig.diagonal
    )


def test_a_bone_the_poses_bend_is_split_in_its_middle():
    """One bone along a bar whose far half turns about the middle in the poses gets a joint
    there (taking the far half's vertices); the same bone moved rigidly stays whole."""
    from spectralpose.rig import _quat
    from spectralpose.rig.build import _split_bending_bones

    rng = np.random.default_rng(0)
    x = np.column_stack([rng.uniform(0, 2, 400), rng.normal(0, 0.05, (400, 2))])
    hier = {
        "parents": np.array([-1, 0]),
        "heads": np.array([[-1.0, 0, 0], [0.0, 0, 0]]),
        "tails": np.array([[0.0, 0, 0], [2.0, 0, 0]]),
        "names": ("root", "bone01_tip"),
    }
    label = np.ones(400, dtype=np.int64)
    far = x[:, 0] > 1
    bent, moved = [], []
    for deg in (0, 30, 60):
        r = _quat.rotvec_to_matrix(np.array([[0, 0, np.radians(deg)]]))[0]
        y = x.copy()
        y[far] = (x[far] - [1.0, 0, 0]) @ r.T + [1.0, 0, 0]
        bent.append(y + rng.normal(0, 0.01, y.shape))  # a correspondence's jitter
        moved.append(x @ r.T + [0.1 * deg / 30, 0, 0] + rng.normal(0, 0.01, y.shape))
    out, new_label = _split_bending_bones(x, np.stack(bent), label, hier)
    assert len(out["names"]) == 3 and out["parents"].tolist() == [-1, 0, 1]
    np.testing.assert_allclose(out["heads"][2], [1.0, 0, 0])
    np.testing.assert_allclose(out["tails"][1], [1.0, 0, 0])
    assert np.all(new_label[far] == 2) and np.all(new_label[~far] == 1)
    assert out["segment"].tolist() == [0, 1, 1]  # one skeleton bone, two rig joints
    same, same_label = _split_bending_bones(x, np.stack(moved), label, hier)
    assert same is hier and np.array_equal(same_label, label)


def test_icp_undoes_a_correspondence_slide():
    """Targets slid along the surface (each vertex matched to the vertex 0.1 further along the
    tube, the rest of a correspondence's typical slide, all in one direction): the fit to the
    targets inherits the slide; the articulated ICP on the target's surface removes more than
    half of it (measured: 0.0326 -> 0.0130 of the diagonal, mean error against the true
    positions, reached in 5 rounds: the correspondence prior keeps the rest, as it must where
    the surface leaves a slide free)."""
    from scipy.spatial import cKDTree

    from spectralpose.rig.fit import Surface, _Kinematics, fit_surface, fit_targets

    rig = _tube_rig()
    pose = rig.rest_pose().rotated("tip", [1.0, 0, 0], 40).rotated("root", [0, 1.0, 0], 20)
    truth = rig.deform(pose)
    x = rig.rest_vertices
    _, k = cKDTree(x).query(x + [0, 0, 0.1])  # the vertex 0.1 further along z
    y = truth[k]
    kin = _Kinematics.of(x, rig.joint_positions, rig.parents)
    _, _, res = fit_targets(kin, rig.weights, y)
    before = np.linalg.norm(y + res - truth, axis=1).mean() / rig.diagonal
    rot, trans, _, _ = fit_surface(kin, rig.weights, rig.faces, y, Surface.of(truth, rig.faces))
    fitted = Pose(_quat.from_matrix(rot), trans, rig.joint_names)
    after = np.linalg.norm(rig.deform(fitted) - truth, axis=1).mean() / rig.diagonal
    assert after < 0.5 * before, (before, after)
    assert after < 0.02, after
