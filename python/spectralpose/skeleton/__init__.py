"""Skeletons from a scalar field (paper Section 6): iso-contours, iso-contour shrinking, the
Reeb graph and the simplified, embedded skeleton."""

from .draw import draw_skeleton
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
from .reeb import ReebGraph, reeb_graph
from .shrink import shrink

__all__ = [
    "DEFAULT_CENTRE_PRUNE",
    "DEFAULT_PRUNE",
    "DEFAULT_SPACING",
    "Contours",
    "ReebGraph",
    "Skeleton",
    "SkeletonError",
    "draw_skeleton",
    "extract_skeleton",
    "iso_contour_levels",
    "iso_contours",
    "reeb_graph",
    "shrink",
    "skeleton_field",
]
