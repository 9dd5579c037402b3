"""PNG drawing of a skeleton (and joints) inside a translucent mesh, like the paper's Figs. 6,
7 and 9. Uses matplotlib's Agg backend (headless); matplotlib is imported lazily."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..mesh.gate import Mesh
from ..skeleton.extract import Skeleton

if TYPE_CHECKING:
    from ..skeleton.joints import Joints

__all__ = ["draw_skeleton"]

#: Faces drawn at most (a random, seeded subset beyond): keeps drawing time under a second.
MAX_DRAWN_FACES = 20000


def draw_skeleton(
    mesh: Mesh,
    skel: Skeleton,
    path: str | Path,
    *,
    joints: Joints | None = None,
    elevation: float = 15.0,
    azimuth: float = -60.0,
    size: float = 6.0,
) -> Path:
    """Write a PNG of ``skel`` (red polyline, blue end and black branch nodes) and optionally
    ``joints`` (green dots and bones) inside ``mesh`` drawn translucent."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    path = Path(path)
    faces = mesh.faces
    if faces.shape[0] > MAX_DRAWN_FACES:
        keep = np.random.default_rng(0).choice(faces.shape[0], MAX_DRAWN_FACES, replace=False)
        faces = faces[np.sort(keep)]
    fig = plt.figure(figsize=(size, size), dpi=100)
    ax = fig.add_subplot(projection="3d")
    ax.add_collection3d(
        Poly3DCollection(
            mesh.vertices[faces], facecolor=(0.6, 0.7, 0.9, 0.06), edgecolor=(0, 0, 0, 0.015)
        )
    )
    if skel.edges.size:
        ax.add_collection3d(
            Line3DCollection(skel.nodes[skel.edges], colors="tab:red", linewidths=2.0)
        )
    for kind, color in (("end", "tab:blue"), ("branch", "black")):
        p = skel.nodes[skel.node_kind == kind]
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], color=color, s=18, depthshade=False)
    if joints is not None and joints.n_joints:
        jp = joints.positions
        ax.scatter(jp[:, 0], jp[:, 1], jp[:, 2], color="tab:green", s=40, depthshade=False)
        if joints.bones.size:
            ax.add_collection3d(
                Line3DCollection(jp[joints.bones], colors="tab:green", linewidths=1.0)
            )
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    c, r = 0.5 * (lo + hi), 0.5 * float((hi - lo).max())
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.view_init(elev=elevation, azim=azimuth)
    ax.set_axis_off()
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path
