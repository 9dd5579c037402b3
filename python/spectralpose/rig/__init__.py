"""Rigs learnt from poses (paper Section 7.2): hierarchy, skin weights, posing, animation,
glTF and BVH export."""

from .build import build_rig, build_rig_from_mesh
from .fit import fit_pose, pose_targets
from .model import Pose, Rig

__all__ = ["Pose", "Rig", "build_rig", "build_rig_from_mesh", "fit_pose", "pose_targets"]
