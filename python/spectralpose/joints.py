"""Joints on a skeleton (paper Section 6.2).

Joints are the skeleton's branch points and ends, plus — when an articulation signal is given —
the nodes along each branch where the signal, carried from the surface to the skeleton through
``Skeleton.node_of_vertex`` (the mean over each node's contour), peaks. The signal is the pose
analysis' classification signal (``PoseAnalysis.signal``: its ``curvature_range`` by default,
Section 5, or its ``rigidity_residual`` when the analysis was run with that signal) or any (n,)
per-vertex articulation score passed as ``articulation=``. Precision / recall on the CraGL rigs
with either signal: ``tests/realdata/test_skeleton_realdata.py``. The hierarchy is a
shortest-path tree over the skeleton from a root joint, giving bones between consecutive joints.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import networkx as nx
import numpy as np

from .skeleton.extract import Skeleton, SkeletonError
from .skeleton.isocontour import _readonly

__all__ = ["DEFAULT_PEAK_QUANTILE", "DEFAULT_SEPARATION", "Joints", "detect_joints"]

JointMethod = Literal["articulation", "skeleton-only"]

#: A peak of the articulation signal along a branch becomes a joint when it exceeds this
#: quantile of the signal over all skeleton nodes. Measured with the CraGL rigs' curvature range
#: (precision / recall within 5%): 0.6 -> 0.7 raises precision (cube 0.60 -> 0.75, cheburashka
#: 0.54 -> 0.64, cylinder 0.83 -> 1.0) at the same recall: the range is noisy on flat and thin
#: parts (the cube's faces, cheburashka's ears), whose weak peaks the higher bar drops.
DEFAULT_PEAK_QUANTILE = 0.7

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
    """

    positions: np.ndarray
    parent: np.ndarray
    kind: np.ndarray
    node: np.ndarray
    method: str

    @property
    def n_joints(self) -> int:
        return int(self.positions.shape[0])

    @property
    def bones(self) -> np.ndarray:
        """(b - 1, 2) int64 pairs (parent, child)."""
        child = np.flatnonzero(self.parent >= 0)
        return np.stack([self.parent[child], child], axis=1)

    def to_json(self) -> str:
        return json.dumps(
            {
                "positions": self.positions.tolist(),
                "parent": self.parent.tolist(),
                "kind": self.kind.tolist(),
                "node": self.node.tolist(),
                "method": self.method,
            }
        )

    def to_obj(self, path: str | Path) -> Path:
        """Joints as OBJ vertices and bones as ``l`` polyline elements."""
        from .io import save_polyline

        return save_polyline(path, self.positions, self.bones, comment="spectralpose joints")

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        np.savez(
            path,
            positions=self.positions,
            parent=self.parent,
            kind=self.kind.astype("U16"),
            node=self.node,
            method=np.array(self.method),
        )
        return path

    @classmethod
    def load(cls, path: str | Path) -> Joints:
        with np.load(Path(path), allow_pickle=False) as d:
            return cls(
                _readonly(d["positions"]),
                _readonly(d["parent"]),
                _readonly(d["kind"]),
                _readonly(d["node"]),
                str(d["method"]),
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


def detect_joints(
    skel: Skeleton,
    analysis: object | None = None,
    *,
    articulation: object | None = None,
    peak_quantile: float = DEFAULT_PEAK_QUANTILE,
    separation: float = DEFAULT_SEPARATION,
) -> Joints:
    """Joints of a skeleton: branch points, ends and peaks of an articulation signal.

    Parameters
    ----------
    skel : Skeleton
    analysis : PoseAnalysis, optional
        Pose analysis of the same model (its reference mesh is the skeleton's mesh); its
        ``signal`` (n,) — the signal its classification used — is the articulation signal.
    articulation : (n,) float64 array_like, optional
        An articulation signal per mesh vertex instead of ``analysis`` (larger = bends more).
    peak_quantile : float, default DEFAULT_PEAK_QUANTILE
    separation : float, default DEFAULT_SEPARATION

    Returns
    -------
    Joints
        ``method == "skeleton-only"`` when neither ``analysis`` nor ``articulation`` is given.
        Joint 0 is the root: the joint that minimizes the largest skeleton distance to the
        other joints (the centre of the figure), or, with a signal, the most rigid such centre.
    """
    if not isinstance(skel, Skeleton):
        raise TypeError(f"skel: expected a Skeleton (got {type(skel).__name__})")
    if analysis is not None and articulation is not None:
        raise ValueError("analysis: pass either analysis or articulation, not both")
    if analysis is not None:
        if not hasattr(analysis, "signal"):
            raise ValueError(
                f"analysis: expected a PoseAnalysis with a signal (got {type(analysis).__name__})"
            )
        articulation = analysis.signal
    if not 0 <= peak_quantile <= 1:
        raise ValueError(f"peak_quantile: expected a value in [0, 1] (got {peak_quantile!r})")
    g = skel.graph
    if g.number_of_nodes() == 0:
        raise SkeletonError("skel: the skeleton has no node")
    key = [i for i in g.nodes if g.degree(i) != 2]
    if not key:  # a pure cycle: take its lowest node
        key = [int(np.argmin(skel.node_value))]
    kinds: dict[int, str] = {i: ("end" if g.degree(i) == 1 else "branch") for i in key}
    diag = float(np.linalg.norm(np.ptp(skel.nodes, axis=0))) or 1.0
    min_gap = separation * diag
    method: JointMethod = "skeleton-only"
    if articulation is not None:
        method = "articulation"
        sig = _node_signal(skel, articulation)
        finite = sig[np.isfinite(sig)]
        thresh = float(np.quantile(finite, peak_quantile)) if finite.size else np.inf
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
    # root: the graph centre among the branch joints (else all joints)
    pool = [i for i in joints if kinds[i] == "branch"] or joints
    ecc = {}
    for i in pool:
        d = nx.single_source_dijkstra_path_length(g, i, weight="length")
        ecc[i] = max(d.get(j, np.inf) for j in joints)
    root = min(pool, key=lambda i: (ecc[i], i))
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
        positions=_readonly(skel.nodes[order].copy()),
        parent=_readonly(parent),
        kind=_readonly(np.array([kinds[j] for j in order], dtype="U16")),
        node=_readonly(np.array(order, dtype=np.int64)),
        method=method,
    )
