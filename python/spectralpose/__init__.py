"""spectralpose: registration-free pose analysis with spectral geometry."""

from importlib.metadata import PackageNotFoundError, version

from .errors import (
    ConvergenceError,
    InvalidMeshError,
    MeshFileError,
    MeshQualityWarning,
    SpectralPoseError,
    SpectralPoseWarning,
    SpectrumWarning,
)
from .mesh import Component, Mesh, MeshProblem, MeshReport, Topology, mesh_report

try:
    __version__ = version("spectralpose")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "Component",
    "ConvergenceError",
    "InvalidMeshError",
    "Mesh",
    "MeshFileError",
    "MeshProblem",
    "MeshQualityWarning",
    "MeshReport",
    "SpectralPoseError",
    "SpectralPoseWarning",
    "SpectrumWarning",
    "Topology",
    "__version__",
    "mesh_report",
]
