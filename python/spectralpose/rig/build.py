"""Building a rig: the hierarchy from the skeleton and its joints, then the skin weights."""

from __future__ import annotations

import dataclasses
import logging
import time
from typing import Literal

import numpy as np
from scipy.spatial import cKDTree

from ..errors import RigError
from ..mesh import Mesh
from . import _quat
from .fit import (
    FIT_ITERATIONS,
    Surface,
    _cauchy,
    _fk,
    _Kinematics,
    fit_targets,
    vertex_normals,
)
from .model import Rig, _readonly
from .weights import candidate_joints, heat_weights, one_hot, solve_weights

__all__ = [
    "WEIGHT_ITERATIONS",
    "build_rig",
    "build_rig_from_mesh",
    "capped_genus",
    "tree_skeleton",
]

log = logging.getLogger(__name__)

WeightMethod = Literal["poses", "heat"]

#: Alternations of (fit every pose's joint rotations, solve the weights) for
#: ``weights="poses"``.
WEIGHT_ITERATIONS = 3

#: Gauss-Newton iterations of each refit in the later alternations (each starts from the
#: previous alternation's pose).
REFIT_ITERATIONS = 5


def tree_skeleton(skeleton: object) -> object:
    """``skeleton`` with its cycles cut: the minimum spanning tree by edge length (each cycle
    loses its longest edge: a loop round a hole, or two limbs touching, closes through the
    longest stretch of skeleton). The nodes (and the vertices they carry) are kept;
    ``info["cut_cycles"]`` counts the cuts."""
    import networkx as nx

    from ..skeleton import Skeleton

    if not isinstance(skeleton, Skeleton):
        raise TypeError(f"skeleton: expected a Skeleton (got {type(skeleton).__name__})")
    tree = nx.minimum_spanning_tree(skeleton.graph, weight="length")
    edges = np.array(sorted((min(a, b), max(a, b)) for a, b in tree.edges()), dtype=np.int64)
    edges = edges.reshape(-1, 2)
    deg = np.bincount(edges.ravel(), minlength=skeleton.n_nodes)
    kind = np.where(deg == 1, "end", np.where(deg >= 3, "branch", "regular"))
    info = dict(skeleton.info)
    info["cut_cycles"] = skeleton.n_cycles
    return dataclasses.replace(
        skeleton, edges=edges, node_kind=kind.astype(skeleton.node_kind.dtype), info=info
    )


def capped_genus(skeleton: object, mesh: Mesh) -> int:
    """Genus of the surface the skeleton was built on (its component of ``mesh``) with every
    hole capped by a disk: ``(2 - chi - b) / 2`` for Euler characteristic ``chi`` and ``b``
    boundary loops."""
    from ..mesh import topology_numpy

    field = np.asarray(getattr(skeleton, "field", np.zeros(0)))
    faces = mesh.faces
    if field.shape[0] == mesh.n_vertices:
        faces = faces[np.isfinite(field[faces]).all(axis=1)]
    used, inverse = np.unique(faces, return_inverse=True)
    topo = topology_numpy(mesh.vertices[used], inverse.reshape(-1, 3).astype(np.int64))
    return topo.genus


def _acyclic(skeleton: object, mesh: Mesh, notes: list[str]) -> object:
    """The skeleton as a tree, or a :class:`RigError` for a genuine handle.

    Every cycle of a Reeb graph (so of the skeleton made from it) lifts to a loop of the
    surface that no contour contracts: on a closed surface there are exactly genus such
    cycles (a torus: one). A surface with open holes (scan holes, eye and mouth openings)
    has more loops: one round each hole. When the surface with its holes capped has genus 0
    (:func:`capped_genus`), no loop goes round a handle, so every cycle goes round a hole:
    an artefact of missing surface, which the capped surface's skeleton would not have. Those
    cycles are removed (:func:`_cut_hole_cycles`) and the cut noted in ``notes`` (the rig's
    ``info["warnings"]``) and logged. A capped genus > 0 is a handle (a torus, limbs fused
    where they touch): refused, since no tree of bones can follow it. The rule reads only the
    mesh's topology, not the loop's size, so it has nothing to tune."""
    from ..skeleton import Skeleton

    if not isinstance(skeleton, Skeleton) or not skeleton.n_cycles:
        return skeleton
    genus = capped_genus(skeleton, mesh)
    if genus > 0:
        raise RigError(
            f"skeleton: has {skeleton.n_cycles} cycle(s) and the surface has genus {genus} "
            "(a handle: a torus, or limbs fused where they touch); a rig needs a tree: pass "
            "a genus-0 model (open holes are fine) or a skeleton without cycles"
        )
    note = (
        f"skeleton: {skeleton.n_cycles} cycle(s) round open holes of a genus-0 surface "
        "(a loop round missing surface, not a handle) removed; check the bones near the holes"
    )
    log.info(note)
    notes.append(note)
    return _cut_hole_cycles(skeleton)


def _cut_hole_cycles(skeleton: object) -> object:
    """``skeleton`` with every cycle removed the way capping its hole would: a loop round a
    hole is two strands of one piece of body, so the thinner strand goes.

    The cycle's *attachments* are its nodes where the rest of the skeleton hangs (degree >= 3).
    With two or more, the cycle is strands between attachments (a tube with holes on both
    sides: two parallel strands); the strand carrying the fewest vertices is removed, and its
    vertices join the nearest kept node. With one attachment (a head with eye holes: a loop
    hanging from the neck) the loop is opened next to the attachment, at the longer of its
    two edges there, so that it stays one chain (a head), not two prongs. With none (the whole
    skeleton a ring) it loses its longest edge."""
    import networkx as nx

    from ..skeleton import Skeleton

    assert isinstance(skeleton, Skeleton)
    g = nx.Graph(skeleton.graph)
    nodes = skeleton.nodes
    count = np.bincount(skeleton.node_of_vertex[skeleton.node_of_vertex >= 0], minlength=len(nodes))
    removed: set[int] = set()
    while True:
        cycles = nx.cycle_basis(g)
        if not cycles:
            break
        cyc = min(cycles, key=len)
        n = len(cyc)
        att = [i for i, v in enumerate(cyc) if g.degree(v) >= 3]
        if len(att) >= 2:
            strands = []
            for a, b in zip(att, att[1:] + [att[0] + n], strict=True):
                strands.append([cyc[i % n] for i in range(a, b + 1)])
            weakest = min(strands, key=lambda st: (int(count[st[1:-1]].sum()), len(st)))
            if len(weakest) > 2:
                g.remove_nodes_from(weakest[1:-1])
                removed.update(weakest[1:-1])
            else:
                g.remove_edge(weakest[0], weakest[1])
        elif att:
            i = att[0]
            j, prev, nxt = cyc[i], cyc[i - 1], cyc[(i + 1) % n]
            far = max((prev, nxt), key=lambda v: g.edges[j, v]["length"])
            g.remove_edge(j, far)
        else:
            ring = list(zip(cyc, cyc[1:] + cyc[:1], strict=True))
            g.remove_edge(*max(ring, key=lambda e: g.edges[e]["length"]))
    keep = np.array([i not in removed for i in range(len(nodes))])
    new = np.cumsum(keep) - 1
    kept = np.flatnonzero(keep)
    node_of_vertex = skeleton.node_of_vertex.copy()
    if removed:
        gone = np.flatnonzero(~keep)
        _, nearest = cKDTree(nodes[kept]).query(nodes[gone])
        to = np.full(len(nodes), -1, dtype=np.int64)
        to[kept] = np.arange(kept.size)
        to[gone] = nearest
        inside = node_of_vertex >= 0
        node_of_vertex[inside] = to[node_of_vertex[inside]]
    value = skeleton.node_value
    edges = np.array(
        [(a, b) if value[a] <= value[b] else (b, a) for a, b in g.edges()], dtype=np.int64
    ).reshape(-1, 2)
    edges = new[edges]
    deg = np.bincount(edges.ravel(), minlength=kept.size)
    kind = np.where(deg == 1, "end", np.where(deg >= 3, "branch", "regular"))
    info = dict(skeleton.info)
    info["cut_cycles"] = skeleton.n_cycles
    return dataclasses.replace(
        skeleton,
        nodes=nodes[kept],
        edges=edges,
        node_of_vertex=node_of_vertex,
        node_kind=kind.astype(skeleton.node_kind.dtype),
        node_value=value[kept],
        info=info,
    )


def _hierarchy(skel: object, joints: object) -> dict:
    """Rig joints from skeleton joints: one rig joint per bone (parent joint -> child joint),
    turning about the bone's head. The root is the bone leaving the skeleton's root joint
    that carries most vertices (the trunk); the other bones leaving the root joint hang
    from it."""
    from ..skeleton import Skeleton
    from ..skeleton.joints import Joints

    if not isinstance(skel, Skeleton):
        raise TypeError(f"skeleton: expected a Skeleton (got {type(skel).__name__})")
    if not isinstance(joints, Joints):
        raise TypeError(f"joints: expected Joints (got {type(joints).__name__})")
    if skel.n_cycles:
        raise RigError(
            f"skeleton: has {skel.n_cycles} cycle(s) (a handle or hole of the surface, e.g. a "
            "torus); a rig needs a tree: pass a genus-0 model or a skeleton without cycles"
        )
    bones = joints.bones
    if bones.shape[0] == 0:
        raise RigError(
            "joints: no bone (a single joint); a rig needs at least one bone: pass joints "
            "with a root and at least one other joint"
        )
    vb = joints.bone_of_vertex(skel)
    size = np.bincount(vb[vb >= 0], minlength=bones.shape[0])
    root_joint = int(np.flatnonzero(joints.parent < 0)[0])
    from_root = np.flatnonzero(bones[:, 0] == root_joint)
    root_bone = int(from_root[np.argmax(size[from_root])]) if from_root.size else 0
    bone_ending_at = {int(c): k for k, (_, c) in enumerate(bones)}
    parent_bone = np.full(bones.shape[0], -1, dtype=np.int64)
    for k, (a, _) in enumerate(bones):
        if k == root_bone:
            continue
        parent_bone[k] = bone_ending_at.get(int(a), root_bone)
    # order parents first (breadth first from the root bone)
    order = [root_bone]
    children: dict[int, list[int]] = {}
    for k, pb in enumerate(parent_bone):
        if pb >= 0:
            children.setdefault(int(pb), []).append(k)
    i = 0
    while i < len(order):
        order.extend(children.get(order[i], []))
        i += 1
    if len(order) != bones.shape[0]:
        raise RigError("joints: the bones do not form a tree; detect the joints on this skeleton")
    new = {k: r for r, k in enumerate(order)}
    parents = np.array([new[int(parent_bone[k])] if parent_bone[k] >= 0 else -1 for k in order])
    heads = joints.positions[bones[order, 0]]
    tails = joints.positions[bones[order, 1]]
    kinds = joints.kind[bones[order, 1]]
    names = tuple(
        "root" if r == 0 else f"bone{r:02d}_{'tip' if kinds[r] == 'end' else 'joint'}"
        for r in range(len(order))
    )
    label = np.where(
        vb >= 0, np.array([new.get(int(b), -1) for b in range(bones.shape[0])] + [-1])[vb], -1
    )
    return {
        "parents": parents.astype(np.int64),
        "heads": heads,
        "tails": tails,
        "names": names,
        "label": label,
    }


def _fill_labels(vertices: np.ndarray, label: np.ndarray) -> np.ndarray:
    ok = label >= 0
    if ok.all():
        return label
    if not ok.any():
        raise RigError("skeleton: no vertex belongs to a bone; build the skeleton on this mesh")
    _, j = cKDTree(vertices[ok]).query(vertices[~ok])
    out = label.copy()
    out[~ok] = label[ok][j]
    return out


def _check_influences(max_influences: object) -> int:
    if isinstance(max_influences, bool) or not isinstance(max_influences, (int, np.integer)):
        raise RigError(f"max_influences: expected an int >= 1 (got {max_influences!r})")
    if max_influences < 1:
        raise RigError(f"max_influences: expected an int >= 1 (got {max_influences})")
    return int(max_influences)


def build_rig(
    analysis: object,
    *,
    skeleton: object | None = None,
    joints: object | None = None,
    weights: WeightMethod = "poses",
    max_influences: int = 4,
) -> Rig:
    """A skinned rig of the analysis' reference pose, learnt from its poses.

    Parameters
    ----------
    analysis : PoseAnalysis
        Poses of one model (the rig's rest pose is ``analysis.reference``).
    skeleton : Skeleton, optional
        Default: :func:`~spectralpose.skeleton.extract_skeleton` of the reference (with the
        analysis' spectrum when it has one).
    joints : Joints, optional
        Default: :func:`~spectralpose.joints.detect_joints` of the skeleton with the analysis.
    weights : {"poses", "heat"}
        ``"poses"``: learnt from every pose's matched positions (module
        :mod:`~spectralpose.rig.weights`); ``"heat"``: bone heat on the reference alone.
    max_influences : int, default 4
        Joints per vertex at most.

    Returns
    -------
    Rig
        One joint per bone of ``joints`` (the bone from a joint to its parent joint turns about
        the parent), the root the trunk bone; ``rig.analysis`` is kept for :meth:`Rig.fit_pose`.

    Raises
    ------
    RigError
        The skeleton has a cycle, the joints make no bone, bad options. An analysis with a
        single rigid part is handled: the joints come from the skeleton's bending across the
        poses (:func:`~spectralpose.joints.detect_joints`), the parts only place the root
        (the procedural quadruped's three poses give one part and a correct rig).
    """
    from ..pose.analysis import PoseAnalysis

    if not isinstance(analysis, PoseAnalysis):
        raise RigError(
            f"analysis: expected a PoseAnalysis (got {type(analysis).__name__}); for a single "
            "mesh use build_rig_from_mesh"
        )
    if weights not in ("poses", "heat"):
        raise RigError(f"weights: unknown {weights!r}; use 'poses' or 'heat'")
    k_max = _check_influences(max_influences)
    t0 = time.perf_counter()
    ref = analysis.reference
    if skeleton is None:
        from ..skeleton import extract_skeleton

        spectra = analysis.spectra
        spec = spectra[analysis.parameters.reference] if spectra is not None else None
        skeleton = extract_skeleton(ref, spectrum=spec)
    notes: list[str] = []
    if joints is None:  # given joints belong to the given skeleton: no cut
        from ..skeleton.joints import detect_joints

        skeleton = _acyclic(skeleton, ref, notes)
        joints = detect_joints(skeleton, analysis)  # type: ignore[arg-type]
    t_skel = time.perf_counter() - t0
    hier = _hierarchy(skeleton, joints)
    label = _fill_labels(ref.vertices, hier["label"])
    nj = len(hier["names"])
    info: dict = {"n_poses": len(analysis.meshes), "warnings": notes}
    t1 = time.perf_counter()
    targets = analysis.matched_positions()
    if SPLIT_RATIO > 0:  # both weight methods: the same skeleton
        hier, label = _split_bending_bones(ref.vertices, np.stack(targets), label, hier)
        nj = len(hier["names"])
    if weights == "poses":
        hier["heads"] = _pivots(
            ref.vertices, np.stack(targets), label, hier["heads"], hier["parents"]
        )
        hier["tails"] = _tails(hier["heads"], hier["tails"], hier["parents"])
    kin = _Kinematics.of(ref.vertices, hier["heads"], hier["parents"])
    if weights == "heat":
        w = heat_weights(
            ref.vertices,
            ref.faces,
            hier["heads"],
            hier["tails"],
            label,
            max_influences=k_max,
            parents=hier["parents"],
        )
    else:
        surfaces = [
            Surface.of(m.vertices / np.sqrt(m.area / ref.area), m.faces) for m in analysis.meshes
        ]
        w = _learn_weights(kin, ref.faces, targets, surfaces, label, nj, k_max, info)
    info["seconds"] = {"skeleton_joints": t_skel, "weights": time.perf_counter() - t1}
    # the skeleton bone (its first rig joint) of every rig joint: split bones share one
    info["segment_of_joint"] = hier.get("segment", np.arange(nj)).tolist()
    info["n_split_bones"] = nj - len(set(info["segment_of_joint"]))
    return _make(ref, hier, w, weights, info, analysis)


#: A bone is split at its middle (a new joint there) when two rigid pieces leave less than
#: this fraction of the squared residual one rigid piece leaves over the poses: the poses bend
#: it (a spine) where the skeleton showed no joint. Read as a signal-to-noise ratio: with a
#: bend that displaces the bone's vertices by b (RMS) on top of the correspondence's noise
#: sigma (which both fits leave), parts / whole = sigma^2 / (sigma^2 + b^2), so 0.8 splits
#: where b > sigma / 2. A TUNED constant (swept on the Sumner horse and cat, issue 12): a
#: bend-angle criterion (the joints' DEFAULT_MIN_BEND on the halves' rigid fits) was tried
#: and rejected, the halves of a thin bone give meaningless relative rotations (up to 179
#: degrees on rigid leg pieces); see benchmarks/RESULTS.md, "Rig".
SPLIT_RATIO = 0.8

#: Where along a bone (fraction of the way from its head to its tail) a split may go: the place
#: whose two rigid pieces leave the least residual. Thirds: the coarsest grid that can put a
#: joint off the middle (a leg's leaf bone bends at its distal third, the ankle); the new
#: pivot is then moved to where the poses put it (:func:`_pivots`). A finer grid (eighths from
#: 1/4 to 3/4) changed the Sumner figures by <= 0.01 points of the mean (benchmarks/RESULTS.md,
#: "Rig"); the middle alone left 0.05-0.12 points more.
SPLIT_AT = (1 / 3, 1 / 2, 2 / 3)


def _rigid_residual(xs: np.ndarray, ys: np.ndarray) -> float:
    """Sum over the poses of the squared residual of the best rigid motion xs -> ys[p]."""
    xm = xs.mean(axis=0)
    total = 0.0
    for y in ys:
        ym = y.mean(axis=0)
        r = _quat.kabsch(xs - xm, y - ym, np.ones(xs.shape[0]))
        total += float(np.sum((((xs - xm) @ r.T) - (y - ym)) ** 2))
    return total


def _split_bending_bones(
    x: np.ndarray, y: np.ndarray, label: np.ndarray, hier: dict
) -> tuple[dict, np.ndarray]:
    """:data:`SPLIT_RATIO` test on every bone at the best of :data:`SPLIT_AT`; split bones get a
    joint there, which takes the far part's vertices and the children hanging there. Parents
    stay first; ``segment`` gives each joint's skeleton bone (as the index of its first
    joint)."""
    heads, tails = hier["heads"].copy(), hier["tails"].copy()
    parents, names = list(hier["parents"]), list(hier["names"])
    label = label.copy()
    nj = len(names)
    origin = list(range(nj))  # the skeleton bone each rig joint belongs to
    for j in range(nj):
        sel = np.flatnonzero(label == j)
        axis = tails[j] - heads[j]
        length2 = float(axis @ axis)
        if sel.size < 24 or length2 <= 0:
            continue
        t = (x[sel] - heads[j]) @ axis / length2
        best = None
        for at in SPLIT_AT:
            far = t > at
            if far.sum() < 12 or (~far).sum() < 12:
                continue
            parts = _rigid_residual(x[sel[far]], y[:, sel[far]]) + _rigid_residual(
                x[sel[~far]], y[:, sel[~far]]
            )
            if best is None or parts < best[0]:
                best = (parts, at, far)
        if best is None:
            continue
        parts, at, far = best
        whole = _rigid_residual(x[sel], y[:, sel])
        if parts >= SPLIT_RATIO * whole or whole <= 1e-12 * y.shape[0] * sel.size * length2:
            continue  # (the second: a motion rigid to round-off)
        new = len(names)
        mid = heads[j] + at * axis
        heads = np.vstack([heads, mid])
        tails = np.vstack([tails, tails[j]])
        tails[j] = mid
        for c in range(nj):
            if parents[c] == j and (heads[c] - hier["heads"][j]) @ axis / length2 > at:
                parents[c] = new
        parents.append(j)
        origin.append(j)
        names.append(names[j])
        names[j] = names[j].replace("_tip", "_joint") + "a"
        label[sel[far]] = new
    if len(names) == nj:
        return hier, label
    order, rank, new_parents = breadth_first(parents)
    out = dict(hier)
    out.update(
        parents=new_parents,
        heads=heads[order],
        tails=tails[order],
        names=tuple(names[k] for k in order),
        segment=np.array([rank[origin[k]] for k in order], dtype=np.int64),
    )
    return out, np.where(label >= 0, rank[np.maximum(label, 0)], label)


#: A joint must turn by about this much (degrees) relative to its parent, over the poses, before
#: the poses move its pivot away from the skeleton's joint (Tikhonov weight of the skeleton's
#: position in the pivot least squares).
PIVOT_PRIOR_DEGREES = 5.0


def _rigid_fits(x: np.ndarray, y: np.ndarray, label: np.ndarray, nj: int) -> tuple:
    """Free robust rigid motion (R, t) of every joint's vertices in every pose: (P, J, 3, 3),
    (P, J, 3) and which joints had enough vertices (J,)."""
    n_p = y.shape[0]
    rot = np.broadcast_to(np.eye(3), (n_p, nj, 3, 3)).copy()
    trans = np.zeros((n_p, nj, 3))
    count = np.bincount(label, minlength=nj)
    ok = count >= 6
    for j in np.flatnonzero(ok):
        sel = label == j
        xs = x[sel]
        for p in range(n_p):
            ys = y[p, sel]
            wt = np.ones(xs.shape[0])
            for _ in range(3):  # IRLS with Cauchy weights
                xm = (wt @ xs) / wt.sum()
                ym = (wt @ ys) / wt.sum()
                r = _quat.kabsch(xs - xm, ys - ym, wt)
                t = ym - r @ xm
                wt = _cauchy(xs @ r.T + t - ys)
            rot[p, j], trans[p, j] = r, t
    return rot, trans, ok


def breadth_first(parents: object) -> tuple[list[int], np.ndarray, np.ndarray]:
    """The joints of a tree (``parents``, -1 at the root) in breadth-first order from the root,
    each old joint's new index, and the parents renumbered in that order (each parent then
    comes before its children)."""
    par = np.asarray(parents)
    order = [int(np.flatnonzero(par < 0)[0])]
    i = 0
    while i < len(order):
        order.extend(int(c) for c in np.flatnonzero(par == order[i]))
        i += 1
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    new_parents = np.array([rank[par[k]] if par[k] >= 0 else -1 for k in order], dtype=np.int64)
    return order, rank, new_parents


def _pivots(
    x: np.ndarray, y: np.ndarray, label: np.ndarray, heads: np.ndarray, parents: np.ndarray
) -> np.ndarray:
    """Rest pivots that the poses agree on: the point that joint ``j``'s and its parent's
    rigid motions move alike in every pose (least squares over the poses, pulled towards the
    skeleton's joint by :data:`PIVOT_PRIOR_DEGREES`)."""
    nj = heads.shape[0]
    rot, trans, ok = _rigid_fits(x, y, label, nj)
    out = heads.copy()
    alpha = y.shape[0] * (2 * np.sin(np.radians(PIVOT_PRIOR_DEGREES) / 2)) ** 2
    for j in range(nj):
        k = parents[j]
        if k < 0 or not (ok[j] and ok[k]):
            continue
        d = rot[:, j] - rot[:, k]  # (P, 3, 3)
        a = np.einsum("pab,pac->bc", d, d) + alpha * np.eye(3)
        b = np.einsum("pab,pa->b", d, trans[:, k] - trans[:, j]) + alpha * heads[j]
        out[j] = np.linalg.solve(a, b)
    return out


def _tails(heads: np.ndarray, tails: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """A bone's tail at its (first) child's pivot; limb ends keep theirs."""
    out = tails.copy()
    for j in range(heads.shape[0] - 1, 0, -1):
        out[parents[j]] = heads[j]
    return out


def _learn_weights(
    kin: _Kinematics,
    faces: np.ndarray,
    targets: list[np.ndarray],
    surfaces: list[Surface],
    label: np.ndarray,
    nj: int,
    k_max: int,
    info: dict,
) -> object:
    y = np.stack(targets)
    diag = float(np.linalg.norm(np.ptp(kin.rest, axis=0)))
    cand = candidate_joints(kin.parents, label, kin.rest, faces)
    w = one_hot(label, nj)
    inits: list = [None] * y.shape[0]
    history = []
    for _ in range(WEIGHT_ITERATIONS):
        rots, trans, robust, rms = [], [], [], []
        snapped: list[np.ndarray] = []
        for p in range(y.shape[0]):
            iters = FIT_ITERATIONS if inits[p] is None else REFIT_ITERATIONS
            rot, t, res = fit_targets(kin, w, y[p], init=inits[p], iterations=iters)
            # the fitted skin moved onto the pose's surface (its normal direction only): the
            # targets the weights are learnt from, then the pose refitted to them
            pred = y[p] + res
            _, q, ok = surfaces[p].closest(pred, vertex_normals(pred, faces))
            target = np.where(ok[:, None], q, y[p])
            rot, t, res = fit_targets(
                kin, w, target, init=(rot, t), iterations=min(iters, REFIT_ITERATIONS)
            )
            snapped.append(target)
            inits[p] = (rot, t)
            rw, pos = _fk(kin, rot, t)
            rots.append(rw)
            trans.append(pos - np.einsum("jab,jb->ja", rw, kin.joints))
            robust.append(_cauchy(res))
            rms.append(float(np.sqrt(np.mean(np.sum(res**2, axis=1)))) / diag)
        history.append(float(np.mean(rms)))
        w = solve_weights(
            kin.rest,
            np.stack(snapped),
            np.stack(rots),
            np.stack(trans),
            cand,
            np.stack(robust),
            max_influences=k_max,
            diagonal=diag,
        )
    info["fit_rms_history"] = history
    return w


def _make(
    mesh: Mesh, hier: dict, w: object, method: str, info: dict, analysis: object | None
) -> Rig:
    return Rig(
        rest_vertices=_readonly(mesh.vertices),
        faces=_readonly(mesh.faces),
        joint_positions=_readonly(hier["heads"]),
        parents=_readonly(hier["parents"]),
        joint_names=hier["names"],
        bone_tails=_readonly(hier["tails"]),
        weights=w,
        method=method,
        info=info,
        analysis=analysis,
    )


def build_rig_from_mesh(
    mesh: Mesh,
    *,
    skeleton: object | None = None,
    joints: object | None = None,
    max_influences: int = 4,
) -> Rig:
    """A rig of a single mesh: its skeleton's branch points and ends as joints (or ``joints``),
    bone-heat weights (the entry point for a target with one pose, e.g. a pose transfer).

    Parameters
    ----------
    mesh : Mesh
    skeleton : Skeleton, optional
        Default: :func:`~spectralpose.skeleton.extract_skeleton` of ``mesh``.
    joints : Joints, optional
        Default: :func:`~spectralpose.joints.detect_joints` without poses (branch points and
        ends only: elbows and knees need the poses, or joints given here).
    max_influences : int, default 4

    Returns
    -------
    Rig
        ``method == "heat"``, ``analysis`` None (fit poses to (n, 3) positions).
    """
    if not isinstance(mesh, Mesh):
        raise RigError(f"mesh: expected a spectralpose.Mesh (got {type(mesh).__name__})")
    k_max = _check_influences(max_influences)
    if skeleton is None:
        from ..skeleton import extract_skeleton

        skeleton = extract_skeleton(mesh)
    notes: list[str] = []
    if joints is None:  # given joints belong to the given skeleton: no cut
        from ..skeleton.joints import detect_joints

        skeleton = _acyclic(skeleton, mesh, notes)
        joints = detect_joints(skeleton)  # type: ignore[arg-type]
    hier = _hierarchy(skeleton, joints)
    if hier["label"].shape[0] != mesh.n_vertices:
        raise RigError(
            f"skeleton: built on a mesh of {hier['label'].shape[0]} vertices, this one has "
            f"{mesh.n_vertices}; build the skeleton on this mesh"
        )
    label = _fill_labels(mesh.vertices, hier["label"])
    w = heat_weights(
        mesh.vertices,
        mesh.faces,
        hier["heads"],
        hier["tails"],
        label,
        max_influences=k_max,
        parents=hier["parents"],
    )
    return _make(mesh, hier, w, "heat", {"warnings": notes}, None)
