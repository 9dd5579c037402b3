"""spectralpose: registration-free pose analysis with spectral geometry."""

from importlib.metadata import PackageNotFoundError, version

from . import _compat
from . import io as io  # the facade: mesh files and rig exports (spectralpose.io.save_gltf, ...)
from .errors import (
    ConvergenceError,
    InsufficientMemoryError,
    InvalidMeshError,
    MeshFileError,
    MeshQualityWarning,
    RigError,
    SkeletonMatchError,
    SpectralPoseError,
    SpectralPoseWarning,
    SpectrumWarning,
)
from .mesh.gate import Component, Mesh, MeshProblem, MeshReport, Topology, mesh_report
from .mesh.io import SUPPORTED_EXTENSIONS, load_mesh, save_mesh
from .pose.analysis import (
    AnalysisParameters,
    DifferentModelWarning,
    MapQualityWarning,
    PoseAnalysis,
    analyze_poses,
)
from .pose.correspondence import Correspondence, spectral_correspondence
from .pose.curvature import mean_curvature, smoothed_mean_curvature, spectral_lowpass
from .rig import (
    Animation,
    Pose,
    Rig,
    SkeletonMatch,
    build_rig,
    build_rig_from_mesh,
    interpolate,
    match_skeletons,
    retarget_rig,
    save_bvh,
    save_gltf,
    target_rig,
    transfer_animation,
    transfer_pose,
)
from .skeleton import (
    Contours,
    ReebGraph,
    Skeleton,
    SkeletonError,
    extract_skeleton,
    iso_contours,
    reeb_graph,
)
from .skeleton.joints import Joints, detect_joints, skeleton_bending
from .spectral.dna import (
    RetrievalScores,
    retrieval_scores,
    shape_dna,
    shape_dna_distance,
    shape_dna_distances,
)
from .spectral.embedding import spectral_embedding
from .spectral.spectrum import LaplaceOperator, Spectrum, laplace_spectrum
from .viz.draw import draw_skeleton
from .viz.render import (
    part_colors,
    render_analysis,
    render_parts,
    render_scalar,
    save_colored_ply,
    vertex_colors,
)

try:
    __version__ = version("spectralpose")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

_compat.install()  # the 0.2 module paths (spectralpose.analysis, ...) still import, with a warning
#: Old submodule attributes (``spectralpose.io``, ...) resolve to the moved modules, with a warning.
__getattr__ = _compat.deprecated_attributes(__name__, {})

__all__ = [
    "SUPPORTED_EXTENSIONS",
    "AnalysisParameters",
    "Animation",
    "Component",
    "Contours",
    "ConvergenceError",
    "Correspondence",
    "DifferentModelWarning",
    "InsufficientMemoryError",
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
    "SkeletonMatch",
    "SkeletonMatchError",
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
    "match_skeletons",
    "mean_curvature",
    "mesh_report",
    "part_colors",
    "reeb_graph",
    "render_analysis",
    "render_parts",
    "render_scalar",
    "retarget_rig",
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
    "target_rig",
    "transfer_animation",
    "transfer_pose",
    "vertex_colors",
]
