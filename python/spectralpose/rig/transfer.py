"""Pose and motion transfer between similar characters, with no hand-placed markers (paper
Section 7.3: "a graph or skeleton matching algorithm can find the correspondence between two
similar skeletons; after that, a pose driven by a skeleton can be transformed").

1. **Chains.** Each rig's joint tree is cut into chains: maximal runs of joints where every
   joint but the last has exactly one child (subtrees spanning less than :data:`TINY_LIMB` of
   the diagonal are details, on no chain). Chains ending in a joint without children are
   *limbs* (legs, arms, the neck and head, a tail); the others are the *trunk*. A limb is
   parametrized along its chord, extended to where its line meets its parent bone.
2. **Canonical frame.** Every rig's rest mesh is centred on its centroid, divided by the square
   root of its area (units cancel) and turned into its principal axes (a proper frame). Each
   chain is described by :data:`N_SAMPLES` points along its chord.
3. **Matching** (:func:`match_skeletons`). For each of the 24 proper rotations that permute and
   flip the target's principal axes onto the source's, the chains are paired by an optimal
   assignment (:func:`scipy.optimize.linear_sum_assignment`) of the mean distance between their
   sample points (a limb may also be compared turned about its attachment, at
   :data:`ANGLE_WEIGHT` per radian); the best rotation is refined by a rigid least-squares fit
   of the matched samples and the assignment redone (:data:`REFINE_ROUNDS`). Chains left
   unmatched are then paired among themselves under an affine map of the bodies fitted to the
   pairs made (a camel's rump, and the tail hanging from it, sit higher than a horse's); the
   pairs made stay. A pair is refused
   — the chains stay unmatched — when its distance exceeds :data:`MATCH_TOLERANCE` times the
   chains' length (a chain left out costs the tolerance times its own length, so refusing is
   never cheaper than a good pair). Since the frames are proper rotations (a mirror is never
   allowed), left and right cannot swap without front and back swapping too, which the head,
   the tail and the leg positions rule out. Given the source's poses, this is done in each
   of its postures (its rest, each pose) and the posture the target's rest matches best
   (highest score) is kept: the match's *base*.
4. **Joints the target lacks** (:func:`retarget_rig`, :func:`target_rig`): a target built
   from one mesh has no knees or elbows, one bone for a whole back and its limbs starting at
   the skeleton's branch points. The source's whole joint tree (in the base posture) is
   carried into it by an affine map of the bodies (:func:`_affine_warp`, fitted to the
   matched trunk chords and the points where the matched limbs join the body: a longer or
   taller body is stretched, not only scaled); each matched limb is then stretched along its
   chord so that its end lands on the target limb's end (the source's rest mesh is rigged
   from one mesh too, so limbs are compared as built the same way); source limbs without a
   counterpart are left out. The target's vertices go to the nearest carried
   bone of their own limb (the body before a limb's first pivot to its parent), the others
   to the nearest trunk bone, and the bone-heat weights are recomputed. The rig records the
   source it was carried from (``info["carried_from"]``).
5. **Transfer** (:func:`transfer_pose`). A bone's pose is carried as its *world rotation
   relative to its rest* (what deformation transfer, Sumner & Popović 2004, carries per
   triangle), which does not depend on bone lengths. Onto a rig carried from the source, and
   from such a rig back onto its source, every bone takes its namesake's rotation, conjugated
   by the bodies' relative orientation recorded when it was carried (the warp's rotation,
   ``info["carried_rotation"]``) and taken relative to the posture it was carried from
   (``info["carried_base"]``): the same tree, so nothing is lost in between (the Sumner cat
   onto its own mesh rigged from that mesh alone: 1.7% of the diagonal against 5.0% with only
   the limbs re-jointed; the horse 1.2% against 2.8%; there and back is the identity).
   Between other rigs every matched target bone has source rest points
   under it (by chain fraction on a matched limb, through the aligned frames on the trunk);
   its rotation is the one that carries the source's material under its head, tail and
   children's heads where the source's skinning moves it, pulled towards the material's own
   rotation inside the bone, conjugated into the target's frame. Unmatched target joints
   (and joints without a namesake) take the same estimate from the source's material where
   the aligned frames put them (a horse's tail on a camel with none follows its rump). The
   root's motion is the source's under it, scaled by the
   ratio of the characters' sizes. With a base posture, the source is re-rested in it and
   each pose taken relative to it (:func:`relative_pose`): the target's rest is the base,
   not the source's rest.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps
from scipy.optimize import linear_sum_assignment

from ..errors import RigError, SkeletonMatchError
from . import _quat
from .animation import Animation
from .build import breadth_first, capped_genus, tree_skeleton
from .model import Pose, Rig, _readonly, dominant_joint
from .weights import heat_weights

__all__ = [
    "MATCH_TOLERANCE",
    "SkeletonMatch",
    "absolute_pose",
    "match_skeletons",
    "relative_pose",
    "retarget_rig",
    "target_rig",
    "transfer_animation",
    "transfer_pose",
]

#: A chain pair is refused when the mean distance between their samples (in each rest mesh's
#: canonical frame, units of the square root of its area) exceeds this fraction of the
#: chains' mean length: a limb more than half its own length away from its counterpart is
#: another limb. Not tuned on any model.
MATCH_TOLERANCE = 0.5

#: Cost of turning a limb about its attachment onto its counterpart's direction, per radian,
#: in the units of the sample distance (fractions of the limbs' length): a right angle costs
#: as much as a limb displaced by 40% of its length. Limbs in one place differ only by their
#: direction (left and right legs from one branch point), and rest postures differ (arms in a
#: T or an A, 55 degrees apart).
ANGLE_WEIGHT = 0.25

#: Sample points per chain (equal arc-length steps, both ends included).
N_SAMPLES = 5

#: Rounds of (rigid fit of the matched samples, re-assignment) after the best axis permutation.
REFINE_ROUNDS = 4


# --------------------------------------------------------------------------------------------
# chains and frames
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Chains:
    chains: tuple[tuple[int, ...], ...]
    limb: np.ndarray  # (C,) bool
    chord: np.ndarray  # (C, 2, 3) rest start and end of each chain's chord
    bounds: tuple[np.ndarray, ...]  # per chain (k+2,): 0, the k joints' head fractions, 1
    seg_joint: tuple[np.ndarray, ...]  # per chain (k+1,): joint of each segment (0: parent)
    length: np.ndarray  # (C,) chord length


#: Rest vertices whose skin weights are averaged to move a point inside a limb (a ring of
#: the limb's surface around it at the meshes' usual resolution).
SKIN_NEIGHBOURS = 16

#: Points along a target bone whose source motion gives the bone's rotation.
BONE_SAMPLES = 5

#: The samples keep this fraction of the bone's length away from both of its ends: the
#: material at a joint moves half with each bone.
BONE_MARGIN = 0.2

#: Weight of the material's rotation inside a bone against each unit direction (its tail,
#: its children's heads) in the bone's rotation: one direction's worth, so it sets the twist
#: about a lone direction and yields where two directions disagree with it.
TWIST_WEIGHT = 1.0

#: A branch of the skeleton spanning less than this fraction of the rest mesh's diagonal is a
#: detail (an ear, a horn, a spur left where a cycle was cut), not a limb to match: it follows
#: the source's material where it lies. The shortest limbs of an animal (a tail, a head) are
#: several times longer.
TINY_LIMB = 0.06

#: A chain ending in branches that all span less than this fraction of the chain so far (a
#: head with ears, a hand with fingers) continues into the straightest of them: a limb's end
#: is not a branch point of the body.
SIDE_BRANCH = 0.5

#: A limb's chord is extended to its parent bone's axis unless the two lines are closer to
#: parallel than this (sine of the angle between them): their meeting point is then unstable.
EXTEND_MIN_SINE = 0.5


def _chains(rig: Rig) -> _Chains:
    """The rig's chains: maximal runs of joints where each joint but the last has exactly one
    child. A chain whose last joint has no children is a limb (run from the root outwards);
    so is the root bone itself when every other bone hangs from its head (a rig's root bone
    may be a leg). The others are trunk.

    A limb is parametrized along its chord from where its line meets its parent bone (a rig
    from poses has its hip pivot below the trunk, one from a single mesh at the skeleton's
    branch point: both chords then start at the trunk) to its end. Interior pivots are
    projected on the chord (pivots the poses moved off the limb's axis, where a joint hardly
    turns, still get a sensible place); fractions are non-decreasing."""
    nj = rig.n_joints
    heads, tails = rig.joint_positions, rig.bone_tails
    # a subtree spanning less than TINY_LIMB of the diagonal is a detail, on no chain
    extent = np.linalg.norm(tails - heads, axis=1)
    for j in range(nj - 1, 0, -1):  # parents come first: children are done before them
        p = int(rig.parents[j])
        reach = (
            float(np.linalg.norm(tails[j] - heads[p]))
            + extent[j]
            - float(np.linalg.norm(tails[j] - heads[j]))
        )
        extent[p] = max(extent[p], reach)
    # the farthest bone end of every subtree (for the direction a subtree leaves in)
    far = tails.copy()
    for j in range(nj - 1, 0, -1):
        p = int(rig.parents[j])
        if np.linalg.norm(far[j] - heads[p]) > np.linalg.norm(far[p] - heads[p]):
            far[p] = far[j]
    tiny = TINY_LIMB * rig.diagonal
    children: list[list[int]] = [[] for _ in range(nj)]
    for j, p in enumerate(rig.parents):
        if p >= 0 and extent[j] >= tiny:
            children[int(p)].append(j)
    out: list[tuple[int, ...]] = []
    stack = [0]
    while stack:
        chain = [stack.pop()]
        while True:
            kids = children[chain[-1]]
            if len(kids) == 1:
                chain.append(kids[0])
                continue
            # a long chain ending in short branches (a head with ears, a hand with fingers)
            # goes on into the straightest of them; the others are details
            end = chain[-1]
            so_far = float(np.linalg.norm(tails[end] - heads[chain[0]]))
            if len(kids) > 1 and max(extent[k] for k in kids) < SIDE_BRANCH * so_far:
                way = tails[end] - heads[chain[0]]
                way = way / max(float(np.linalg.norm(way)), 1e-300)

                def straightness(k: int, way: np.ndarray = way, end: int = end) -> float:
                    d = far[k] - tails[end]
                    return float(d @ way) / max(float(np.linalg.norm(d)), 1e-300)

                best = max(kids, key=straightness)
                children[end] = [best]
                chain.append(best)
                continue
            break
        out.append(tuple(chain))
        stack.extend(reversed(children[chain[-1]]))
    root_is_leaf = bool(children[0]) and all(
        np.linalg.norm(heads[c] - heads[0]) < np.linalg.norm(heads[c] - tails[0])
        for c in children[0]
    )
    limb = np.array([not children[c[-1]] or (c == (0,) and root_is_leaf) for c in out])
    return _chain_geometry(rig, tuple(out), limb)


def _chains_like(rig: Rig, like: _Chains) -> _Chains:
    """The chains of ``like`` (a rig with the same joint tree, in another pose) measured on
    ``rig``'s joints: the same indices, its own chords."""
    return _chain_geometry(rig, like.chains, like.limb)


def _chain_geometry(rig: Rig, out: tuple[tuple[int, ...], ...], limb: np.ndarray) -> _Chains:
    """Chords, joint fractions and lengths of the chains ``out`` (:func:`_chains`)."""
    heads, tails = rig.joint_positions, rig.bone_tails
    tiny = TINY_LIMB * rig.diagonal
    bone_length = np.linalg.norm(tails - heads, axis=1)
    chords, bounds, seg_joint, length = [], [], [], []
    for c, is_limb in zip(out, limb, strict=True):
        a, b = heads[c[0]], tails[c[-1]]
        parent = int(rig.parents[c[0]])
        anchor = parent if parent >= 0 else c[0]
        if is_limb and parent >= 0:
            # the bone the limb hangs from, above the stubs a skeleton leaves at its branch
            # points (their direction means nothing)
            hang = parent
            while rig.parents[hang] >= 0 and bone_length[hang] < tiny:
                hang = int(rig.parents[hang])
            a = _meet(b, a, heads[hang], tails[hang])
        chord = b - a
        total = float(np.linalg.norm(chord))
        if total > 0:
            f = np.clip((heads[list(c)] - a) @ chord / total**2, 0.0, 1.0)
            f = np.maximum.accumulate(f)
        else:
            f = np.linspace(0, 1, len(c) + 1)[:-1]
        chords.append(np.stack([a, b]))
        bounds.append(np.concatenate([[0.0], f, [1.0]]))
        seg_joint.append(np.array([anchor, *c], dtype=np.int64))
        length.append(total)
    return _Chains(out, limb, np.array(chords), tuple(bounds), tuple(seg_joint), np.array(length))


def _meet(tip: np.ndarray, start: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """The point of the line ``tip -> start``, extended beyond ``start``, nearest the parent
    bone's segment ``p0 -> p1``; ``start`` itself when the line runs near parallel to the
    segment (:data:`EXTEND_MIN_SINE`) or the point lies back towards the tip. The extension
    is capped at half the chain's length (a parent bone far off the limb's line, such as a
    trunk the limb hangs from by its other end, must not drag the chain's start away)."""
    u = start - tip
    nu = float(np.linalg.norm(u))
    if nu < 1e-12:
        return start
    u = u / nu
    v = p1 - p0
    nv = float(np.linalg.norm(v))
    if nv > 1e-12 and float(np.linalg.norm(np.cross(u, v / nv))) < EXTEND_MIN_SINE:
        return start
    seg = p0 + np.linspace(0.0, 1.0, 21)[:, None] * v[None]  # the segment, sampled
    t = (seg - tip) @ u  # feet of the samples on the line, from the tip
    d = np.linalg.norm(tip + t[:, None] * u - seg, axis=1)
    k = int(np.argmin(d))
    t_best = min(float(t[k]), 1.5 * nu)
    return tip + t_best * u if t_best > nu else start


def _along(chord: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Points at fractions ``f`` along a chain's chord (2, 3): (len(f), 3)."""
    return chord[0] + np.asarray(f)[:, None] * (chord[1] - chord[0])[None]


def _segment_at(bounds: np.ndarray, f: float) -> int:
    """Index of the chain segment that contains fraction ``f``."""
    return int(np.clip(np.searchsorted(bounds, f, side="right") - 1, 0, len(bounds) - 2))


@dataclass(frozen=True)
class _Frame:
    centre: np.ndarray  # (3,)
    size: float  # sqrt(area)
    axes: np.ndarray  # (3, 3) rows: principal axes, det +1

    def to_canonical(self, x: np.ndarray) -> np.ndarray:
        return (x - self.centre) @ self.axes.T / self.size


def _frame(rig: Rig) -> _Frame:
    v, f = rig.rest_vertices, rig.faces
    area_f = 0.5 * np.linalg.norm(
        np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1
    )
    area = float(area_f.sum())
    centroids = v[f].mean(axis=1)
    centre = (area_f @ centroids) / area
    d = centroids - centre
    cov = (d * area_f[:, None]).T @ d / area
    _, vec = np.linalg.eigh(cov)
    axes = vec[:, ::-1].T.copy()
    if np.linalg.det(axes) < 0:
        axes[2] *= -1
    return _Frame(centre, float(np.sqrt(area)), axes)


def _proper_permutations() -> list[np.ndarray]:
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            m = np.zeros((3, 3))
            m[np.arange(3), perm] = signs
            if np.linalg.det(m) > 0:
                out.append(m)
    return out


# --------------------------------------------------------------------------------------------
# matching
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SkeletonMatch:
    """Which joints and limbs of two rigs correspond. Build it with :func:`match_skeletons`.

    Attributes
    ----------
    source_names, target_names : tuple of str
        The two rigs' joint names.
    chain_pairs : (C, 2) int64 ndarray
        Matched chains ``(source chain, target chain)`` (chains: :attr:`source_chains`,
        :attr:`target_chains`).
    reversed : (C,) bool ndarray
        The target chain runs the other way along its counterpart (a trunk rooted at the
        other end).
    chain_costs : (C,) float64 ndarray
        Each pair's mean sample distance divided by the chains' mean length (refused above
        :data:`MATCH_TOLERANCE`).
    source_chains, target_chains : tuple of tuple of int
        Each rig's chains (joint indices from the root outwards).
    source_limb, target_limb : (C_s,), (C_t,) bool ndarray
        Whether each chain is a limb (ends in a joint without children) or trunk.
    pairs : (K, 2) int64 ndarray
        ``(source joint, target joint)``: the source joint covering the middle of every target
        joint on a matched chain.
    rotation : (3, 3) float64 ndarray
        Proper rotation carrying target world directions onto source world directions (the
        target's rest, the source in ``source_base``).
    point_map : (3, 4) float64 ndarray
        ``[A | b]``: the similarity ``x_s = A x_t + b`` that carries target rest points onto
        the source's in ``source_base`` (the aligned canonical frames).
    scale : float
        Target size over source size (square roots of the rest areas).
    score : float
        In [0, 1]: 1 when every chain of both rigs is matched with no distance, lower with
        unmatched chains (weighted by length) and distances.
    source_posture : int
        The source pose (index into ``source_poses`` of :func:`match_skeletons`) whose
        posture the chains were paired in, -1 for the rest pose; ``score`` and
        ``chain_costs`` are that posture's.
    source_base : Pose or None
        That pose (None: the rest). The target's rest stands like it, so
        :func:`transfer_pose` carries each source pose relative to it, and ``rotation`` and
        ``point_map`` go to the source in it.
    """

    source_names: tuple[str, ...]
    target_names: tuple[str, ...]
    chain_pairs: np.ndarray
    reversed: np.ndarray
    chain_costs: np.ndarray
    source_chains: tuple[tuple[int, ...], ...]
    target_chains: tuple[tuple[int, ...], ...]
    source_limb: np.ndarray
    target_limb: np.ndarray
    pairs: np.ndarray
    rotation: np.ndarray
    point_map: np.ndarray
    scale: float
    score: float
    source_posture: int = -1
    source_base: Pose | None = None

    @property
    def unmatched_source(self) -> tuple[str, ...]:
        """Source joints neither on a matched chain nor paired with a target trunk joint."""
        used = set(self.pairs[:, 0].tolist())
        for c in self.chain_pairs[:, 0]:
            used.update(self.source_chains[int(c)])
        return tuple(n for j, n in enumerate(self.source_names) if j not in used)

    @property
    def unmatched_target(self) -> tuple[str, ...]:
        """Target joints with no counterpart (they keep their rest rotation)."""
        used = set(self.pairs[:, 1].tolist())
        return tuple(n for j, n in enumerate(self.target_names) if j not in used)

    @property
    def unmatched_limbs(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """Source and target limbs (joint names joined by ``-``) left without a counterpart."""
        out = []
        for col, chains, limb, names in (
            (0, self.source_chains, self.source_limb, self.source_names),
            (1, self.target_chains, self.target_limb, self.target_names),
        ):
            used = set(self.chain_pairs[:, col].tolist())
            out.append(
                tuple(
                    "-".join(names[j] for j in ch)
                    for c, ch in enumerate(chains)
                    if limb[c] and c not in used
                )
            )
        return out[0], out[1]

    def target_of(self, source_joint: int) -> np.ndarray:
        """Target joints whose counterpart is ``source_joint`` (int64 array)."""
        return self.pairs[self.pairs[:, 0] == int(source_joint), 1]


def _samples(ch: _Chains, frame: _Frame) -> np.ndarray:
    f = np.linspace(0.0, 1.0, N_SAMPLES)
    return np.stack([frame.to_canonical(_along(c, f)) for c in ch.chord])  # (C, S, 3)


def _assign(
    s_smp: np.ndarray,
    t_smp: np.ndarray,
    s_limb: np.ndarray,
    t_limb: np.ndarray,
    s_len: np.ndarray,
    t_len: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Optimal chain pairs under the current alignment: (pairs (C, 2), reversed, costs, total)."""
    fwd = np.linalg.norm(s_smp[:, None] - t_smp[None], axis=3).mean(axis=2)
    back = np.linalg.norm(s_smp[:, None] - t_smp[None, :, ::-1], axis=3).mean(axis=2)
    limbs = s_limb[:, None] & t_limb[None, :]
    # a limb hangs from its attachment: never reversed, and held in another rest posture
    # (arms in a T or an A): compared turned about its attachment onto the other's direction,
    # the turn costing ANGLE_WEIGHT per radian
    # (whichever of the two comparisons is lower)
    scale = 0.5 * (s_len[:, None] + t_len[None, :])
    swung, angle = _swung_distance(s_smp, t_smp)
    turned = swung + ANGLE_WEIGHT * angle * scale
    fwd = np.where(limbs, np.minimum(fwd, turned), fwd)
    back[s_limb[:, None] | t_limb[None, :]] = np.inf
    rev = back < fwd
    dist = np.minimum(fwd, back)
    rel = dist / np.maximum(scale, 1e-12)
    same_kind = s_limb[:, None] == t_limb[None, :]
    # a chain left unmatched costs the tolerance times its length (see ``total``); a pair saves
    # (tolerance - rel) times the pair's mean length over leaving both chains out, a refused
    # pair saves nothing (so the cost of refusing never depends on the partner's length)
    ok = same_kind & (rel <= MATCH_TOLERANCE)
    r, c = linear_sum_assignment(np.where(ok, (rel - MATCH_TOLERANCE) * scale, 0.0))
    keep = same_kind[r, c] & (rel[r, c] <= MATCH_TOLERANCE)
    r, c = r[keep], c[keep]
    matched_len = float((rel[r, c] * scale[r, c]).sum())
    total = (
        matched_len
        + MATCH_TOLERANCE * (float(s_len.sum() + t_len.sum()) - float((2 * scale[r, c]).sum())) / 2
    )
    return np.stack([r, c], axis=1).astype(np.int64), rev[r, c], rel[r, c], total


def _swung_distance(s_smp: np.ndarray, t_smp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Cs, Ct) mean sample distance with each target chain turned about its first sample
    onto the source chain's direction, and the turn's angle (radians)."""
    ds = s_smp[:, -1] - s_smp[:, 0]
    dt = t_smp[:, -1] - t_smp[:, 0]
    v = ds / np.maximum(np.linalg.norm(ds, axis=1, keepdims=True), 1e-300)
    u = dt / np.maximum(np.linalg.norm(dt, axis=1, keepdims=True), 1e-300)
    cos = np.clip(v @ u.T, -1.0, 1.0)  # (Cs, Ct)
    k = np.cross(u[None, :, :], v[:, None, :])  # (Cs, Ct, 3)
    sin = np.linalg.norm(k, axis=2)
    k = k / np.maximum(sin, 1e-300)[..., None]
    x = (t_smp - t_smp[:, :1])[None]  # (1, Ct, S, 3)
    kk = k[:, :, None, :]
    c, sn = cos[..., None, None], sin[..., None, None]
    rx = x * c + np.cross(kk, x) * sn + kk * np.sum(kk * x, axis=3, keepdims=True) * (1 - c)
    moved = t_smp[None, :, :1] + rx
    dist = np.linalg.norm(s_smp[:, None] - moved, axis=3).mean(axis=2)
    return dist, np.arccos(cos)


def _kabsch_rigid(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    xm, ym = x.mean(axis=0), y.mean(axis=0)
    r = _quat.kabsch(x - xm, y - ym, np.ones(x.shape[0]))
    return r, ym - r @ xm


def _posed(rig: Rig, pose: Pose) -> Rig:
    """``rig`` with ``pose`` as its rest: the skinned mesh, the joints and bone ends moved by
    their bones (the same joint tree and weights)."""
    rw, tr = rig.skinning_transforms(pose)
    return Rig(
        rest_vertices=_readonly(rig.deform(pose)),
        faces=rig.faces,
        joint_positions=_readonly(np.einsum("jab,jb->ja", rw, rig.joint_positions) + tr),
        parents=rig.parents,
        joint_names=rig.joint_names,
        bone_tails=_readonly(np.einsum("jab,jb->ja", rw, rig.bone_tails) + tr),
        weights=rig.weights,
        method=rig.method,
        info=dict(rig.info),
        analysis=None,
    )


def _aligned_assignment(
    s_smp: np.ndarray,
    t_smp0: np.ndarray,
    s_ch: _Chains,
    t_ch: _Chains,
    s_len: np.ndarray,
    t_len: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, tuple]:
    """The best of the 24 proper axis permutations, refined (module docstring, step 3):
    (rotation, shift, assignment) with the target's canonical samples moved by
    ``x @ rotation.T + shift``."""
    best: tuple | None = None
    for m in _proper_permutations():
        res = _assign(s_smp, t_smp0 @ m.T, s_ch.limb, t_ch.limb, s_len, t_len)
        if best is None or res[3] < best[2][3] - 1e-12:
            best = (m, np.zeros(3), res)
    assert best is not None
    rot, shift, res = best
    for _ in range(REFINE_ROUNDS):
        pairs, rev = res[0], res[1]
        if pairs.shape[0] == 0:
            break
        new_rot, new_shift = _fit_pairs(s_smp, t_smp0, pairs, rev)
        new = _assign(s_smp, t_smp0 @ new_rot.T + new_shift, s_ch.limb, t_ch.limb, s_len, t_len)
        rot, shift = new_rot, new_shift  # the fit of the pairs kept
        if new[3] > res[3] + 1e-12:
            break
        res = new
    return rot, shift, _leftovers(s_smp, t_smp0 @ rot.T + shift, s_ch, t_ch, s_len, t_len, res)


def _leftovers(
    s_smp: np.ndarray,
    t_smp: np.ndarray,
    s_ch: _Chains,
    t_ch: _Chains,
    s_len: np.ndarray,
    t_len: np.ndarray,
    res: tuple,
) -> tuple:
    """``res`` (an assignment under the rigid alignment) with chains it left unmatched paired
    among themselves under an affine map of the bodies fitted to its pairs
    (:func:`_affine_pairs`): a camel, taller than a horse, carries its rump and the tail
    hanging from it higher than the rigid fit of the legs and neck puts the horse's. The
    pairs already made stay as they are; a new pair must pass the same tolerance."""
    pairs, rev, costs, total = res
    free_s = np.setdiff1d(np.arange(s_smp.shape[0]), pairs[:, 0])
    free_t = np.setdiff1d(np.arange(t_smp.shape[0]), pairs[:, 1])
    if pairs.shape[0] == 0 or free_s.size == 0 or free_t.size == 0:
        return res
    lin, off = _affine_pairs(s_smp, t_smp, pairs, rev, t_ch)
    more = _assign(
        s_smp[free_s],
        t_smp[free_t] @ lin.T + off,
        s_ch.limb[free_s],
        t_ch.limb[free_t],
        s_len[free_s],
        t_len[free_t],
    )
    if more[0].shape[0] == 0:
        return res
    add = np.stack([free_s[more[0][:, 0]], free_t[more[0][:, 1]]], axis=1)
    scale = 0.5 * (s_len[add[:, 0]] + t_len[add[:, 1]])
    gain = float(((MATCH_TOLERANCE - more[2]) * scale).sum())  # what the new pairs save
    return (
        np.concatenate([pairs, add]),
        np.concatenate([rev, more[1]]),
        np.concatenate([costs, more[2]]),
        total - gain,
    )


def _affine_pairs(
    s_smp: np.ndarray, t_smp: np.ndarray, pairs: np.ndarray, rev: np.ndarray, t_ch: _Chains
) -> tuple[np.ndarray, np.ndarray]:
    """Affine least-squares map ``x_s = A x_t + c`` of the matched chains' target samples onto
    the source's (a trunk's every sample, a limb's first: where it joins the body), ridge-
    regularized towards the identity (:data:`WARP_RIDGE`); the identity when it would fold."""
    xs, xt = [], []
    for (cs, ct), r in zip(pairs, rev, strict=True):
        a, b = s_smp[int(cs)], t_smp[int(ct)][::-1] if r else t_smp[int(ct)]
        if t_ch.limb[int(ct)]:
            a, b = a[:1], b[:1]
        xs.append(a)
        xt.append(b)
    fit = _ridge_affine(np.concatenate(xt), np.concatenate(xs), np.eye(3))
    return (np.eye(3), np.zeros(3)) if fit is None else fit


def _ridge_affine(
    x_from: np.ndarray, x_to: np.ndarray, prior: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """Least-squares affine map ``x_to = A x_from + c`` with ``A`` ridge-regularized towards
    ``prior`` (:data:`WARP_RIDGE` times the points' spread); None when the points are too few
    to say anything of proportions (under 4, or all at one place) or the map would fold."""
    mf, mt = x_from.mean(axis=0), x_to.mean(axis=0)
    df, dt = x_from - mf, x_to - mt
    mu = WARP_RIDGE * float(np.einsum("na,na->", df, df))
    if x_from.shape[0] < 4 or mu <= 1e-12:
        return None
    lin = np.linalg.solve(df.T @ df + mu * np.eye(3), df.T @ dt + mu * prior.T).T
    if np.linalg.det(lin) <= 0:  # a fold is no map of a body
        return None
    return lin, mt - lin @ mf


def _fit_pairs(
    s_smp: np.ndarray, t_smp0: np.ndarray, pairs: np.ndarray, rev: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Rigid least-squares fit of the matched chains' target samples onto the source's."""
    tgt = np.concatenate(
        [t_smp0[c][::-1] if r else t_smp0[c] for (_, c), r in zip(pairs, rev, strict=True)]
    )
    src = np.concatenate([s_smp[s] for s, _ in pairs])
    return _kabsch_rigid(tgt, src)


def match_skeletons(
    source_rig: Rig, target_rig: Rig, *, source_poses: Sequence[Pose] | None = None
) -> SkeletonMatch:
    """Corresponding limbs and joints of two rigs of similar characters (no markers).

    Parameters
    ----------
    source_rig, target_rig : Rig
        Any rigs (from poses, :func:`~spectralpose.rig.build_rig`, or one mesh,
        :func:`~spectralpose.rig.build_rig_from_mesh`); rest poses in any orientation, any
        units.
    source_poses : sequence of Pose, optional
        Poses of ``source_rig`` (e.g. its fitted training poses). The chains are paired in
        whichever of the source's postures (its rest or one of these) matches the target's
        rest best (highest ``score``): a source rigged in a gallop is compared standing
        when one of its poses stands like the target. That posture is the match's
        ``source_base``: ``rotation`` and ``point_map`` go to the source in it, and
        :func:`transfer_pose` carries poses relative to it.

    Returns
    -------
    SkeletonMatch
        Chains paired as described in the module docstring; chains with no counterpart are
        listed, not guessed (:attr:`SkeletonMatch.unmatched_source`, ``unmatched_target``).

    Raises
    ------
    SkeletonMatchError
        Fewer than half of either rig's limbs found a counterpart (skeletons too different:
        a hand and a horse); the message names the unmatched limbs.
    RigError
        Not rigs, or a source pose of another rig.
    """
    for name, rig in (("source_rig", source_rig), ("target_rig", target_rig)):
        if not isinstance(rig, Rig):
            raise RigError(f"{name}: expected a Rig (got {type(rig).__name__})")
    postures = _check_poses(source_poses, source_rig)
    s_ch, t_ch = _chains(source_rig), _chains(target_rig)
    s_fr, t_fr = _frame(source_rig), _frame(target_rig)
    s_smp, t_smp0 = _samples(s_ch, s_fr), _samples(t_ch, t_fr)
    t_len = t_ch.length / t_fr.size
    best: tuple | None = None
    for index, pose in enumerate(postures):
        rig = source_rig if pose is None else _posed(source_rig, pose)
        ch = s_ch if pose is None else _chains_like(rig, s_ch)
        fr = s_fr if pose is None else _frame(rig)
        smp = s_smp if pose is None else _samples(ch, fr)
        length = ch.length / fr.size
        found = _aligned_assignment(smp, t_smp0, ch, t_ch, length, t_len)
        score = _score(found[2][3], length, t_len)
        if best is None or score > best[0] + 1e-12:
            best = (score, index - 1, found, rig, ch, fr)
    assert best is not None
    # from here on the source is in the posture that won (its rest, or a pose)
    score, posture, (rot, shift, res), based, s_ch, s_fr = best
    pairs, rev, costs, _ = res
    s_limbs = np.flatnonzero(s_ch.limb)
    t_limbs = np.flatnonzero(t_ch.limb)
    lost_s = [int(c) for c in s_limbs if c not in set(pairs[:, 0].tolist())]
    lost_t = [int(c) for c in t_limbs if c not in set(pairs[:, 1].tolist())]
    if 2 * len(lost_s) > len(s_limbs) or 2 * len(lost_t) > len(t_limbs):

        def names(rig: Rig, ch: _Chains, lost: list) -> str:
            return (
                "; ".join("-".join(rig.joint_names[j] for j in ch.chains[c]) for c in lost)
                or "none"
            )

        raise SkeletonMatchError(
            f"source_rig, target_rig: the skeletons are too different to match: "
            f"{len(s_limbs) - len(lost_s)} of {len(s_limbs)} source limbs and "
            f"{len(t_limbs) - len(lost_t)} of {len(t_limbs)} target limbs found a counterpart "
            f"within {MATCH_TOLERANCE} of their length (unmatched source limbs: "
            f"{names(source_rig, s_ch, lost_s)}; unmatched target limbs: "
            f"{names(target_rig, t_ch, lost_t)}); transfer between characters of one kind "
            "(quadruped to quadruped, human to human)",
            unmatched_source=tuple(lost_s),
            unmatched_target=tuple(lost_t),
        )
    # world rotation target -> source: d_s = F_s^T rot F_t d_t
    q = s_fr.axes.T @ rot @ t_fr.axes
    joint_pairs = []
    for (cs, ct), r in zip(pairs, rev, strict=True):
        tf = t_ch.bounds[ct]
        for k, tj in enumerate(t_ch.chains[ct]):
            mid = 0.5 * (tf[k + 1] + tf[k + 2])
            seg = _segment_at(s_ch.bounds[cs], 1 - mid if r else mid)
            joint_pairs.append((int(s_ch.seg_joint[cs][seg]), tj))
    # trunk joints: each to the source bone nearest its middle in the aligned frames (the
    # trunk's bones are split differently by different skeletons; transfer_pose moves them
    # with the source's material at the mapped place, this pair is what a report shows)
    on_chain = {tj for _, tj in joint_pairs}
    s_on_limb = {j for c, ch in enumerate(s_ch.chains) if s_ch.limb[c] for j in ch}
    t_on_limb = {j for c, ch in enumerate(t_ch.chains) if t_ch.limb[c] for j in ch}
    s_trunk = [j for j in range(based.n_joints) if j not in s_on_limb]
    # target world point -> source world point (rest poses)
    a_map = (s_fr.size / t_fr.size) * (s_fr.axes.T @ rot @ t_fr.axes)
    b_map = s_fr.centre + s_fr.size * (s_fr.axes.T @ shift) - a_map @ t_fr.centre
    if s_trunk:
        s_heads = based.joint_positions[s_trunk]
        s_tails = based.bone_tails[s_trunk]
        t_mid = (0.5 * (target_rig.joint_positions + target_rig.bone_tails)) @ a_map.T + b_map
        for tj in range(target_rig.n_joints):
            if tj in on_chain or tj in t_on_limb:
                continue
            d = _point_segment(t_mid[tj], s_heads, s_tails)
            joint_pairs.append((s_trunk[int(np.argmin(d))], tj))
    return SkeletonMatch(
        source_names=source_rig.joint_names,
        target_names=target_rig.joint_names,
        chain_pairs=_readonly(pairs),
        reversed=_readonly(rev.astype(bool)),
        chain_costs=_readonly(costs),
        source_chains=s_ch.chains,
        target_chains=t_ch.chains,
        source_limb=_readonly(s_ch.limb),
        target_limb=_readonly(t_ch.limb),
        pairs=_readonly(np.array(joint_pairs, dtype=np.int64).reshape(-1, 2)),
        rotation=_readonly(q),
        point_map=_readonly(np.concatenate([a_map, b_map[:, None]], axis=1)),
        scale=t_fr.size / s_fr.size,
        score=score,
        source_posture=posture,
        source_base=postures[posture + 1],
    )


def _score(total: float, s_len: np.ndarray, t_len: np.ndarray) -> float:
    """A match's score from its assignment total (:class:`SkeletonMatch`)."""
    total_len = float(s_len.sum() + t_len.sum())
    return float(np.clip(1 - total / (MATCH_TOLERANCE * total_len / 2), 0, 1))


def _check_poses(poses: object, rig: Rig) -> list[Pose | None]:
    """[None (the rest)] + the validated poses of ``rig``."""
    if poses is None:
        return [None]
    if isinstance(poses, Pose) or not isinstance(poses, Sequence):
        raise RigError(
            f"source_poses: expected a sequence of Pose (got {type(poses).__name__}); "
            "pass [pose] for one"
        )
    for i, pose in enumerate(poses):
        if not isinstance(pose, Pose):
            raise RigError(f"source_poses[{i}]: expected a Pose (got {type(pose).__name__})")
        if pose.joint_names != rig.joint_names:
            raise RigError(
                f"source_poses[{i}]: a pose of another rig (joint names differ); pass poses "
                "of source_rig"
            )
    return [None, *poses]


def _point_segment(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from point ``x`` (3,) to segments ``a -> b`` (k, 3)."""
    ab = b - a
    t = np.clip(
        np.einsum("ka,ka->k", x - a, ab) / np.maximum(np.einsum("ka,ka->k", ab, ab), 1e-300), 0, 1
    )
    return np.linalg.norm(a + t[:, None] * ab - x, axis=1)


def _check_match(match: object, source_rig: Rig, target_rig: Rig) -> SkeletonMatch:
    if match is None:
        return match_skeletons(source_rig, target_rig)
    if not isinstance(match, SkeletonMatch):
        raise RigError(f"match: expected a SkeletonMatch (got {type(match).__name__})")
    if match.source_names != source_rig.joint_names or match.target_names != target_rig.joint_names:
        raise RigError(
            "match: made for other rigs (joint names differ); pass "
            "match_skeletons(source_rig, target_rig) or None"
        )
    return match


# --------------------------------------------------------------------------------------------
# transfer
# --------------------------------------------------------------------------------------------


def _on_bones(rig: Rig, ch: _Chains, c: int, f: np.ndarray) -> np.ndarray:
    """Rest points at chain fractions ``f`` on the chain's bones (inside the limb, where a
    straight chord may leave a bent one): fraction ``f`` in joint ``k``'s span lies on that
    bone's segment, before the first joint on the segment from the chord's start to it."""
    bounds, chain = ch.bounds[c], ch.chains[c]
    out = np.empty((len(f), 3))
    for i, fi in enumerate(np.asarray(f, dtype=np.float64)):
        k = _segment_at(bounds, float(fi))
        lo, hi = bounds[k], bounds[k + 1]
        t = 0.0 if hi <= lo else (fi - lo) / (hi - lo)
        if k == 0:
            a, b = ch.chord[c][0], rig.joint_positions[chain[0]]
        else:
            a, b = rig.joint_positions[chain[k - 1]], rig.bone_tails[chain[k - 1]]
        out[i] = a + t * (b - a)
    return out


def _fingerprint(rig: Rig) -> str:
    """Identifies a rig (its joint tree and rest mesh): a target whose skeleton was carried
    from it (:func:`retarget_rig`) records it in ``info["carried_from"]``."""
    import hashlib

    h = hashlib.sha1()
    h.update("\0".join(rig.joint_names).encode())
    h.update(np.ascontiguousarray(rig.parents, dtype=np.int64).tobytes())
    h.update(np.ascontiguousarray(rig.rest_vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(rig.joint_positions, dtype=np.float64).tobytes())
    return h.hexdigest()


class _Plan:
    """What :func:`transfer_pose` needs per target joint, computed once per pair of rigs.

    Every matched target joint has source rest points: :data:`BONE_SAMPLES` inside its bone
    (their material gives the bone's twist), and the points under its head, its tail and its
    children's heads (their motion gives the bone's direction and carries its children where
    the source's material goes). Each point moves with the mean skin weights of its
    :data:`SKIN_NEIGHBOURS` nearest source vertices (the material around a point of a limb's
    axis moves as the limb does, whatever the rig's pivots); a joint on no matched chain has
    them through the match's aligned frames. With ``carried`` (:func:`_carried`: one rig's
    skeleton was carried from the other) each target joint with a namesake takes its rotation
    instead, conjugated by the carried rig's ``info["carried_rotation"]``."""

    def __init__(
        self, source_rig: Rig, target_rig: Rig, match: SkeletonMatch, carried: str | None = None
    ) -> None:
        from scipy.spatial import cKDTree

        # the match's chains (the source may be in its base posture, see _rebased_on)
        s_ch = _chain_geometry(source_rig, match.source_chains, match.source_limb)
        t_ch = _chain_geometry(target_rig, match.target_chains, match.target_limb)
        nt = target_rig.n_joints
        u = np.linspace(BONE_MARGIN, 1.0 - BONE_MARGIN, BONE_SAMPLES)
        ends = np.linspace(0.0, 1.0, 2)
        inner = np.zeros((nt, BONE_SAMPLES, 3))
        head_tail = np.zeros((nt, 2, 3))
        self.matched = np.zeros(nt, dtype=bool)
        #: target joint -> its source namesake, on a rig carried from the source
        self.namesake: dict[int, int] = {}
        for (cs, ct), r in zip(match.chain_pairs, match.reversed, strict=True):
            tf = t_ch.bounds[ct]
            for k, tj in enumerate(t_ch.chains[ct]):
                a, b = tf[k + 1], tf[k + 2]
                if r:
                    a, b = 1 - a, 1 - b
                inner[tj] = _on_bones(source_rig, s_ch, int(cs), a + u * (b - a))
                head_tail[tj] = _on_bones(source_rig, s_ch, int(cs), a + ends * (b - a))
                self.matched[tj] = True
        by_name = {n: i for i, n in enumerate(source_rig.joint_names)} if carried else {}
        for tj, n in enumerate(target_rig.joint_names):
            if n in by_name:  # the same joint tree: each bone takes its namesake's rotation
                self.namesake[tj] = by_name[n]
        pm = np.asarray(match.point_map)
        for tj in range(nt):
            if not self.matched[tj]:
                # trunk, or a limb the other rig lacks: through the aligned frames
                h, t = target_rig.joint_positions[tj], target_rig.bone_tails[tj]
                inner[tj] = (h + u[:, None] * (t - h)) @ pm[:, :3].T + pm[:, 3]
                head_tail[tj] = np.stack([h, t]) @ pm[:, :3].T + pm[:, 3]
                self.matched[tj] = True
        # direction vectors of each bone: tail, and every matched child's head, from its head
        self.vectors: list[tuple[int, list[int]]] = []  # per joint: (-1 = tail, children)
        parents = np.asarray(target_rig.parents)
        for tj in range(nt):
            kids = [int(c) for c in np.flatnonzero(parents == tj) if self.matched[c]]
            self.vectors.append((tj, kids))
        pts = np.concatenate([inner, head_tail], axis=1)  # (Jt, S + 2, 3)
        self.points = pts
        tree = cKDTree(source_rig.rest_vertices)
        k = min(SKIN_NEIGHBOURS, source_rig.n_vertices)
        _, idx = tree.query(pts.reshape(-1, 3), k=k)
        idx = np.asarray(idx).reshape(-1, k)
        avg = sps.csr_matrix(
            (np.full(idx.size, 1.0 / k), (np.repeat(np.arange(idx.shape[0]), k), idx.ravel())),
            shape=(idx.shape[0], source_rig.n_vertices),
        )
        self.weights = (avg @ source_rig.weights).toarray().reshape(nt, pts.shape[1], -1)
        # world rotation target -> source; between a carried rig and its source, the one
        # recorded when it was carried (the same both ways)
        holder = {"there": target_rig, "back": source_rig}.get(carried or "")
        recorded = None if holder is None else holder.info.get("carried_rotation")
        q = np.asarray(match.rotation if recorded is None else recorded, dtype=np.float64)
        self.q: np.ndarray = q.T if recorded is not None and carried == "there" else q
        self.scale = float(match.scale)
        self.target_parents = parents


def transfer_pose(
    source_rig: Rig, pose_s: Pose, target_rig: Rig, match: SkeletonMatch | None = None
) -> Pose:
    """``pose_s`` of ``source_rig`` carried onto ``target_rig``.

    Parameters
    ----------
    source_rig : Rig
    pose_s : Pose
        A pose of ``source_rig`` (e.g. :meth:`Rig.fit_pose`).
    target_rig : Rig
        The other character (for one with no knees or elbows, :func:`retarget_rig` first).
    match : SkeletonMatch, optional
        Default: :func:`match_skeletons` of the two rigs (pass it to transfer many poses).

    Returns
    -------
    Pose
        A pose of ``target_rig``: every matched bone turned, relative to its rest, as the
        source bone at the same place of the matched chain (module docstring); unmatched joints
        keep their rest rotation relative to their parent; the root's translation is the
        source's at the corresponding point, scaled by the size ratio.
    """
    m = _check_match(match, source_rig, target_rig)
    source_rig.check_pose(pose_s)
    return _planned(source_rig, [pose_s], target_rig, m)[0]


def _is_carried(source_rig: Rig, target_rig: Rig) -> bool:
    """Whether ``target_rig``'s skeleton was carried from ``source_rig`` (:func:`retarget_rig`)."""
    return target_rig.info.get("carried_from") == _fingerprint(source_rig)


def _carried(source_rig: Rig, target_rig: Rig, m: SkeletonMatch) -> str | None:
    """How the two rigs share a joint tree: ``"there"`` (the target was carried from the
    source), ``"back"`` (the source from the target, and the match pairs the source at its
    rest), or None. Namesakes then copy their world rotations (:class:`_Plan`)."""
    if _is_carried(source_rig, target_rig):
        return "there"
    if _is_carried(target_rig, source_rig) and m.source_base is None:
        return "back"
    return None


def _planned(
    source_rig: Rig, poses: Sequence[Pose], target_rig: Rig, m: SkeletonMatch
) -> list[Pose]:
    """:func:`transfer_pose` of each of ``poses``, the plan made once."""
    way = _carried(source_rig, target_rig, m)
    if way == "there":  # the target's rest stands for the posture it was carried from
        based, rel = _rebased_on(source_rig, poses, target_rig.info.get("carried_base"))
    else:
        based, rel = _rebased_on(source_rig, poses, m.source_base)
    out = _transfer_many(based, rel, target_rig, _Plan(based, target_rig, m, way))
    base = source_rig.info.get("carried_base") if way == "back" else None
    if base is None:
        return out
    # back onto the rig the source was carried from: its poses are relative to that posture
    return [absolute_pose(target_rig, base, p) for p in out]


def _rebased_on(
    source_rig: Rig, poses: Sequence[Pose], base: Pose | None
) -> tuple[Rig, list[Pose]]:
    """The source rig re-rested in ``base`` and ``poses`` relative to it (the rig and the
    poses as they are when the match was made in that posture)."""
    if base is None:
        return source_rig, list(poses)
    return _posed(source_rig, base), [relative_pose(source_rig, base, p) for p in poses]


def relative_pose(rig: Rig, base: Pose, pose: Pose) -> Pose:
    """``pose`` of ``rig`` as a pose of the rig re-rested in ``base`` (every bone's world
    motion from ``base`` to ``pose``): rigid bones land where ``pose`` puts them."""
    wb, pb = rig.world_transforms(base)
    wk, pk = rig.world_transforms(pose)
    world = np.einsum("jab,jcb->jac", wk, wb)  # W_k W_b^T
    local = world.copy()
    par = np.asarray(rig.parents)
    child = par >= 0
    local[child] = np.einsum("jba,jbc->jac", world[par[child]], world[child])
    root = int(np.flatnonzero(~child)[0])
    return Pose(_quat.from_matrix(local), pk[root] - pb[root], rig.joint_names)


def absolute_pose(rig: Rig, base: Pose, rel: Pose) -> Pose:
    """The inverse of :func:`relative_pose`: ``rel``, a pose of ``rig`` re-rested in ``base``,
    as a pose of ``rig`` (every bone's world motion ``rel``'s after ``base``'s)."""
    wb, _ = rig.world_transforms(base)
    wr, _ = rig.world_transforms(rel)  # world rotations compose the same on either rest
    world = np.einsum("jab,jbc->jac", wr, wb)
    local = world.copy()
    par = np.asarray(rig.parents)
    child = par >= 0
    local[child] = np.einsum("jba,jbc->jac", world[par[child]], world[child])
    return Pose(
        _quat.from_matrix(local),
        np.asarray(base.translation) + np.asarray(rel.translation),
        rig.joint_names,
    )


def _transfer_many(
    source_rig: Rig, poses: Sequence[Pose], target_rig: Rig, plan: _Plan
) -> list[Pose]:
    out = []
    q = plan.q
    nt = target_rig.n_joints
    on = np.flatnonzero(plan.matched)
    slot = np.full(nt, -1)
    slot[on] = np.arange(on.size)
    wts = plan.weights[on]  # (K, S + 2, Js)
    pts = plan.points[on]  # (K, S + 2, 3)
    s = BONE_SAMPLES
    for pose in poses:
        rw, tr = source_rig.skinning_transforms(pose)  # (Js, 3, 3), (Js, 3)
        lin = np.einsum("kpj,jab->kpab", wts, rw)
        moved = np.einsum("kpab,kpb->kpa", lin, pts) + np.einsum("kpj,ja->kpa", wts, tr)
        # the material's rotation inside each bone (polar part of the blended linear parts)
        twist = _quat.kabsch_batch(np.swapaxes(lin[:, :s].sum(axis=1), -1, -2))
        world = np.broadcast_to(np.eye(3), (nt, 3, 3)).copy()
        for i, jt in enumerate(on.tolist()):
            if jt in plan.namesake:  # a carried rig: the namesake's own rotation
                world[jt] = q.T @ rw[plan.namesake[jt]] @ q
                continue
            head0, head1 = pts[i, s], moved[i, s]
            rest_v = [pts[i, s + 1] - head0]
            posed_v = [moved[i, s + 1] - head1]
            for c in plan.vectors[jt][1]:
                ic = slot[c]
                rest_v.append(pts[ic, s] - head0)
                posed_v.append(moved[ic, s] - head1)
            rv, pv = np.array(rest_v), np.array(posed_v)
            nr = np.linalg.norm(rv, axis=1, keepdims=True)
            ok = nr[:, 0] > 1e-9 * source_rig.diagonal
            h = np.einsum("va,vb->ab", rv[ok] / nr[ok], pv[ok] / nr[ok]) if ok.any() else 0.0
            # ... Kabsch of the unit vectors, pulled towards the material's rotation
            w = _quat.kabsch_batch(h + TWIST_WEIGHT * twist[i].T)
            world[jt] = q.T @ w @ q
        local = np.empty((nt, 3, 3))
        for jt in range(nt):
            p = int(plan.target_parents[jt])
            if not plan.matched[jt]:
                world[jt] = np.eye(3) if p < 0 else world[p]
                local[jt] = np.eye(3)
            else:
                local[jt] = world[jt] if p < 0 else world[p].T @ world[jt]
        if plan.matched[0]:
            i0 = int(slot[0])
            disp = moved[i0, s] - pts[i0, s]  # the source material under the target root
            if 0 in plan.namesake:  # where the namesake bone carries that point
                sj, x0 = plan.namesake[0], pts[i0, s]
                disp = rw[sj] @ x0 + tr[sj] - x0
        else:
            disp = np.asarray(pose.translation)
        trans = plan.scale * (q.T @ disp)
        out.append(Pose(_quat.from_matrix(local), trans, target_rig.joint_names))
    return out


def transfer_animation(
    source_rig: Rig, anim_s: Animation, target_rig: Rig, match: SkeletonMatch | None = None
) -> Animation:
    """Every frame of ``anim_s`` carried onto ``target_rig`` (:func:`transfer_pose`).

    Returns
    -------
    Animation
        Same times and frame rate, the target's joints, quaternion signs continuous.
    """
    if not isinstance(anim_s, Animation):
        raise RigError(f"anim_s: expected an Animation (got {type(anim_s).__name__})")
    if anim_s.joint_names != source_rig.joint_names:
        raise RigError(
            "anim_s: an animation of another rig (joint names differ); pass one of source_rig"
        )
    m = _check_match(match, source_rig, target_rig)
    poses = _planned(source_rig, [anim_s.pose(f) for f in range(anim_s.n_frames)], target_rig, m)
    rot = np.stack([p.rotations for p in poses])
    for f in range(1, rot.shape[0]):
        flip = np.sum(rot[f] * rot[f - 1], axis=1) < 0
        rot[f, flip] *= -1
    return Animation(
        _readonly(anim_s.times),
        _readonly(rot),
        _readonly(np.stack([p.translation for p in poses])),
        target_rig.joint_names,
        anim_s.fps,
    )


# --------------------------------------------------------------------------------------------
# joints the target lacks
# --------------------------------------------------------------------------------------------


def retarget_rig(
    source_rig: Rig,
    target_rig: Rig,
    *,
    max_influences: int = 4,
    source_poses: Sequence[Pose] | None = None,
) -> Rig:
    """``target_rig`` jointed like the source: the source's whole joint tree carried into the
    target's mesh (module docstring, step 4), bone-heat weights recomputed. A target rigged
    from one mesh has no knees or elbows, one bone for a back the source bends at several
    joints, and its limbs start at the skeleton's branch points, not at the hips.

    Both rigs' limbs are first located on skeletons built the same way: the source's rest
    mesh is rigged like the target (:func:`~spectralpose.rig.build_rig_from_mesh`), so a limb
    runs from a branch point to its end on both. Every joint is carried by an affine map of
    the bodies (:func:`_affine_warp`), and a matched limb's pivots are then moved along its
    chord in proportion, its end onto the target limb's end. Source limbs with no
    counterpart are left out, with their subtrees.

    Parameters
    ----------
    source_rig, target_rig : Rig
    max_influences : int, default 4
    source_poses : sequence of Pose, optional
        Poses of ``source_rig``: when one of them matches the target's rest better than the
        source's rest does (:func:`match_skeletons`), the limbs are paired in it.

    Returns
    -------
    Rig
        A new rig (``method`` "heat", ``info["retargeted_limbs"]`` the limbs carried,
        ``info["carried_from"]`` the source's fingerprint, ``info["carried_base"]`` the
        source pose its rest stands for or None, ``info["carried_rotation"]`` the bodies'
        relative orientation) with the source's joint names: :func:`transfer_pose` gives each
        of its bones its namesake's rotation, and each of the source's bones its namesake's
        rotation on the way back. Match it with :func:`match_skeletons` to transfer.

    Raises
    ------
    SkeletonMatchError
        The skeletons are too different (:func:`match_skeletons`).
    """
    from ..mesh import Mesh
    from .build import build_rig_from_mesh

    for name, rig in (("source_rig", source_rig), ("target_rig", target_rig)):
        if not isinstance(rig, Rig):
            raise RigError(f"{name}: expected a Rig (got {type(rig).__name__})")
    target_rig = _rerooted(target_rig)
    key = _fingerprint(source_rig)  # before the source is re-rested in a pose
    base: Pose | None = None
    if source_poses is not None:
        direct = match_skeletons(source_rig, target_rig, source_poses=source_poses)
        if direct.source_posture >= 0:
            # a pose of the source stands like the target: its limbs and pivots are carried
            # from that posture (a knee bent in the source's rest would bow a straight leg)
            base = source_poses[direct.source_posture]
            source_rig = _posed(source_rig, base)
    s0 = build_rig_from_mesh(
        Mesh.from_arrays(source_rig.rest_vertices, source_rig.faces, name="source rest"),
        max_influences=max_influences,
    )
    m_ss = match_skeletons(source_rig, s0)
    m_st = match_skeletons(s0, target_rig)
    s_ch, z_ch, t_ch = _chains(source_rig), _chains(s0), _chains(target_rig)
    to_z = {
        int(a): (int(b), bool(r)) for (a, b), r in zip(m_ss.chain_pairs, m_ss.reversed, strict=True)
    }
    to_t = {
        int(a): (int(b), bool(r)) for (a, b), r in zip(m_st.chain_pairs, m_st.reversed, strict=True)
    }
    carried_limbs: dict[int, tuple[np.ndarray, int]] = {}  # source limb -> (pivots, target)
    warp = _affine_warp(m_st, z_ch, t_ch)
    lin, shift = warp
    for cs in np.flatnonzero(s_ch.limb):
        if int(cs) not in to_z:
            continue
        cz, _ = to_z[int(cs)]
        if cz not in to_t or not t_ch.limb[to_t[cz][0]]:
            continue
        ct, _ = to_t[cz]
        chain_t = t_ch.chains[ct]
        if 0 in chain_t or any(
            target_rig.parents[chain_t[k]] != chain_t[k - 1] for k in range(1, len(chain_t))
        ):
            continue  # the limb holds the root, or runs against the joint tree: keep it
        za, zb = z_ch.chord[cz]
        ta, tb = t_ch.chord[ct]
        zlen = float(np.linalg.norm(zb - za))
        tlen = float(np.linalg.norm(tb - ta))
        if zlen < 1e-12 or tlen < 1e-12:
            continue
        axis_z = (zb - za) / zlen
        piv = source_rig.joint_positions[list(s_ch.chains[cs])]
        # the limb's root moves with the body (the trunk's warp), its end to the target limb's
        # end, the pivots between in proportion along the chord; their offsets from the chord
        # go with the warp (a tail curls up from the rump, then hangs down)
        # ... and the last bone's tail likewise (at the limb's end, or where a detail hangs:
        # a hoof below the last pivot)
        ends = np.vstack([piv, source_rig.bone_tails[s_ch.chains[cs][-1]][None]])
        f = (ends - za) @ axis_z / zlen
        mapped = ends @ lin.T + shift + np.outer(f, tb - (zb @ lin.T + shift))
        carried_limbs[int(cs)] = (mapped, int(ct))
    rig = _embedded(source_rig, s_ch, carried_limbs, warp, target_rig, t_ch, max_influences, key)
    rig.info["carried_base"] = base  # the source's posture the target's rest stands for
    # the bodies' relative orientation (the warp's rotation, source -> target): both ways
    # round, namesakes' rotations are conjugated by it, so there and back is the identity
    u, _, vt = np.linalg.svd(lin)
    rig.info["carried_rotation"] = u @ vt
    return rig


def _embedded(
    source_rig: Rig,
    s_ch: _Chains,
    carried_limbs: dict,
    warp: tuple[np.ndarray, np.ndarray],
    target_rig: Rig,
    t_ch: _Chains,
    max_influences: int,
    key: str,
) -> Rig:
    """The source's joint tree carried into the target mesh: matched limbs' pivots (and
    their last bone's tail) as :func:`retarget_rig` places them, details hanging from them
    moved with them, the other joints by ``warp`` (:func:`_affine_warp`); source limbs
    without a counterpart are left out with their subtrees (never the root's chain)."""
    nj = source_rig.n_joints
    pos = np.array(source_rig.joint_positions, dtype=np.float64)
    tail = np.array(source_rig.bone_tails, dtype=np.float64)
    lin, shift = warp
    pos = pos @ lin.T + shift
    tail = tail @ lin.T + shift
    on_limb = {j for c, ch in enumerate(s_ch.chains) if s_ch.limb[c] for j in ch}
    limb_of = np.full(nj, -1)
    warped_pos, warped_tail = pos.copy(), tail.copy()
    for cs, (pts, _ct) in carried_limbs.items():
        chain = list(s_ch.chains[cs])
        pos[chain] = pts[:-1]
        tail[chain] = pts[1:]
        limb_of[chain] = cs
    par = np.asarray(source_rig.parents)
    # details hanging from a carried limb (a hoof, a hand's fingers) move with the point of
    # the limb's bone they hang from, not with the body
    moved = np.zeros((nj, 3))
    for j in breadth_first(par)[0]:
        p = int(par[j])
        if p < 0 or limb_of[j] >= 0 or j in on_limb:
            continue
        if limb_of[p] >= 0:
            h0, t0 = warped_pos[p], warped_tail[p]
            ax = t0 - h0
            u = float(np.clip((warped_pos[j] - h0) @ ax / max(float(ax @ ax), 1e-300), 0, 1))
            moved[j] = (1 - u) * (pos[p] - h0) + u * (tail[p] - t0)
        else:
            moved[j] = moved[p]
        pos[j] += moved[j]
        tail[j] += moved[j]
    keep = np.ones(nj, dtype=bool)
    rooted = {j for ch in s_ch.chains if int(par[ch[0]]) < 0 for j in ch}
    for j in range(nj):  # parents first: a dropped limb takes its subtree with it
        lost = j in on_limb and limb_of[j] < 0 and j not in rooted
        if lost or (par[j] >= 0 and not keep[par[j]]):
            keep[j] = False
    trunk = np.flatnonzero(keep & (limb_of < 0))
    kept = np.flatnonzero(keep)
    index = np.full(nj, -1)
    index[kept] = np.arange(kept.size)
    parents = [int(index[par[j]]) if par[j] >= 0 else -1 for j in kept]
    x = target_rig.rest_vertices
    dom = dominant_joint(target_rig.weights)
    t_chain_of = np.full(target_rig.n_joints, -1)
    for c, ch in enumerate(t_ch.chains):
        if t_ch.limb[c]:
            t_chain_of[list(ch)] = c
    v_chain = t_chain_of[dom]
    label = np.full(x.shape[0], -1, dtype=np.int64)
    trunk_new = index[trunk]

    def nearest(sel: np.ndarray, bones: np.ndarray) -> np.ndarray:
        d = np.stack([_points_segment(x[sel], pos[kept[b]], tail[kept[b]]) for b in bones], axis=1)
        return bones[np.argmin(d, axis=1)]

    for cs, (pts, ct) in carried_limbs.items():
        sel = np.flatnonzero(v_chain == ct)
        if sel.size == 0:
            continue
        bones = index[list(s_ch.chains[cs])]
        label[sel] = nearest(sel, bones)
        up = parents[int(bones[0])]
        if up >= 0:  # the body before the limb's first pivot is its parent's
            before = (x[sel] - pts[0]) @ (pts[1] - pts[0]) < 0
            label[sel[before]] = up
    rest = np.flatnonzero(label < 0)
    if rest.size:
        label[rest] = nearest(rest, trunk_new if trunk_new.size else np.arange(kept.size))
    order, rank, new_parents = breadth_first(parents)
    hd, tl = pos[kept][order], tail[kept][order]
    w = heat_weights(x, target_rig.faces, hd, tl, rank[label], max_influences=max_influences)
    info = dict(target_rig.info)
    info["retargeted_limbs"] = len(carried_limbs)
    info["carried_from"] = key
    return Rig(
        rest_vertices=target_rig.rest_vertices,
        faces=target_rig.faces,
        joint_positions=_readonly(hd),
        parents=_readonly(new_parents),
        joint_names=tuple(source_rig.joint_names[kept[k]] for k in order),
        bone_tails=_readonly(tl),
        weights=w,
        method="heat",
        info=info,
        analysis=None,
    )


#: Pull of the source -> target affine map of the skeletons towards the matched frames'
#: similarity, as a fraction of the correspondences' spread: the chords pin the map along the
#: limbs and the trunk; the similarity fills in the directions they leave free. The
#: correspondences are the one-mesh skeletons' branch points, whose places depend on the
#: skeleton's topology (a tail may branch off above the hips or at them), so the pull is
#: strong: measured over three kinds of proportion change (a horse stretched per axis, a horse
#: with longer bones, the procedural figures), 0.5 against the 0.05 before: worst pose 0.26 /
#: 0.27 -> 0.23 / 0.23 of the untransferred error on the longer-boned horses, the others
#: within 0.01 (benchmarks/RESULTS.md, "Pose transfer", session 14). The leftover pairing
#: (:func:`_affine_pairs`) pulls its map towards the rigid alignment by the same fraction.
WARP_RIDGE = 0.5


def _affine_warp(m: SkeletonMatch, z_ch: _Chains, t_ch: _Chains) -> tuple[np.ndarray, np.ndarray]:
    """An affine map ``x_t = B x_s + c`` of the bodies from the source's rest to the target's,
    fitted to the points along the matched trunk chords (:data:`N_SAMPLES` each) and the
    points where the matched limbs start (chains of ``m``, a match of the source's one-mesh
    rig ``z`` to the target; a limb's length says nothing of the body's), ridge-regularized
    towards the inverse of the matched frames' similarity (:data:`WARP_RIDGE`): a body longer
    or taller than the source's is stretched, not only scaled."""
    pm = np.asarray(m.point_map)
    b0 = np.linalg.inv(pm[:, :3])
    f = np.linspace(0.0, 1.0, N_SAMPLES)
    xs, xt = [], []
    for (cz, ct), r in zip(m.chain_pairs, m.reversed, strict=True):
        a = _along(z_ch.chord[int(cz)], f)
        b = _along(t_ch.chord[int(ct)], f)
        if z_ch.limb[int(cz)]:  # a limb tells where it joins the body, not the body's shape
            a, b = a[:1], b[:1]
        xs.append(a)
        xt.append(b[::-1] if r else b)
    c0 = -b0 @ pm[:, 3]
    fit = _ridge_affine(np.concatenate(xs), np.concatenate(xt), b0) if xs else None
    return (b0, c0) if fit is None else fit


def _rerooted(rig: Rig) -> Rig:
    """``rig`` with its root moved off a limb: when every other bone hangs from the root
    bone's head (the root is a leg, say), the longest of them becomes the root and the old
    root hangs from it at the same point (poses are unchanged in meaning: every bone still
    turns about its head). Other rigs are returned as they are."""
    ch = _chains(rig)
    if not (ch.chains[0] == (0,) and ch.limb[0] and rig.n_joints > 1):
        return rig
    kids = np.flatnonzero(rig.parents == 0)
    length = np.linalg.norm(rig.bone_tails[kids] - rig.joint_positions[kids], axis=1)
    # the trunk: the child carrying most of the tree (not another leg), the longest on a tie
    carried = np.array([_subtree_size(rig.parents, int(k)) for k in kids])
    new_root = int(kids[np.lexsort((-length, -carried))[0]])
    par = np.array(rig.parents)
    par[kids] = new_root
    par[new_root] = -1
    par[0] = new_root
    order = [new_root]
    i = 0
    while i < len(order):
        order.extend(int(c) for c in np.flatnonzero(par == order[i]) if c != order[i])
        i += 1
    rank = np.empty(rig.n_joints, dtype=np.int64)
    rank[order] = np.arange(len(order))
    new_parents = np.array([rank[par[k]] if par[k] >= 0 else -1 for k in order], dtype=np.int64)
    w = sps.csr_matrix(rig.weights)[:, order]
    return Rig(
        rest_vertices=rig.rest_vertices,
        faces=rig.faces,
        joint_positions=_readonly(rig.joint_positions[order]),
        parents=_readonly(new_parents),
        joint_names=tuple(rig.joint_names[k] for k in order),
        bone_tails=_readonly(rig.bone_tails[order]),
        weights=sps.csr_matrix(w),
        method=rig.method,
        info=dict(rig.info),
        analysis=rig.analysis,
    )


def _subtree_size(parents: np.ndarray, j: int) -> int:
    """Joints in the subtree of joint ``j`` (itself included)."""
    parents = np.asarray(parents)
    size, front = 1, [j]
    while front:
        kids = np.flatnonzero(np.isin(parents, front))
        size += kids.size
        front = kids.tolist()
    return size


def _points_segment(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances from points ``x`` (n, 3) to the segment ``a -> b``."""
    ab = b - a
    t = np.clip((x - a) @ ab / max(float(ab @ ab), 1e-300), 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * ab - x, axis=1)


def target_rig(
    source_rig: Rig,
    mesh: object,
    *,
    max_influences: int = 4,
    source_poses: Sequence[Pose] | None = None,
) -> Rig:
    """The rig of a target character given as one mesh, jointed like ``source_rig``: the entry
    point of a pose transfer onto a character with a single pose.

    :func:`~spectralpose.rig.build_rig_from_mesh` on the mesh's skeleton, then
    :func:`retarget_rig`. Cycles round open holes of a surface of genus 0 once capped are
    removed by ``build_rig_from_mesh`` (noted in ``info["warnings"]``); those of a handle
    (genus > 0) are cut here by a minimum spanning tree, with a warning.

    Parameters
    ----------
    source_rig : Rig
    mesh : Mesh
        The target in its rest pose. Several components: the skeleton is the largest one's,
        the other components take the weights of their nearest bone.
    max_influences : int, default 4
    source_poses : sequence of Pose, optional
        Poses of ``source_rig`` (its fitted training poses): the limbs are paired in the
        source posture closest to the target's (:func:`retarget_rig`). Pass the same poses
        to :func:`match_skeletons`.

    Raises
    ------
    RigError
        Not a Rig or Mesh.
    SkeletonMatchError
        The characters' skeletons are too different (:func:`match_skeletons`).
    """
    import warnings

    from ..errors import SpectralPoseWarning
    from ..mesh import Mesh
    from ..skeleton import extract_skeleton
    from .build import build_rig_from_mesh

    if not isinstance(source_rig, Rig):
        raise RigError(f"source_rig: expected a Rig (got {type(source_rig).__name__})")
    if not isinstance(mesh, Mesh):
        raise RigError(f"mesh: expected a spectralpose.Mesh (got {type(mesh).__name__})")
    skeleton = extract_skeleton(mesh)
    # loops round open holes of a genus-0 surface: build_rig_from_mesh removes them (noted in
    # the rig's info["warnings"]); handles are cut here, with a warning, to transfer anyway
    if skeleton.n_cycles and capped_genus(skeleton, mesh) > 0:
        warnings.warn(
            f"mesh: its skeleton has {skeleton.n_cycles} cycle(s) (holes or handles of the "
            "surface); cut at their longest edge to make a tree: check the matched limbs in the "
            "report",
            SpectralPoseWarning,
            stacklevel=2,
        )
        skeleton = tree_skeleton(skeleton)  # type: ignore[assignment]
    plain = build_rig_from_mesh(mesh, skeleton=skeleton, max_influences=max_influences)
    return retarget_rig(source_rig, plain, max_influences=max_influences, source_poses=source_poses)
