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
from .dna import (
    RetrievalScores,
    retrieval_scores,
    shape_dna,
    shape_dna_distance,
    shape_dna_distances,
)
from .io import SUPPORTED_EXTENSIONS, load_mesh, save_mesh
from .mesh import Component, Mesh, MeshProblem, MeshReport, Topology, mesh_report
from .spectrum import LaplaceOperator, Spectrum, laplace_spectrum
from .skeleton import (
    Contours,
    ReebGraph,
    Skeleton,
    SkeletonError,
    draw_skeleton,
    extract_skeleton,
    iso_contours,
    reeb_graph,
)
from .joints import Joints, detect_joints

try:
    __version__ = version("spectralpose")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "Component",
    "Contours",
    "Joints",
    "ReebGraph",
    "Skeleton",
    "SkeletonError",
    "detect_joints",
    "draw_skeleton",
    "extract_skeleton",
    "iso_contours",
    "reeb_graph",
    "LaplaceOperator",
    "RetrievalScores",
    "SUPPORTED_EXTENSIONS",
    "Spectrum",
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
    "laplace_spectrum",
    "load_mesh",
    "mesh_report",
    "retrieval_scores",
    "save_mesh",
    "shape_dna",
    "shape_dna_distance",
    "shape_dna_distances",
]
