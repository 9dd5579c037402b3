"""Pose transfer between figures of one kind and other proportions (issue 13), against the
procedural ground truth: the same joint rotations on both figures (samples.FigureProportions).

The source is the figure's exact rig (its own bones, one-hot weights, the true rotations), so
these tests measure the transfer alone (matching, re-jointing, carrying the rotations) and the
target's rig from one mesh (skeleton, bone heat). Errors are mean vertex distances after the
best rigid alignment, as fractions of the target's bounding-box diagonal; the target's rest
vertices are moved by their true bone to give the true transferred pose.
"""

from __future__ import annotations

import re
import warnings
from functools import cache

import numpy as np
import pytest
import scipy.sparse as sps

import spectralpose as sp
from spectralpose import samples
from spectralpose.errors import RigError, SkeletonMatchError
from spectralpose.rig import Pose, Rig, _quat, interpolate
from spectralpose.rig.transfer import (
    _fingerprint,
    _is_carried,
    _posed,
    absolute_pose,
    relative_pose,
)
from spectralpose.samples import FigureProportions, articulated_figure, figure_pose_names

#: The other build of each kind: every proportion changed at once, by 15-30%.
PROPORTIONS = {
    "quadruped": FigureProportions(body=1.2, limbs=1.25, neck=0.8, girth=1.15, tail=1.3),
    "humanoid": FigureProportions(body=1.15, limbs=0.85, neck=1.2, girth=1.2),
}

# Measured with this file (benchmarks/RESULTS.md, "Pose transfer", session 12): quadruped walk
# 0.0065, gallop 0.0127, look 0.0134, crouch 0.0135 (rest pose 0.024-0.044); humanoid walk
# 0.0066, wave 0.0083, sit 0.0133, star 0.0079 (rest 0.030-0.058). Before session 12 the tail
# went unmatched (the assignment's cost of refusing a pair depended on the partner's length)
# and the humanoid's right leg was the root bone, with no knee: quadruped look 0.0201, humanoid
# sit 0.0249. Session 13 (the source's whole joint tree carried into the target): quadruped
# 0.0060 0.0103 0.0124 0.0098 (rest 0.25 0.24 0.43 0.32), humanoid 0.0061 0.0059 0.0124 0.0065
# (0.17 0.20 0.22 0.15).
#: Per kind: the worst pose measured + 10%; both under the issue's 2% of the diagonal.
WORST = {"quadruped": 0.0137, "humanoid": 0.0137}
#: The issue's floor for every pose, as a fraction of the target's diagonal.
ISSUE_WORST = 0.02
#: Every pose: at most this fraction of the untransferred (rest pose) error; measured worst
#: 0.43 (quadruped look), 0.22 (humanoid sit); + 10%.
RATIO = 0.47


def truth_rig(fig: samples.ArticulatedFigure) -> Rig:
    """The figure's exact rig: its bones, its vertices one-hot to their bone."""
    n, b = fig.mesh.n_vertices, fig.n_bones
    w = sps.csr_matrix((np.ones(n), (np.arange(n), fig.bone_of_vertex)), shape=(n, b))
    return Rig(
        fig.mesh.vertices,
        fig.mesh.faces,
        fig.rest_joint_positions,
        fig.joint_parent,
        fig.joint_names,
        fig.bone_tails,
        w,
        "truth",
    )


def truth_pose(fig: samples.ArticulatedFigure) -> Pose:
    r = samples._rotation_matrices(np.asarray(fig.angles))
    return Pose(_quat.from_matrix(r), np.zeros(3), fig.joint_names)


def posed(rest: samples.ArticulatedFigure, fig: samples.ArticulatedFigure) -> np.ndarray:
    """``rest``'s vertices moved by their true bone into ``fig``'s pose."""
    t = np.asarray(fig.bone_transforms)[rest.bone_of_vertex]
    return np.einsum("nij,nj->ni", t[:, :3, :3], rest.mesh.vertices) + t[:, :3, 3]


def rigid_error(x: np.ndarray, y: np.ndarray) -> float:
    xm, ym = x.mean(axis=0), y.mean(axis=0)
    r = _quat.kabsch(x - xm, y - ym, np.ones(x.shape[0]))
    return float(np.linalg.norm((x - xm) @ r.T - (y - ym), axis=1).mean())


@cache
def figures(kind: str) -> tuple[list, list]:
    names = figure_pose_names(kind)  # type: ignore[arg-type]
    src = [articulated_figure(p, kind=kind, seed=0) for p in names]  # type: ignore[arg-type]
    tgt = [
        articulated_figure(p, kind=kind, seed=7, proportions=PROPORTIONS[kind])  # type: ignore[arg-type]
        for p in names
    ]
    return src, tgt


@cache
def rigs(kind: str) -> tuple[Rig, Rig, Rig]:
    src, tgt = figures(kind)
    source = truth_rig(src[0])
    plain = sp.build_rig_from_mesh(tgt[0].mesh)
    return source, plain, sp.retarget_rig(source, plain)


# --- procedural ground truth -------------------------------------------------------------


def test_default_proportions_reproduce_the_standard_figure():
    a = articulated_figure("walk", seed=3)
    b = articulated_figure("walk", seed=3, proportions=FigureProportions())
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(a.mesh.faces, b.mesh.faces)
    np.testing.assert_array_equal(a.bone_transforms, b.bone_transforms)


@pytest.mark.parametrize("kind", ["quadruped", "humanoid"])
def test_proportions_scale_bones_and_keep_the_rotations(kind):
    src, tgt = figures(kind)
    prop = PROPORTIONS[kind]
    a, b = src[1], tgt[1]
    assert a.joint_names == b.joint_names
    np.testing.assert_array_equal(a.angles, b.angles)
    length_a = np.linalg.norm(np.asarray(a.bone_tails) - a.joint_positions, axis=1)
    length_b = np.linalg.norm(np.asarray(b.bone_tails) - b.joint_positions, axis=1)
    factors = np.array([prop.length_of(n) for n in a.joint_names])
    np.testing.assert_allclose(length_b / length_a, factors, rtol=1e-12)  # exact by design
    np.testing.assert_allclose(b.joint_radii / a.joint_radii, prop.girth, rtol=1e-12)
    assert a.mesh.n_vertices != b.mesh.n_vertices  # its own triangulation


def test_arms_lengthen_the_arms_only():
    """``arms`` (a great ape's build) scales the humanoid's arms on top of ``limbs``."""
    prop = FigureProportions(arms=1.45, limbs=1.1)
    assert prop.length_of("elbow_l") == pytest.approx(1.45 * 1.1)
    assert prop.length_of("knee_r") == pytest.approx(1.1)
    a = articulated_figure(kind="humanoid", seed=None, resolution=30)
    b = articulated_figure(kind="humanoid", seed=None, resolution=30, proportions=prop)
    length_a = np.linalg.norm(np.asarray(a.bone_tails) - a.joint_positions, axis=1)
    length_b = np.linalg.norm(np.asarray(b.bone_tails) - b.joint_positions, axis=1)
    factors = np.array([prop.length_of(n) for n in a.joint_names])
    np.testing.assert_allclose(length_b / length_a, factors, rtol=1e-12)


@pytest.mark.parametrize(
    ("value", "match"),
    [(0.3, r"proportions.limbs: expected a factor in \[0.5, 2\]"), ("x", "expected a number")],
)
def test_proportions_are_validated(value, match):
    with pytest.raises(ValueError, match=match):
        FigureProportions(limbs=value)
    with pytest.raises(ValueError, match="expected a FigureProportions"):
        articulated_figure(proportions={"limbs": 1.2})  # type: ignore[arg-type]


# --- matching ----------------------------------------------------------------------------


def limb_name(truth: samples.ArticulatedFigure, rig: Rig, chain: tuple[int, ...]) -> str:
    """The figure's limb at a rig chain's end: the true bones of the 20 vertices nearest its
    last tail, by majority, without the segment (``elbow_fl`` is limb ``fl``)."""
    x = truth.mesh.vertices
    near = np.argsort(np.linalg.norm(x - rig.bone_tails[chain[-1]], axis=1))[:20]
    name = truth.joint_names[int(np.bincount(np.asarray(truth.bone_of_vertex)[near]).argmax())]
    if name in ("neck", "head"):
        return "head"
    if name.startswith("tail"):
        return "tail"
    return re.sub(r"^[a-z]+_", "", name)


@pytest.mark.parametrize("kind", ["quadruped", "humanoid"])
def test_match_pairs_every_limb_with_its_counterpart(kind):
    src, tgt = figures(kind)
    source, plain, retargeted = rigs(kind)
    # every limb finds its counterpart, on the plain target (limbs from branch points, no
    # knees) and the re-jointed one (measured: quadruped 6 of 6, its tail 1.3 times longer on
    # the target; humanoid 5 of 5); a matched limb is never another limb (no left/right or
    # front/back swap)
    for target in (plain, retargeted):
        m = sp.match_skeletons(source, target)
        n_limbs = int(m.source_limb.sum())
        assert n_limbs == (6 if kind == "quadruped" else 5)
        limbs = [(s, t) for s, t in m.chain_pairs if m.source_limb[s]]
        assert len(limbs) == n_limbs, m.unmatched_limbs
        for s, t in limbs:
            assert limb_name(src[0], source, m.source_chains[s]) == limb_name(
                tgt[0], target, m.target_chains[t]
            )
        assert len(m.unmatched_limbs[0]) == n_limbs - len(limbs)
        assert 0 < m.score <= 1
        np.testing.assert_allclose(m.rotation @ m.rotation.T, np.eye(3), atol=1e-9)


def test_retarget_gives_the_target_the_sources_knees():
    source, plain, retargeted = rigs("quadruped")
    assert plain.n_joints < source.n_joints  # branch points and ends only
    m = sp.match_skeletons(source, retargeted)
    for s, t in m.chain_pairs:
        if m.source_limb[s]:
            assert len(m.target_chains[t]) == len(m.source_chains[s])
    w = retargeted.weights
    np.testing.assert_allclose(np.asarray(w.sum(axis=1)).ravel(), 1, atol=1e-9)
    assert w.data.min() >= 0


def test_a_carried_rig_takes_each_namesakes_rotation_and_no_other_rig_does():
    source, _, carried = rigs("quadruped")
    src, tgt = figures("quadruped")
    # the whole tree is carried (spine and tail included), recorded with the source's print
    assert set(carried.joint_names) == set(source.joint_names)
    assert carried.info["carried_from"] == _fingerprint(source)
    m = sp.match_skeletons(source, carried)
    u = np.asarray(carried.info["carried_rotation"])  # the warp's rotation, source -> target
    np.testing.assert_allclose(u @ u.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(u) > 0
    q = u.T
    pose = truth_pose(src[3])
    ws, _ = source.world_transforms(pose)
    wt, _ = carried.world_transforms(sp.transfer_pose(source, pose, carried, m))
    index = {n: i for i, n in enumerate(source.joint_names)}
    for j, name in enumerate(carried.joint_names):  # world rotations conjugated, bone by bone
        np.testing.assert_allclose(wt[j], q.T @ ws[index[name]] @ q, atol=1e-9)
    # another rig with the same joint names (the other build's exact rig) is not its source
    other = truth_rig(tgt[0])
    assert other.joint_names == source.joint_names and not _is_carried(other, carried)


def test_too_different_skeletons_are_refused_naming_the_limbs():
    source, _, _ = rigs("quadruped")
    stick = sp.build_rig_from_mesh(samples.capsule())
    with pytest.raises(SkeletonMatchError, match=r"too different.*unmatched source limbs: ") as e:
        sp.match_skeletons(source, stick)
    assert len(e.value.unmatched_source) >= 3


# --- transfer ----------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["quadruped", "humanoid"])
def test_transfer_lands_on_the_true_pose(kind):
    src, tgt = figures(kind)
    source, _, target = rigs(kind)
    m = sp.match_skeletons(source, target)
    diag = target.diagonal
    errors, ratios = [], []
    for a, b in zip(src[1:], tgt[1:], strict=True):
        pose = sp.transfer_pose(source, truth_pose(a), target, m)
        truth = posed(tgt[0], b)
        e = rigid_error(target.deform(pose), truth) / diag
        errors.append(e)
        ratios.append(e / (rigid_error(target.rest_vertices, truth) / diag))
    print(f"\n{kind}: transfer errors {np.round(errors, 4)}, / rest {np.round(ratios, 2)}")
    assert max(errors) <= min(WORST[kind], ISSUE_WORST), errors
    assert max(ratios) <= RATIO, ratios


@pytest.mark.parametrize(("kind", "base"), [("quadruped", "gallop"), ("humanoid", "star")])
def test_a_source_rested_in_a_pose_is_carried_from_the_pose_the_target_stands_in(kind, base):
    # the source rig's rest is a gallop (a rig learnt from poses rests in its reference pose,
    # whatever that is), the target stands: the limbs are paired in the source's standing
    # pose and every pose is carried relative to it; the figures match the standing source's
    src, tgt = figures(kind)
    truth, one_mesh, _ = rigs(kind)  # the figure's exact rig; the target rigged from its mesh
    names = figure_pose_names(kind)  # type: ignore[arg-type]
    poses = [truth.rest_pose()] + [truth_pose(a) for a in src[1:]]
    b = poses[names.index(base)]
    source = _posed(truth, b)
    rel = [relative_pose(truth, b, p) for p in poses]
    for p, r in zip(poses, rel, strict=True):  # one-hot weights: the same meshes exactly
        np.testing.assert_allclose(source.deform(r), truth.deform(p), atol=1e-9 * truth.diagonal)
    target = sp.retarget_rig(source, one_mesh, source_poses=rel)
    m = sp.match_skeletons(source, target, source_poses=rel)
    assert m.source_posture == 0 and m.source_base is rel[0]  # paired standing
    assert m.unmatched_limbs == ((), ())
    diag = target.diagonal
    errors = [
        rigid_error(target.deform(sp.transfer_pose(source, r, target, m)), posed(tgt[0], f)) / diag
        for r, f in zip(rel[1:], tgt[1:], strict=True)
    ]
    print(f"\n{kind} rested in {base}: transfer errors {np.round(errors, 4)}")
    assert max(errors) <= min(WORST[kind], ISSUE_WORST), errors
    # without the poses the gallop is the reference: the target's standing rest is read as
    # a gallop and every pose lands off by more
    plain = sp.retarget_rig(source, one_mesh)
    m0 = sp.match_skeletons(source, plain)
    off = [
        rigid_error(plain.deform(sp.transfer_pose(source, r, plain, m0)), posed(tgt[0], f)) / diag
        for r, f in zip(rel[1:], tgt[1:], strict=True)
    ]
    assert np.mean(off) > 2 * np.mean(errors), (off, errors)


@pytest.mark.parametrize(("kind", "base"), [("quadruped", "gallop"), ("humanoid", "star")])
def test_poses_carried_back_to_the_source_return_to_themselves(kind, base):
    # a rig carried from a source rested in a gallop, in the source's standing posture: each
    # pose there and back (the carried rig's poses onto the rig it came from) is the pose it
    # was, bone for bone, relative to the gallop the source rests in
    src, _ = figures(kind)
    truth, one_mesh, _ = rigs(kind)
    names = figure_pose_names(kind)  # type: ignore[arg-type]
    poses = [truth.rest_pose()] + [truth_pose(a) for a in src[1:]]
    b = poses[names.index(base)]
    source = _posed(truth, b)
    rel = [relative_pose(truth, b, p) for p in poses]
    target = sp.retarget_rig(source, one_mesh, source_poses=rel)
    assert target.info["carried_base"] is rel[0]
    there = sp.match_skeletons(source, target, source_poses=rel)
    back = sp.match_skeletons(target, source)
    diag = source.diagonal
    for r in rel[1:]:
        moved = sp.transfer_pose(target, sp.transfer_pose(source, r, target, there), source, back)
        err = np.linalg.norm(source.deform(moved) - source.deform(r), axis=1).max() / diag
        assert err <= 1e-9, err  # one frame rotation both ways (info["carried_rotation"])
    # relative_pose and absolute_pose undo each other
    again = absolute_pose(truth, b, relative_pose(truth, b, poses[1]))
    np.testing.assert_allclose(truth.deform(again), truth.deform(poses[1]), atol=1e-9 * diag)


def test_rest_goes_to_rest_and_the_match_is_reused():
    source, _, target = rigs("quadruped")
    pose = sp.transfer_pose(source, source.rest_pose(), target)
    np.testing.assert_allclose(target.deform(pose), target.rest_vertices, atol=1e-9)


def test_animation_transfers_frame_by_frame():
    src, _ = figures("quadruped")
    source, _, target = rigs("quadruped")
    anim = interpolate(source, [truth_pose(src[0]), truth_pose(src[1])], [0.0, 0.2], fps=10)
    out = sp.transfer_animation(source, anim, target)
    assert out.joint_names == target.joint_names and out.n_frames == anim.n_frames
    np.testing.assert_array_equal(out.times, anim.times)
    m = sp.match_skeletons(source, target)
    for f in range(anim.n_frames):
        one = sp.transfer_pose(source, anim.pose(f), target, m)
        np.testing.assert_allclose(
            target.deform(out.pose(f)), target.deform(one), atol=1e-9 * target.diagonal
        )
    assert np.all(np.sum(out.rotations[1:] * out.rotations[:-1], axis=2) >= 0)


def test_bad_input_is_refused():
    source, plain, target = rigs("quadruped")
    with pytest.raises(RigError, match="source_rig: expected a Rig"):
        sp.match_skeletons("horse", target)  # type: ignore[arg-type]
    with pytest.raises(RigError, match="pose: made for a rig"):
        sp.transfer_pose(source, target.rest_pose(), target)
    with pytest.raises(RigError, match="match: made for other rigs"):
        sp.transfer_pose(source, source.rest_pose(), target, sp.match_skeletons(source, plain))
    with pytest.raises(RigError, match="match: expected a SkeletonMatch"):
        sp.transfer_pose(source, source.rest_pose(), target, match="auto")  # type: ignore[arg-type]
    with pytest.raises(RigError, match="source_poses: expected a sequence of Pose"):
        sp.match_skeletons(source, target, source_poses=source.rest_pose())  # type: ignore[arg-type]
    with pytest.raises(RigError, match=r"source_poses\[0\]: a pose of another rig"):
        sp.match_skeletons(source, target, source_poses=[target.rest_pose()])
    with pytest.raises(RigError, match=r"source_poses\[1\]: expected a Pose"):
        sp.match_skeletons(source, target, source_poses=[source.rest_pose(), "walk"])  # type: ignore[list-item]
    with pytest.raises(RigError, match="anim_s: expected an Animation"):
        sp.transfer_animation(source, source.rest_pose(), target)  # type: ignore[arg-type]


def test_a_target_of_several_components_is_rigged_on_its_largest():
    src, tgt = figures("quadruped")
    source, _, _ = rigs("quadruped")
    body, ball = tgt[0].mesh, samples.icosphere(2, radius=0.1)
    with pytest.warns(sp.MeshQualityWarning, match="2 connected components"):
        two = sp.Mesh.from_arrays(
            np.vstack([body.vertices, ball.vertices + np.array([0.0, 0.0, 2.2])]),
            np.vstack([body.faces, ball.faces + body.n_vertices]),
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sp.MeshQualityWarning)  # the same, from the skeleton
        rig = sp.target_rig(source, two)
    assert rig.n_vertices == two.n_vertices
    m = sp.match_skeletons(source, rig)
    assert int(m.source_limb.sum()) - len(m.unmatched_limbs[0]) >= 5
    pose = sp.transfer_pose(source, truth_pose(src[1]), rig, m)
    x = rig.deform(pose)
    assert np.all(np.isfinite(x))
    # the body lands where the single-component target does (the ball rides along)
    alone = rigs("quadruped")[2]
    y = alone.deform(sp.transfer_pose(source, truth_pose(src[1]), alone))
    n = body.n_vertices
    assert rigid_error(x[:n], y) / alone.diagonal < 0.01
