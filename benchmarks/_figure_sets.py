"""Procedural pose sets with known correspondence, for the correspondence benchmarks.

Stand-ins for pose sets nobody tuned on: the procedural quadruped and humanoid of
``spectralpose.samples`` in their standard poses, and in random poses where no pose (the
reference included) is mirror-symmetric in space, at the default resolution (quadruped ~5.2k
vertices) or a coarser one. Every pose is meshed on its own grid and its vertex order shuffled.

The truth of a reference vertex in pose ``p`` is its bone's transform ``T_p T_ref⁻¹`` applied
to it; its mirror is the reference vertex nearest to its rest position reflected in y (the
figures are left/right symmetric at rest by construction).
"""

from __future__ import annotations

import numpy as np

from spectralpose import Mesh
from spectralpose.pose.correspondence import nearest_neighbors
from spectralpose.samples import (
    FigureProportions,
    articulated_figure,
    figure_joint_names,
    figure_pose_names,
)

#: Largest rotation (radians) about each axis of each joint in a random pose: bent limbs,
#: turned heads and tails, small enough that limbs do not touch (which changes the topology).
RANDOM_ANGLE = 0.5


#: A random pose is kept when its area lies within this fraction of the rest pose's: the
#: standard poses lie within 1.5% (quadruped) and 2.1% (humanoid); measured on 12 random
#: humanoid poses, thighs or an arm pressed against the body took 4-11% of the area away
#: (a change of the intrinsic shape no pose set of a real character has).
MAX_AREA_CHANGE = 0.03


def random_poses(kind: str, n: int, seed: int) -> list[np.ndarray]:
    """``n`` random (b, 3) rotation-vector poses: every joint turned about every axis by up to
    :data:`RANDOM_ANGLE` (the root stays): no pose is mirror-symmetric in space."""
    rng = np.random.default_rng(seed)
    b = len(figure_joint_names(kind))  # type: ignore[arg-type]
    out = []
    for _ in range(n):
        a = rng.uniform(-RANDOM_ANGLE, RANDOM_ANGLE, size=(b, 3))
        a[0] = 0.0
        out.append(a)
    return out


def figure_set(
    kind: str,
    *,
    poses: str = "standard",
    n: int = 5,
    resolution: int = 38,
    seed: int = 0,
    proportions: FigureProportions | None = None,
    max_area_change: float = MAX_AREA_CHANGE,
) -> tuple[list[Mesh], list[np.ndarray], np.ndarray]:
    """Meshes (reference first), each reference vertex's true position in every pose, and the
    reference's true mirror map. ``poses``: ``"standard"`` (the rest pose first) or
    ``"random"`` (:func:`random_poses`, seeded by ``seed``); ``proportions``: another build
    of the kind (``samples.FigureProportions``). A random pose whose area differs from the
    rest pose's by more than ``max_area_change`` (relative) is skipped: limbs pressed
    together there (thighs, an arm against the body), not bent."""
    if poses == "standard":
        specs: list = list(figure_pose_names(kind)[:n])  # type: ignore[arg-type]
    else:
        specs = []
        check = 16 + resolution // 2
        rest_area = articulated_figure(
            None,
            kind=kind,  # type: ignore[arg-type]
            resolution=check,
            seed=None,
            proportions=proportions,
        ).mesh.area
        for a in random_poses(kind, 4 * n, 1000 + seed):
            if len(specs) == n:
                break
            try:  # a random pose may make two limbs touch: skip it
                trial = articulated_figure(
                    a,
                    kind=kind,  # type: ignore[arg-type]
                    resolution=check,
                    seed=None,
                    proportions=proportions,
                )
            except ValueError:
                continue
            if abs(trial.mesh.area / rest_area - 1.0) <= max_area_change:
                specs.append(a)
    figs = []
    for i, spec in enumerate(specs):
        try:
            figs.append(
                articulated_figure(
                    spec,
                    kind=kind,  # type: ignore[arg-type]
                    resolution=resolution,
                    seed=seed + i,
                    proportions=proportions,
                )
            )
        except ValueError:
            continue
    ref = figs[0]
    x = ref.mesh.vertices
    h = np.c_[x, np.ones(len(x))]
    inv = np.linalg.inv(ref.bone_transforms)[ref.bone_of_vertex]  # (n, 4, 4)
    rest = np.einsum("nij,nj->ni", inv, h)
    truth = [
        np.einsum("nij,nj->ni", f.bone_transforms[ref.bone_of_vertex][:, :3], rest) for f in figs
    ]
    mirror = nearest_neighbors(rest[:, :3] * [1.0, -1.0, 1.0], rest[:, :3])[0]
    rng = np.random.default_rng(100 + seed)
    meshes = [ref.mesh]
    for f in figs[1:]:
        perm = rng.permutation(f.mesh.n_vertices)
        meshes.append(Mesh.from_arrays(f.mesh.vertices[perm], np.argsort(perm)[f.mesh.faces]))
    return meshes, truth, mirror
