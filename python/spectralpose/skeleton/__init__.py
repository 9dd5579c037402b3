"""Skeletons from a scalar field (paper Section 6): iso-contours, iso-contour shrinking, the
Reeb graph, the simplified, embedded skeleton and its joints (:mod:`.joints`)."""

from .. import _compat
from .extract import (
    DEFAULT_CENTRE_PRUNE,
    DEFAULT_PRUNE,
    DEFAULT_SPACING,
    Skeleton,
    SkeletonError,
    extract_skeleton,
    skeleton_field,
)
from .isocontour import Contours, iso_contour_levels, iso_contours
from .joints import Joints, detect_joints, skeleton_bending
from .reeb import ReebGraph, reeb_graph
from .shrink import shrink

#: ``spectralpose.skeleton.draw_skeleton`` moved to :mod:`spectralpose.viz.draw` (a later layer).
__getattr__ = _compat.deprecated_attributes(__name__, {"draw_skeleton": "spectralpose.viz.draw"})

__all__ = [
    "DEFAULT_CENTRE_PRUNE",
    "DEFAULT_PRUNE",
    "DEFAULT_SPACING",
    "Contours",
    "Joints",
    "ReebGraph",
    "Skeleton",
    "SkeletonError",
    "detect_joints",
    "extract_skeleton",
    "iso_contour_levels",
    "iso_contours",
    "reeb_graph",
    "shrink",
    "skeleton_bending",
    "skeleton_field",
]
