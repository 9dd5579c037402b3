"""Joints on a skeleton (paper Section 6.2).

Joints are the skeleton's branch points and ends, plus — when poses or an articulation signal
are given — the nodes along each branch where an articulation signal peaks. Two signals:

* ``"bending"`` (the default with a PoseAnalysis; spectralpose's): how much the skeleton itself
  bends at each node from the reference pose to the others (:func:`skeleton_bending`). Each
  node's contour is followed into every pose through the analysis' correspondence and stands
  there for the centroid of its matched points; the angle the skeleton makes at the node (between
  the chords to the nodes a ``window`` away along it on either side) is compared with the
  reference's. A centroid averages a whole ring of matches, so the signal is immune to the maps'
  vertex-level noise and to the ring's own symmetries (a square or round bar matched to itself
  rotated about its axis), which blur the surface signals below.
* ``"surface"`` (the paper's): a per-vertex signal carried to the skeleton through
  ``Skeleton.node_of_vertex`` (the mean over each node's contour): the pose analysis'
  classification signal (``PoseAnalysis.signal``, its curvature range by default) or any (n,)
  per-vertex articulation score passed as ``articulation=``.

Precision / recall on the CraGL rigs with both signals:
``tests/realdata/test_skeleton_realdata.py``. The hierarchy is a shortest-path tree over the
skeleton from a root joint, giving bones between consecutive joints.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import networkx as nx
import numpy as np
import scipy.sparse as sp

from .._arrays import readonly
from .._files import savez_atomic
from .extract import Skeleton, SkeletonError

__all__ = [
    "DEFAULT_BEND_WINDOW",
    "DEFAULT_MIN_BEND",
    "DEFAULT_PEAK_QUANTILE",
    "DEFAULT_SEPARATION",
    "Joints",
    "detect_joints",
    "skeleton_bending",
]

JointMethod = Literal["articulation", "skeleton-only"]
JointSignal = Literal["bending", "surface"]

#: A peak of the articulation signal along a branch becomes a joint when it exceeds this
#: quantile of the signal over all skeleton nodes (the surface signal and explicit
#: ``articulation`` arrays): higher drops the weak peaks a noisy signal has on flat and thin
#: parts. Chosen on the CraGL rigs: benchmarks/RESULTS.md, "Skeleton", "Joint defaults".
DEFAULT_PEAK_QUANTILE = 0.7

#: Half-length of the stretch of skeleton over which :func:`skeleton_bending` measures the angle
#: at a node, as a fraction of the skeleton's bounding-box diagonal.
DEFAULT_BEND_WINDOW = 0.06

#: A peak of the skeleton's bending becomes a joint when the angle there changes by at least
#: this much (degrees) in some pose against the reference pose. Lower finds more joints and
#: more false ones. Chosen on the CraGL cylinder and cube and on procedural poses (with the
#: window above), the sweep in benchmarks/RESULTS.md, "Skeleton", "Joint defaults".
DEFAULT_MIN_BEND = 15.0

#: Joints closer than this (fraction of the skeleton's bounding-box diagonal, along the
#: skeleton) to a branch point, an end or a stronger peak are dropped.
DEFAULT_SEPARATION = 0.06


@dataclass(frozen=True, eq=False)
class Joints:
    """Joints and their hierarchy.

    Attributes
    ----------
    positions : (b, 3) float64 ndarray
    parent : (b,) int64 ndarray
        Parent joint, ``-1`` at the root (joint 0); bones join each joint to its parent.
    kind : (b,) str ndarray
        ``"branch"``, ``"end"`` or ``"articulation"`` (a peak of the articulation signal).
    node : (b,) int64 ndarray
        The skeleton node of each joint.
    method : {"articulation", "skeleton-only"}
        ``"skeleton-only"`` when no articulation signal was given: then only branch points and
        ends are joints (elbows and knees cannot be found without the pose analysis).
    signal : {"bending", "surface", ""}
        Which articulation signal placed the ``"articulation"`` joints (``""``: none).
    """

    positions: np.ndarray
    parent: np.ndarray
    kind: np.ndarray
    node: np.ndarray
    method: str
    signal: str = ""

    @property
    def n_joints(self) -> int:
        return int(self.positions.shape[0])

    @property
    def bones(self) -> np.ndarray:
        """(b - 1, 2) int64 pairs (parent, child)."""
        child = np.flatnonzero(self.parent >= 0)
        return np.stack([self.parent[child], child], axis=1)

    def bone_of_vertex(self, skel: Skeleton) -> np.ndarray:
        """Which bone carries each vertex of the skeleton's mesh: a rigid skinning.

        A skeleton node between a joint and its parent joint (on the shortest path from the
        root that set the parent) belongs to that bone, the child joint's node too; the root's
        node goes to its child bone with the most vertices, and nodes off every such path (the
        far side of a loop) to the bone of the nearest node on one. Vertices take their node's
        bone (``Skeleton.node_of_vertex``).

        Parameters
        ----------
        skel : Skeleton
            The skeleton the joints were detected on.

        Returns
        -------
        (n,) int64 ndarray
            Row of :attr:`bones`, or -1 (vertices of no node, skeleton components without a
            bone).
        """
        if not isinstance(skel, Skeleton):
            raise TypeError(f"skel: expected a Skeleton (got {type(skel).__name__})")
        if self.node.size and self.node.max() >= skel.n_nodes:
            raise ValueError("skel: these joints were not detected on this skeleton")
        g = skel.graph
        bone_of_node = np.full(skel.n_nodes, -1, dtype=np.int64)
        bones = self.bones
        if bones.shape[0] == 0:
            return np.full(skel.node_of_vertex.shape[0], -1, dtype=np.int64)
        _, paths = nx.single_source_dijkstra(g, int(self.node[0]), weight="length")
        for k, (_, child) in enumerate(bones):
            path = paths[int(self.node[child])]
            parent_node = int(self.node[self.parent[child]])
            start = path.index(parent_node)
            bone_of_node[path[start + 1 :]] = k
        lab = skel.node_of_vertex
        ok = lab >= 0
        size = np.bincount(lab[ok], minlength=skel.n_nodes)
        kids = np.flatnonzero(bones[:, 0] == 0)
        if kids.size:
            load = [size[bone_of_node == k].sum() for k in kids]
            bone_of_node[int(self.node[0])] = kids[int(np.argmax(load))]
        reached = set(paths)
        done = {i for i in reached if bone_of_node[i] >= 0}
        rest = reached - done
        if rest and done:
            _, near = nx.multi_source_dijkstra(g, done, weight="length")
            for i in rest:
                bone_of_node[i] = bone_of_node[near[i][0]]
        return np.where(ok, bone_of_node[np.maximum(lab, 0)], -1)

    def to_json(self) -> str:
        return json.dumps(
            {
                "positions": self.positions.tolist(),
                "parent": self.parent.tolist(),
                "kind": self.kind.tolist(),
                "node": self.node.tolist(),
                "method": self.method,
                "signal": self.signal,
            }
        )

    def to_obj(self, path: str | Path) -> Path:
        """Joints as OBJ vertices and bones as ``l`` polyline elements."""
        from ..mesh.io import save_polyline

        return save_polyline(path, self.positions, self.bones, comment="spectralpose joints")

    def save(self, path: str | Path) -> Path:
        return savez_atomic(
            path,
            positions=self.positions,
            parent=self.parent,
            kind=self.kind.astype("U16"),
            node=self.node,
            method=np.array(self.method),
            signal=np.array(self.signal),
        )

    @classmethod
    def load(cls, path: str | Path) -> Joints:
        with np.load(Path(path), allow_pickle=False) as d:
            return cls(
                readonly(d["positions"]),
                readonly(d["parent"]),
                readonly(d["kind"]),
                readonly(d["node"]),
                str(d["method"]),
                str(d["signal"]) if "signal" in d.files else "",
            )


def _node_signal(skel: Skeleton, articulation: object) -> np.ndarray:
    a = np.asarray(articulation, dtype=np.float64)
    n = skel.node_of_vertex.shape[0]
    if a.shape != (n,):
        raise ValueError(
            f"articulation: expected shape ({n},) (got {a.shape}); pass one value per vertex of "
            "the mesh the skeleton was built from"
        )
    ok = (skel.node_of_vertex >= 0) & np.isfinite(a)
    lab = skel.node_of_vertex[ok]
    s = np.bincount(lab, weights=a[ok], minlength=skel.n_nodes)
    c = np.bincount(lab, minlength=skel.n_nodes)
    out = np.full(skel.n_nodes, np.nan)
    out[c > 0] = s[c > 0] / c[c > 0]
    return out


def _diagonal(skel: Skeleton) -> float:
    """The skeleton's bounding-box diagonal (1 for a single point): the unit of windows and
    separations."""
    return float(np.linalg.norm(np.ptp(skel.nodes, axis=0))) or 1.0


def _chain_end(g: nx.Graph, start: int, first: int, length: float) -> int:
    """The node reached from ``start`` through its neighbour ``first`` after ``length`` along
    the skeleton, stopping early at a branch point or an end (or back at ``start`` on a loop
    shorter than that)."""
    prev, cur, run = start, first, g[start][first]["length"]
    while run < length and g.degree(cur) == 2 and cur != start:
        nxt = next(k for k in g.neighbors(cur) if k != prev)
        run += g[cur][nxt]["length"]
        prev, cur = cur, nxt
    return cur


def skeleton_bending(
    skel: Skeleton, positions: Sequence[object], *, window: float = DEFAULT_BEND_WINDOW
) -> np.ndarray:
    """How much the skeleton bends at each node between the reference pose and the others.

    Parameters
    ----------
    skel : Skeleton
        Skeleton of the reference pose.
    positions : sequence of (n, 3) array_like
        The skeleton mesh's vertices in the reference pose first, then where they lie in each
        other pose (:meth:`~spectralpose.pose.analysis.PoseAnalysis.matched_positions`, the
        reference pose first).
    window : float
        The chords at a node run to the nodes this far (a fraction of the skeleton's
        bounding-box diagonal) along the skeleton on either side, or to the nearer branch point
        or end.

    Returns
    -------
    (j,) float64 ndarray
        For each degree-2 node, the largest change over the poses of the angle (radians)
        between its two chords, the nodes standing for the centroid of their contour's vertices
        in each pose (``Skeleton.node_of_vertex``); NaN at branch points, ends and nodes whose
        chords involve a node without vertices.
    """
    if not isinstance(skel, Skeleton):
        raise TypeError(f"skel: expected a Skeleton (got {type(skel).__name__})")
    n = skel.node_of_vertex.shape[0]
    arrays = [np.asarray(x, dtype=np.float64) for x in positions]
    if len(arrays) < 2:
        raise ValueError("positions: pass the reference pose's vertices and at least one pose")
    for p, x in enumerate(arrays):
        if x.shape != (n, 3) or not np.all(np.isfinite(x)):
            raise ValueError(
                f"positions[{p}]: expected finite ({n}, 3) vertex positions of the skeleton's "
                f"mesh (got shape {x.shape})"
            )
    if not 0 < window <= 1:
        raise ValueError(f"window: expected a fraction of the diagonal in (0, 1] (got {window!r})")
    g = skel.graph
    diag = _diagonal(skel)
    lab = skel.node_of_vertex
    ok = lab >= 0
    count = np.bincount(lab[ok], minlength=skel.n_nodes)
    average = sp.csr_matrix(
        (1.0 / count[lab[ok]], (lab[ok], np.flatnonzero(ok))), shape=(skel.n_nodes, n)
    )
    out = np.full(skel.n_nodes, np.nan)
    triples = []
    for i in g.nodes:
        if g.degree(i) != 2 or count[i] == 0:
            continue
        a, b = (_chain_end(g, i, j, window * diag) for j in g.neighbors(i))
        if count[a] and count[b]:
            triples.append((a, i, b))
    if not triples:
        return out
    t = np.array(triples)
    centroids = np.stack([average @ x for x in arrays])  # (P, j, 3)
    u = centroids[:, t[:, 1]] - centroids[:, t[:, 0]]
    v = centroids[:, t[:, 2]] - centroids[:, t[:, 1]]
    # atan2(|u × v|, u · v): accurate near 0 and π, where arccos of the cosine is not
    angle = np.arctan2(np.linalg.norm(np.cross(u, v), axis=2), np.sum(u * v, axis=2))
    out[t[:, 1]] = np.max(np.abs(angle[1:] - angle[0]), axis=0)
    return out


def _core_nodes(skel: Skeleton, analysis: object | None) -> set[int]:
    """Skeleton nodes most of whose vertices lie in the analysis' largest rigid part (part 0);
    empty without an analysis or parts."""
    parts = getattr(analysis, "parts", None)
    if parts is None or not np.any(np.asarray(parts) == 0):
        return set()
    share = _node_signal(skel, np.asarray(parts) == 0)  # NaN on nodes without vertices
    return set(np.flatnonzero(share > 0.5).tolist())


def _root(
    g: nx.Graph, joints: list[int], kinds: dict[int, str], core: set[int], reach: float
) -> int:
    """The root joint: among the joints within ``reach`` (along the skeleton) of the largest
    rigid part's nodes ``core`` (all joints when there are none), branch points first, then the
    most central (smallest largest skeleton distance to the other joints), then the lowest
    node. (Nearest to the core alone would pick a peripheral branch inside an oversized part
    over the centre next to it.)"""
    pool = joints
    if core:
        to_core = nx.multi_source_dijkstra_path_length(g, core, weight="length")
        near = [i for i in joints if to_core.get(i, np.inf) <= reach]
        pool = near or [min(joints, key=lambda i: (to_core.get(i, np.inf), i))]
    key = {}
    for i in pool:
        d = nx.single_source_dijkstra_path_length(g, i, weight="length")
        key[i] = (kinds[i] != "branch", max(d.get(j, np.inf) for j in joints), i)
    return min(pool, key=key.__getitem__)


def detect_joints(
    skel: Skeleton,
    analysis: object | None = None,
    *,
    articulation: object | None = None,
    signal: JointSignal | None = None,
    window: float = DEFAULT_BEND_WINDOW,
    min_bend: float = DEFAULT_MIN_BEND,
    peak_quantile: float = DEFAULT_PEAK_QUANTILE,
    separation: float = DEFAULT_SEPARATION,
) -> Joints:
    """Joints of a skeleton: branch points, ends and peaks of an articulation signal.

    Parameters
    ----------
    skel : Skeleton
    analysis : PoseAnalysis, optional
        Pose analysis of the same model, the skeleton built on its reference pose.
    articulation : (n,) float64 array_like, optional
        A per-vertex articulation signal instead of ``analysis`` (larger = bends more).
    signal : {"bending", "surface"}, optional
        ``"bending"`` (the default with ``analysis``): peaks of :func:`skeleton_bending` over
        the analysis' poses that reach ``min_bend`` degrees. ``"surface"`` (the paper's; the
        only choice with ``articulation``): peaks of the per-vertex signal — ``articulation`` or
        the analysis' ``signal`` — averaged over each node's contour, above its
        ``peak_quantile`` over the nodes.
    window : float, default DEFAULT_BEND_WINDOW
        See :func:`skeleton_bending`.
    min_bend : float, default DEFAULT_MIN_BEND
        Degrees.
    peak_quantile : float, default DEFAULT_PEAK_QUANTILE
    separation : float, default DEFAULT_SEPARATION

    Returns
    -------
    Joints
        ``method == "skeleton-only"`` when neither ``analysis`` nor ``articulation`` is given.
        Joint 0 is the root: with ``analysis``, a joint within ``separation`` (along the
        skeleton) of the largest rigid part (``analysis.parts == 0``: the nodes most of whose
        vertices lie in it), or else the nearest one; among those, and without an analysis
        among all, branch points before other joints, and then the one whose largest skeleton
        distance to the other joints is smallest (the centre of the figure).
    """
    if not isinstance(skel, Skeleton):
        raise TypeError(f"skel: expected a Skeleton (got {type(skel).__name__})")
    if analysis is not None and articulation is not None:
        raise ValueError("analysis: pass either analysis or articulation, not both")
    if signal not in (None, "bending", "surface"):
        raise ValueError(f"signal: expected 'bending' or 'surface' (got {signal!r})")
    if not 0 <= peak_quantile <= 1:
        raise ValueError(f"peak_quantile: expected a value in [0, 1] (got {peak_quantile!r})")
    if not np.isfinite(min_bend) or min_bend < 0:
        raise ValueError(f"min_bend: expected an angle >= 0 in degrees (got {min_bend!r})")
    node_signal: np.ndarray | None = None
    thresh = np.inf
    if analysis is not None:
        if not hasattr(analysis, "signal") or not hasattr(analysis, "matched_positions"):
            raise ValueError(
                f"analysis: expected a PoseAnalysis with a signal (got {type(analysis).__name__})"
            )
        n_ref = analysis.reference.n_vertices  # type: ignore[attr-defined]
        if n_ref != skel.node_of_vertex.shape[0]:
            raise ValueError(
                f"analysis: its reference pose has {n_ref} vertices, the skeleton's mesh "
                f"{skel.node_of_vertex.shape[0]}; build the skeleton on analysis.reference"
            )
        signal = signal or "bending"
        if signal == "bending":
            node_signal = skeleton_bending(skel, analysis.matched_positions(), window=window)
            thresh = np.radians(min_bend)
        else:
            articulation = analysis.signal
    elif articulation is not None:
        if signal == "bending":
            raise ValueError(
                "signal: 'bending' needs the poses: pass analysis= instead of articulation="
            )
        signal = "surface"
    elif signal is not None:
        raise ValueError("signal: pass analysis= (or articulation=) to use an articulation signal")
    if articulation is not None:
        node_signal = _node_signal(skel, articulation)
        finite = node_signal[np.isfinite(node_signal)]
        thresh = float(np.quantile(finite, peak_quantile)) if finite.size else np.inf
    g = skel.graph
    if g.number_of_nodes() == 0:
        raise SkeletonError("skel: the skeleton has no node")
    key = [i for i in g.nodes if g.degree(i) != 2]
    if not key:  # a pure cycle: take its lowest node
        key = [int(np.argmin(skel.node_value))]
    kinds: dict[int, str] = {i: ("end" if g.degree(i) == 1 else "branch") for i in key}
    diag = _diagonal(skel)
    min_gap = separation * diag
    method: JointMethod = "skeleton-only"
    if node_signal is not None:
        method = "articulation"
        sig = node_signal
        dist_key = nx.multi_source_dijkstra_path_length(g, set(key), weight="length")
        # candidate peaks: local maxima over neighbours, strongest first
        cands = [
            i
            for i in g.nodes
            if g.degree(i) == 2
            and np.isfinite(sig[i])
            and sig[i] >= thresh
            and all(not np.isfinite(sig[j]) or sig[i] >= sig[j] for j in g.neighbors(i))
            and dist_key.get(i, np.inf) >= min_gap
        ]
        cands.sort(key=lambda i: (-sig[i], i))
        chosen: list[int] = []
        for i in cands:
            near = nx.single_source_dijkstra_path_length(g, i, cutoff=min_gap, weight="length")
            if any(j in near for j in chosen):
                continue
            chosen.append(i)
            kinds[i] = "articulation"
    joints = sorted(kinds)
    root = _root(g, joints, kinds, _core_nodes(skel, analysis), min_gap)
    order = [root] + [i for i in joints if i != root]
    index = {j: k for k, j in enumerate(order)}
    parent = np.full(len(order), -1, dtype=np.int64)
    _, paths = nx.single_source_dijkstra(g, root, weight="length")
    for j in order[1:]:
        path = paths.get(j)
        if path is None:  # another component of the skeleton: its own root
            continue
        for p in reversed(path[:-1]):
            if p in index:
                parent[index[j]] = index[p]
                break
    return Joints(
        positions=readonly(skel.nodes[order].copy()),
        parent=readonly(parent),
        kind=readonly(np.array([kinds[j] for j in order], dtype="U16")),
        node=readonly(np.array(order, dtype=np.int64)),
        method=method,
        signal=signal or "",
    )
