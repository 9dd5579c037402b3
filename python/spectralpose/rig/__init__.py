"""Rigs learnt from poses (paper Section 7.2): hierarchy, skin weights, posing, key-frame
animation, glTF and BVH export."""

from .animation import Animation, interpolate
from .build import build_rig, build_rig_from_mesh
from .bvh import save_bvh
from .fit import fit_pose, pose_targets
from .gltf import read_glb, save_gltf
from .model import Pose, Rig
from .transfer import (
    SkeletonMatch,
    match_skeletons,
    retarget_rig,
    target_rig,
    transfer_animation,
    transfer_pose,
)

__all__ = [
    "Animation",
    "Pose",
    "Rig",
    "SkeletonMatch",
    "build_rig",
    "build_rig_from_mesh",
    "fit_pose",
    "interpolate",
    "match_skeletons",
    "pose_targets",
    "read_glb",
    "retarget_rig",
    "save_bvh",
    "save_gltf",
    "target_rig",
    "transfer_animation",
    "transfer_pose",
]
