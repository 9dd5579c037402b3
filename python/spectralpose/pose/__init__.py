"""Pose analysis (paper Sections 3-5): the registration-free correspondence
(:mod:`.correspondence`), mean curvature (:mod:`.curvature`), the rigid-fit residual and parts
(:mod:`.rigidity`) and the whole analysis of a character's poses (:mod:`.analysis`)."""

from .analysis import (
    AnalysisParameters,
    DifferentModelWarning,
    MapQualityWarning,
    PoseAnalysis,
    analyze_poses,
)
from .correspondence import Correspondence, spectral_correspondence
from .curvature import mean_curvature, smoothed_mean_curvature, spectral_lowpass

__all__ = [
    "AnalysisParameters",
    "Correspondence",
    "DifferentModelWarning",
    "MapQualityWarning",
    "PoseAnalysis",
    "analyze_poses",
    "mean_curvature",
    "smoothed_mean_curvature",
    "spectral_correspondence",
    "spectral_lowpass",
]
