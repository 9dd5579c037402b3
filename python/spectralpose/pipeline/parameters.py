"""The parameters of one model's (or one file's) whole analysis."""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from typing import Any, Literal

from ..errors import check_choice

__all__ = ["UP_CHOICES", "BatchParameters"]

log = logging.getLogger(__name__)

#: Values of ``--up`` / ``BatchParameters.up``.
UP_CHOICES = ("auto", "x", "y", "z", "-x", "-y", "-z")


@dataclass(frozen=True)
class BatchParameters:
    """Every parameter of an item's analysis (stored in ``result.json``, hashed for resume).

    Attributes
    ----------
    k : int
        Eigenpairs of each pose's own spectrum (Shape-DNA, eigenfunction figure, skeleton field).
    n_dna : int
        Shape-DNA length (λ_0 included).
    k_smooth : int or None
        Curvature low-pass of :func:`~spectralpose.pose.analysis.analyze_poses` (paper: 130).
    curvature_smoothing : {"heat", "scalar"}
        How :func:`~spectralpose.pose.analysis.analyze_poses` smooths the mean curvature.
    signal : {"curvature_range", "rigidity_residual"}
        The articulation signal that classifies the vertices.
    reference : int
        Reference pose within a model (index in the item's sorted file list).
    eigenfunctions : tuple of int
        Eigenvector indices drawn on every pose (paper Fig. 2); those ``>= k`` are skipped.
    figures : bool
        Draw PNGs and write coloured PLYs (the report then shows tables only without them).
    up : {"auto", "x", "y", "z", "-x", "-y", "-z"}
        The meshes' vertical axis, for the pictures; "auto": detected per mesh by
        :func:`spectralpose.viz.orientation.detect_ups` (the choice and its rule go to
        ``summary.orientation``).
    rig : bool
        Build a rig from the poses of a model (2+ poses with joints): ``rig.glb``, ``rig.bvh``,
        ``rig.json`` (:mod:`spectralpose.pipeline.rig`); a rig that cannot be built leaves the
        item "partial" with the reason.
    """

    k: int = 40
    n_dna: int = 10
    k_smooth: int | None = 130
    curvature_smoothing: Literal["heat", "scalar"] = "heat"
    signal: Literal["curvature_range", "rigidity_residual"] = "curvature_range"
    reference: int = 0
    eigenfunctions: tuple[int, ...] = (3, 5, 10)
    figures: bool = True
    up: Literal["auto", "x", "y", "z", "-x", "-y", "-z"] = "auto"
    rig: bool = True

    def __post_init__(self) -> None:
        if self.n_dna < 2:
            raise ValueError(f"n_dna: needs at least 2 values (got {self.n_dna})")
        if self.k < max(self.n_dna, 2):
            raise ValueError(f"k: must be at least n_dna = {self.n_dna} (got {self.k})")
        if self.k_smooth is not None and self.k_smooth < 1:
            raise ValueError(f"k_smooth: must be positive or None (got {self.k_smooth})")
        check_choice("curvature_smoothing", self.curvature_smoothing, ("heat", "scalar"))
        check_choice("signal", self.signal, ("curvature_range", "rigidity_residual"))
        if self.up not in UP_CHOICES:
            raise ValueError(
                f"up: unknown axis {self.up!r}; pass one of {', '.join(UP_CHOICES)} ('auto': "
                "detected per mesh, spectralpose.viz.orientation)"
            )

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["eigenfunctions"] = list(self.eigenfunctions)
        return d
