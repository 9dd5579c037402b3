"""Skeleton metrics against ground-truth TGF skeletons (shared by the real-data test and the
report): CD-J2J, CD-J2B, joint precision/recall, leaves."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Joints are resampled along bones / skeleton branches every this fraction of the diagonal.
RESAMPLE = 0.10
#: A joint is matched when within this fraction of the diagonal of a joint of the other set.
MATCH = 0.05


def read_tgf(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Joints (b, 3) and bones (e, 2) (0-based) of a TGF file; extra columns are ignored."""
    joints, bones, part = [], [], 0
    for line in Path(path).read_text().splitlines():
        s = line.split()
        if not s:
            continue
        if s[0] == "#":
            part += 1
            continue
        if part == 0:
            joints.append([float(x) for x in s[1:4]])
        elif part == 1:
            bones.append([int(s[0]) - 1, int(s[1]) - 1])
    return np.array(joints), np.array(bones, dtype=np.int64).reshape(-1, 2)


def read_dmat(path: Path) -> np.ndarray:
    """A libigl ASCII ``.DMAT`` matrix (``cols rows`` then the values column by column), as a
    (rows, cols) float64 array: CraGL's skinning weights, one row per vertex."""
    tokens = path.read_text().split()
    cols, rows = int(tokens[0]), int(tokens[1])
    return np.array(tokens[2:], dtype=float).reshape(cols, rows).T


def read_medit_boundary(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Boundary surface of a Medit tetrahedral mesh, outward-oriented (via libigl)."""
    import igl

    v, t, _ = igl.readMESH(str(path))
    f = igl.boundary_facets(t)
    f = f[0] if isinstance(f, tuple) else f
    used = np.unique(f)
    remap = np.full(v.shape[0], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    return np.ascontiguousarray(v[used]), remap[f].astype(np.int64)


def resample(points: np.ndarray, segments: np.ndarray, step: float) -> np.ndarray:
    """The points plus samples every ``step`` along each segment."""
    out = [points]
    for a, b in segments:
        p, q = points[a], points[b]
        k = int(np.floor(np.linalg.norm(q - p) / step))
        if k > 0:
            t = np.arange(1, k + 1)[:, None] / (k + 1)
            out.append(p + t * (q - p))
    return np.concatenate(out)


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(
        ((p[:, None] - a[None]) * ab[None]).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1
    )
    c = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(p[:, None] - c, axis=2).min(axis=1)


def _nearest(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    return np.linalg.norm(p[:, None] - q[None], axis=2).min(axis=1)


@dataclass(frozen=True)
class SkeletonScores:
    cd_j2j: float
    cd_j2b: float
    precision: float
    recall: float
    leaves: int
    true_leaves: int


def score(
    pred_nodes: np.ndarray,
    pred_edges: np.ndarray,
    pred_joints: np.ndarray,
    pred_leaves: int,
    true_joints: np.ndarray,
    true_bones: np.ndarray,
    diagonal: float,
) -> SkeletonScores:
    """Scores of a predicted skeleton (polyline ``pred_nodes``/``pred_edges`` and joints)."""
    step = RESAMPLE * diagonal
    p = resample(pred_joints, np.zeros((0, 2), dtype=np.int64), step)
    p = np.concatenate([p, _polyline_samples(pred_nodes, pred_edges, step)])
    t = resample(true_joints, true_bones, step)
    j2j = 0.5 * (_nearest(p, t).mean() + _nearest(t, p).mean()) / diagonal
    j2b = (
        0.5
        * (
            _point_segment(
                pred_joints, true_joints[true_bones[:, 0]], true_joints[true_bones[:, 1]]
            ).mean()
            + _point_segment(
                true_joints, pred_nodes[pred_edges[:, 0]], pred_nodes[pred_edges[:, 1]]
            ).mean()
        )
        / diagonal
    )
    d = np.linalg.norm(pred_joints[:, None] - true_joints[None], axis=2)
    precision = float(np.mean(d.min(axis=1) < MATCH * diagonal))
    recall = float(np.mean(d.min(axis=0) < MATCH * diagonal))
    deg = np.bincount(true_bones.ravel(), minlength=true_joints.shape[0])
    return SkeletonScores(
        float(j2j), float(j2b), precision, recall, pred_leaves, int(np.count_nonzero(deg == 1))
    )


def _polyline_samples(nodes: np.ndarray, edges: np.ndarray, step: float) -> np.ndarray:
    """Samples every ``step`` along the skeleton's branches (paths between non-degree-2 nodes),
    each branch's ends included."""
    import networkx as nx

    g = nx.Graph()
    g.add_nodes_from(range(nodes.shape[0]))
    g.add_edges_from(edges.tolist())
    key = {i for i in g.nodes if g.degree(i) != 2}
    out = [nodes[sorted(key)]] if key else [nodes[:1]]
    seen = set()
    for s in key:
        for nb in g.neighbors(s):
            if (s, nb) in seen:
                continue
            path = [s, nb]
            while path[-1] not in key:
                nxt = [x for x in g.neighbors(path[-1]) if x != path[-2]]
                if not nxt:
                    break
                path.append(nxt[0])
            seen.add((path[-1], path[-2]))
            seen.add((s, nb))
            pts = nodes[path]
            seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
            cum = np.concatenate([[0], np.cumsum(seg)])
            if cum[-1] <= step:
                continue
            at = np.arange(step, cum[-1], step)
            out.append(np.stack([np.interp(at, cum, pts[:, d]) for d in range(3)], axis=1))
    return np.concatenate(out)


def drop_branches(
    nodes: np.ndarray, edges: np.ndarray, ends: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The skeleton without the branches of the given ends (each end and the degree-2 nodes up
    to its first branch node), nodes renumbered."""
    import networkx as nx

    g = nx.Graph()
    g.add_nodes_from(range(nodes.shape[0]))
    g.add_edges_from(edges.tolist())
    drop: set[int] = set()
    for e in ends.tolist():
        prev, cur = -1, int(e)
        while True:
            drop.add(cur)
            nxt = [x for x in g.neighbors(cur) if x != prev]
            if len(nxt) != 1 or g.degree(nxt[0]) != 2:
                break
            prev, cur = cur, nxt[0]
    keep = np.array(sorted(set(range(nodes.shape[0])) - drop), dtype=np.int64)
    remap = np.full(nodes.shape[0], -1, dtype=np.int64)
    remap[keep] = np.arange(keep.size)
    e2 = remap[edges]
    return nodes[keep], e2[(e2 >= 0).all(axis=1)]
