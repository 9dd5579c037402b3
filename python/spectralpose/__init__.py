"""spectralpose: registration-free pose analysis with spectral geometry."""

from importlib.metadata import PackageNotFoundError, version

from .analysis import (
    AnalysisParameters,
    DifferentModelWarning,
    MapQualityWarning,
    PoseAnalysis,
    analyze_poses,
)
from .correspondence import Correspondence, spectral_correspondence
from .curvature import mean_curvature, smoothed_mean_curvature, spectral_lowpass
from .dna import (
    RetrievalScores,
    retrieval_scores,
    shape_dna,
    shape_dna_distance,
    shape_dna_distances,
)
from .embedding import spectral_embedding
from .errors import (
    ConvergenceError,
    InvalidMeshError,
    MeshFileError,
    MeshQualityWarning,
    RigError,
    SpectralPoseError,
    SpectralPoseWarning,
    SpectrumWarning,
)
from .io import SUPPORTED_EXTENSIONS, load_mesh, save_mesh
from .joints import Joints, detect_joints, skeleton_bending
from .mesh import Component, Mesh, MeshProblem, MeshReport, Topology, mesh_report
from .render import (
    part_colors,
    render_analysis,
    render_parts,
    render_scalar,
    save_colored_ply,
    vertex_colors,
)
from .rig import (
    Animation,
    Pose,
    Rig,
    build_rig,
    build_rig_from_mesh,
    interpolate,
    save_bvh,
    save_gltf,
)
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
from .spectrum import LaplaceOperator, Spectrum, laplace_spectrum

try:
    __version__ = version("spectralpose")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "SUPPORTED_EXTENSIONS",
    "AnalysisParameters",
    "Animation",
    "Component",
    "Contours",
    "ConvergenceError",
    "Correspondence",
    "DifferentModelWarning",
    "InvalidMeshError",
    "Joints",
    "LaplaceOperator",
    "MapQualityWarning",
    "Mesh",
    "MeshFileError",
    "MeshProblem",
    "MeshQualityWarning",
    "MeshReport",
    "Pose",
    "PoseAnalysis",
    "ReebGraph",
    "RetrievalScores",
    "Rig",
    "RigError",
    "Skeleton",
    "SkeletonError",
    "SpectralPoseError",
    "SpectralPoseWarning",
    "Spectrum",
    "SpectrumWarning",
    "Topology",
    "__version__",
    "analyze_poses",
    "build_rig",
    "build_rig_from_mesh",
    "detect_joints",
    "draw_skeleton",
    "extract_skeleton",
    "interpolate",
    "iso_contours",
    "laplace_spectrum",
    "load_mesh",
    "mean_curvature",
    "mesh_report",
    "part_colors",
    "reeb_graph",
    "render_analysis",
    "render_parts",
    "render_scalar",
    "retrieval_scores",
    "save_bvh",
    "save_colored_ply",
    "save_gltf",
    "save_mesh",
    "shape_dna",
    "shape_dna_distance",
    "shape_dna_distances",
    "skeleton_bending",
    "smoothed_mean_curvature",
    "spectral_correspondence",
    "spectral_embedding",
    "spectral_lowpass",
    "vertex_colors",
]
