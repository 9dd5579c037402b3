"""Registration-free pose analysis: ``analyze_poses`` and its result ``PoseAnalysis``."""

from __future__ import annotations

import itertools
import json
import logging
import os
import time
import warnings
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.spatial import cKDTree
from threadpoolctl import threadpool_limits

from .._files import savez_atomic
from ..errors import MeshQualityWarning, SpectralPoseError, SpectralPoseWarning, check_choice
from ..mesh.gate import Mesh
from ..spectral.dna import shape_dna, shape_dna_distance
from ..spectral.parallel import available_cores, set_thread_budget
from ..spectral.spectrum import LaplaceOperator, Spectrum
from .correspondence import (
    DEFAULT_SCHEDULES,
    POLISH_K,
    START_TIE,
    Correspondence,
    GeodesicLandmarks,
    _scored_symmetry,
    descriptor_correspondence,
    descriptor_error,
    geodesic_landmarks,
    map_confidence,
    map_distortion,
    map_orientation,
    polish_correspondence,
    refine_correspondence,
    spectral_correspondence,
    wave_kernel_signature,
)
from .correspondence import _near_symmetries as _near_symmetry_maps
from .curvature import mean_curvature, smoothed_mean_curvature
from .rigidity import otsu_threshold, rigid_fit_residuals, segment_parts

__all__ = [
    "AnalysisParameters",
    "MapQualityError",
    "MapQualityWarning",
    "PoseAnalysis",
    "analyze_poses",
]

log = logging.getLogger(__name__)

Signal = Literal["curvature_range", "rigidity_residual"]
Smoothing = Literal["heat", "scalar"]
OnBadMap = Literal["warn", "drop", "raise"]
SIGNALS: tuple[Signal, ...] = ("curvature_range", "rigidity_residual")
SMOOTHINGS: tuple[Smoothing, ...] = ("heat", "scalar")
ON_BAD_MAP: tuple[OnBadMap, ...] = ("warn", "drop", "raise")

#: A pose whose :func:`~spectralpose.correspondence.map_confidence` stays below this after the
#: repairs is flagged (``on_bad_map``). Judged leave-one-family-out by
#: ``benchmarks/calibrate_confidence.py`` (11 families: Sumner cat and horse, TOSCA cat, horse,
#: centaur, victoria, the procedural quadruped and humanoid, and stand-ins: random-pose
#: quadruped and humanoid, a coarse quadruped; the pipeline's maps, the same with a limb's
#: worth of matches scrambled, a weakened pipeline): the threshold fitted on ten families
#: (the highest flagging at most 10% of their good maps) came out 0.747–0.804 and, applied to
#: the eleventh, caught 0.89 of the maps below 0.8 matched and flagged 0.11 of the others
#: (session 11: the confidence counting vertices; 0.73 / 0.12 when it counted area). The
#: issue's targets (0.9, 0.1) are just missed; 0.8 (the "bad map" line itself) stays.
MAP_CONFIDENCE_FLAG = 0.8

#: Maps below this confidence (doubtful, not only flagged ones: TOSCA cat pose 2, 0.60 matched,
#: scores 0.845 on one machine and 0.854 on another, by rounding alone) are repaired through
#: other poses (the pose graph): the map is composed through up to :data:`REPAIR_ROUTES`
#: trusted poses, those nearest in Shape-DNA to the pose, and a route replaces the direct map
#: when its confidence is higher by more than :data:`ROUTE_MARGIN`. Measured over all routes
#: of 3 families (procedural quadruped, TOSCA cat and centaur): a composed route is usually
#: less accurate than a good direct map (two maps' errors add up), so routes are only tried
#: for doubtful maps: those within the confidence's own error of the flag (its mean absolute
#: error against the true fraction matched, ~0.1 over 171 maps of 11 families, measured by
#: benchmarks/calibrate_confidence.py of merge 04cf442, reverted with it). A threshold
#: at the edge of a bad map's score (0.85) let that pose go unrepaired on another CPU.
REPAIR_BELOW = MAP_CONFIDENCE_FLAG + 0.1
REPAIR_ROUTES = 2
ROUTE_MARGIN = 0.02

#: Shape-DNA distance (area form, index-weighted, 10 values) relative to the reference's own
#: weighted DNA norm above which two "poses" are probably different models. Measured: within
#: pose families 0.016–0.086 (Sumner, TOSCA, CraGL cube/cheburashka), up to 0.19 for CraGL's
#: stretched (skinned) open cylinder; between models 0.26 (cat vs horse) and more, except
#: CraGL's cylinder vs cube (0.13: one bent tube and one bent box are alike spectrally).
DIFFERENT_MODEL_RTOL = 0.22


def _relative_dna_distance(reference: Spectrum, pose: Spectrum) -> float:
    """Shape-DNA distance of ``pose`` from ``reference`` relative to the reference's DNA norm
    (the measure :data:`DIFFERENT_MODEL_RTOL` bounds)."""
    a = shape_dna(reference, 10, normalization="area")
    b = shape_dna(pose, 10, normalization="area")
    return float(shape_dna_distance(a, b) / shape_dna_distance(a, np.zeros_like(a)))


#: A pose's map counts as mirrored when its orientation (area-weighted, +1 direct, −1 mirror)
#: is below this; maps in between are partly mirrored and composing them would break the rest.
MIRRORED_BELOW = -0.5


#: A pose's map is retried when its :func:`~spectralpose.correspondence.map_distortion` exceeds
#: this multiple of the median over the poses (three or more). Measured: within Sumner's horse
#: and its decimated poses the largest is 1.24× the median, Sumner's cat-04 (a 180° tail twist
#: that the sign search misses: 28% of its vertices matched) 2.1×.
RETRY_DISTORTION = 1.5

#: Rotation angles tried in a near-degenerate eigenspace pair on a retry (with the sign search,
#: which covers the quarter turns, they sample O(2) every 22.5°).
RETRY_ANGLES = (0.0, np.pi / 8, np.pi / 4, 3 * np.pi / 8)

#: Non-constant eigenfunctions whose signs (and near-degenerate pairs' rotations) a retry
#: searches; ``spectral_correspondence``'s default is 4.
RETRY_D_INIT = 5

#: Two eigenvalues closer than this (relative) form a near-degenerate pair on a retry.
RETRY_PAIR_RTOL = 0.05


#: Convergence tolerance of each pose's eigensolve (the library default is 1e-9). Measured on a
#: Sumner horse pose, 131 eigenpairs, against a 1e-11 solve: eigenvalues agree to 2.4e-14
#: (relative to the largest) and every eigenvector to 1 − 2.6e-15 in the mass inner product,
#: as at 1e-9, with 432 instead of 464 solves (0.41 s instead of 0.49 s).
SPECTRUM_TOL = 1e-8

#: Threads of each pose's eigensolve: one, whatever the machine, its load or ``jobs``. The
#: analysis parallelizes over poses (``jobs``); a spectrum's thread count changes its rounding
#: (the row-split reductions add partial sums), and on a mesh with near-degenerate eigenpairs
#: (symmetric rest shapes such as the CraGL cube and cylinder) rounding decides the rotation
#: inside the eigenspace, hence the sign search and the figures. One thread gives the same
#: bits on every run (the default count follows the free cores, i.e. the load).
SPECTRUM_THREADS = 1


class MapQualityWarning(SpectralPoseWarning):
    """A pose's correspondence to the reference looks unreliable (its map confidence)."""


class MapQualityError(SpectralPoseError, RuntimeError):
    """``on_bad_map="raise"``: a pose's correspondence stayed unreliable after the repairs."""


class DifferentModelWarning(SpectralPoseWarning):
    """The poses' Shape-DNA differ far beyond the spread within one model."""


@dataclass(frozen=True)
class AnalysisParameters:
    """Every parameter of an analysis (stored with the result)."""

    reference: int = 0
    schedules: tuple[tuple[int, int], ...] = DEFAULT_SCHEDULES
    k_smooth: int | None = 130
    curvature_smoothing: Smoothing = "heat"
    signal: Signal = "curvature_range"
    threshold: float | None = None
    min_part_fraction: float = 0.01
    neighbourhood: int = 24
    jobs: int = 1
    on_bad_map: OnBadMap = "warn"
    descriptors: bool = True


@dataclass(frozen=True, eq=False)
class PoseAnalysis:
    """The result of :func:`analyze_poses`.

    Attributes
    ----------
    meshes : list of Mesh
        The analysed poses (largest components), reference at ``parameters.reference``.
    correspondence : list of (n_ref,) int64 ndarray
        ``correspondence[p][i]`` is the vertex of pose ``p`` matched to reference vertex ``i``
        (identity for the reference).
    mean_curvature : list of (n_p,) float64 ndarray
        Smoothed signed mean curvature of each pose (Eq. 2 + low-pass on ``k_smooth`` pairs, see
        :func:`~spectralpose.curvature.smoothed_mean_curvature`), scaled to the reference's
        size (curvature × √(area_p / area_ref)).
    curvature_min, curvature_max, curvature_range : (n_ref,) float64 ndarray
        Over all poses, at the matched vertices (Section 5).
    rigidity_residual : (n_ref,) float64 ndarray
        Max over poses of the relative Kabsch residual of each vertex's neighbourhood.
    articulated : (n_ref,) bool ndarray
        ``signal > threshold`` after island cleaning.
    parts : (n_ref,) int64 ndarray
        Rigid part of each reference vertex, ``0 .. P-1`` by decreasing area; ``-1`` on the
        articulated bands between them.
    threshold : float
        The threshold applied to ``parameters.signal`` (Otsu's split unless given).
    shape_dna_distance : (N,) float64 ndarray
        Relative Shape-DNA distance of each pose to the reference.
    map_distortion : (N,) float64 ndarray
        :func:`~spectralpose.correspondence.map_distortion` of each pose's map (0 for the
        reference); maps far above the median are retried and, if still far, warned about.
    orientation : (N,) float64 ndarray
        :func:`~spectralpose.correspondence.map_orientation` of each pose's map (+1 direct,
        −1 mirrored; mirrored maps are composed with the reference's intrinsic symmetry when
        one is found).
    map_confidence : (N,) float64 ndarray
        :func:`~spectralpose.correspondence.map_confidence` of each pose's map, 0 (wrong) to 1
        (an estimate of the fraction of the reference's vertices matched within 0.05·√area;
        1 for the reference, NaN in files written before 0.3). Poses below
        :data:`MAP_CONFIDENCE_FLAG` (0.8) are flagged (see ``on_bad_map``).
    excluded : (N,) bool ndarray
        Poses left out of the per-vertex statistics (``on_bad_map="drop"``).
    timings : dict of str to float
        Seconds per stage.
    spectra : list of Spectrum or None
        The poses' spectra the analysis computed (``max(k_final, k_smooth)`` pairs each), for
        reuse (Shape-DNA, skeleton field); not saved, None after :meth:`load`.
    """

    meshes: list[Mesh]
    correspondence: list[np.ndarray]
    mean_curvature: list[np.ndarray]
    curvature_min: np.ndarray
    curvature_max: np.ndarray
    curvature_range: np.ndarray
    rigidity_residual: np.ndarray
    articulated: np.ndarray
    parts: np.ndarray
    threshold: float
    shape_dna_distance: np.ndarray
    orientation: np.ndarray
    map_distortion: np.ndarray
    map_confidence: np.ndarray | None = None
    excluded: np.ndarray | None = None
    parameters: AnalysisParameters = field(default_factory=AnalysisParameters)
    timings: dict = field(default_factory=dict)
    spectra: list[Spectrum] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        n = len(self.meshes)
        if self.map_confidence is None:
            object.__setattr__(self, "map_confidence", np.full(n, np.nan))
        if self.excluded is None:
            object.__setattr__(self, "excluded", np.zeros(n, dtype=bool))

    @property
    def reference(self) -> Mesh:
        return self.meshes[self.parameters.reference]

    @property
    def n_parts(self) -> int:
        return int(self.parts.max()) + 1 if self.parts.size else 0

    @property
    def signal(self) -> np.ndarray:
        """The articulation signal the classification used."""
        return getattr(self, self.parameters.signal)

    def matched_positions(self) -> list[np.ndarray]:
        """Where every reference vertex lies in each pose, through the correspondence.

        Returns
        -------
        list of (n_ref, 3) float64 ndarray
            Entry ``p``: ``meshes[p].vertices[correspondence[p]]`` scaled to the reference's
            size (divided by √(area_p / area_ref)); the reference's own vertices at its index.
        """
        ref_area = self.reference.area
        return _matched_positions(
            self.meshes,
            self.correspondence,
            [np.sqrt(m.area / ref_area) for m in self.meshes],
        )

    def labels_on(self, p: int) -> np.ndarray:
        """Part labels carried to pose ``p`` through the correspondence, (n_p,) int64.

        Pose vertices hit by the map take the label of (one of) their reference vertices, the
        lowest-index one; the others take the label of the nearest hit vertex in space.
        """
        mesh = self.meshes[p]
        match = self.correspondence[p]
        labels = np.full(mesh.n_vertices, -2, dtype=np.int64)
        order = np.argsort(match, kind="stable")
        first = np.unique(match[order], return_index=True)
        labels[first[0]] = self.parts[order[first[1]]]
        hit = labels > -2
        if not hit.all():
            tree = cKDTree(mesh.vertices[hit])
            _, j = tree.query(mesh.vertices[~hit])
            labels[~hit] = labels[hit][j]
        return labels

    # --- persistence ---------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write ``.npz`` (arrays, meshes included) with parameters and timings as JSON."""
        arrays: dict[str, np.ndarray] = {}
        for i, m in enumerate(self.meshes):
            arrays[f"vertices_{i}"] = m.vertices
            arrays[f"faces_{i}"] = m.faces
            arrays[f"correspondence_{i}"] = self.correspondence[i]
            arrays[f"mean_curvature_{i}"] = self.mean_curvature[i]
        for name in (
            "curvature_min",
            "curvature_max",
            "curvature_range",
            "rigidity_residual",
            "articulated",
            "parts",
            "shape_dna_distance",
            "orientation",
            "map_distortion",
            "map_confidence",
            "excluded",
        ):
            if getattr(self, name) is not None:
                arrays[name] = getattr(self, name)
        meta = {
            "n_poses": len(self.meshes),
            "names": [m.name for m in self.meshes],
            "threshold": self.threshold,
            "parameters": asdict(self.parameters),
            "timings": self.timings,
        }
        arrays["meta"] = np.array(json.dumps(meta, sort_keys=True))
        return savez_atomic(path, compressed=True, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> PoseAnalysis:
        with np.load(Path(path), allow_pickle=False) as d:
            meta = json.loads(str(d["meta"]))
            n = meta["n_poses"]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", MeshQualityWarning)
                meshes = [
                    Mesh.from_arrays(d[f"vertices_{i}"], d[f"faces_{i}"], name=meta["names"][i])
                    for i in range(n)
                ]
            return cls(
                meshes=meshes,
                correspondence=[d[f"correspondence_{i}"] for i in range(n)],
                mean_curvature=[d[f"mean_curvature_{i}"] for i in range(n)],
                curvature_min=d["curvature_min"],
                curvature_max=d["curvature_max"],
                curvature_range=d["curvature_range"],
                rigidity_residual=d["rigidity_residual"],
                articulated=d["articulated"],
                parts=d["parts"],
                threshold=float(meta["threshold"]),
                shape_dna_distance=d["shape_dna_distance"],
                orientation=d["orientation"],
                map_distortion=d["map_distortion"]
                if "map_distortion" in d
                else np.full(n, np.nan),  # written before 0.2
                map_confidence=d["map_confidence"]
                if "map_confidence" in d
                else np.full(n, np.nan),  # written before 0.3
                excluded=d["excluded"] if "excluded" in d else np.zeros(n, dtype=bool),
                parameters=AnalysisParameters(
                    **{
                        **meta["parameters"],
                        "schedules": tuple(tuple(x) for x in meta["parameters"]["schedules"]),
                    }
                ),
                timings=meta["timings"],
            )

    # --- shares of the surface (what the parts legend and result.json print) ----------------
    @property
    def articulated_area_fraction(self) -> float:
        """Share of the reference's surface *area* on the articulated bands (Voronoi vertex
        areas; ``summary.articulated_fraction`` in ``result.json``, the legend's "articulated"
        entry). ``articulated.mean()`` is the share of the *vertices*, a different number."""
        from .._igl import voronoi_mass

        mass = voronoi_mass(self.reference.vertices, self.reference.faces)
        return float(mass[self.articulated].sum() / mass.sum())

    @property
    def part_area_fractions(self) -> np.ndarray:
        """(n_parts,) share of the reference's surface area of each rigid part ``0..P-1``."""
        from .._igl import voronoi_mass

        mass = voronoi_mass(self.reference.vertices, self.reference.faces)
        rigid = self.parts >= 0
        area = np.bincount(self.parts[rigid], weights=mass[rigid], minlength=self.n_parts)
        return area / mass.sum()


def _pose_labels(meshes: Sequence[Mesh], names: Sequence[str] | None) -> list[str]:
    """How messages name each pose: ``names`` (the pipeline passes the files), else the mesh's
    name (a loaded file's stem) with its index, else the index alone."""
    if names is None:
        return [
            f"{m.name} (meshes[{i}])" if getattr(m, "name", "") else f"meshes[{i}]"
            for i, m in enumerate(meshes)
        ]
    labels = [str(n) for n in names]
    if len(labels) != len(meshes):
        raise ValueError(
            f"names: {len(labels)} names for {len(meshes)} poses; pass one name per pose"
        )
    return labels


def _prepare(mesh: Mesh, i: int, label: str) -> Mesh:
    if not isinstance(mesh, Mesh):
        raise TypeError(
            f"meshes[{i}]: expected a spectralpose.Mesh (got {type(mesh).__name__}); "
            "load it with spectralpose.load_mesh"
        )
    return mesh.main_component(what=label)


def _spectrum_and_curvature(
    mesh: Mesh, k: int, k_smooth: int | None, smoothing: Smoothing
) -> tuple[Spectrum, np.ndarray]:
    with threadpool_limits(1):
        op = LaplaceOperator(mesh)
        spec = op.spectrum(k, tol=SPECTRUM_TOL, threads=SPECTRUM_THREADS)
        if k_smooth:
            h = smoothed_mean_curvature(mesh, spec, k_smooth, smoothing=smoothing, operator=op)
        else:
            h = mean_curvature(mesh, operator=op)
    return spec, h


def _match(
    reference: Spectrum,
    pose: Spectrum,
    ref_mesh: Mesh,
    pose_mesh: Mesh,
    schedules: tuple,
    d_init: int = 4,
    pairs: tuple[int, ...] = (),
    angles: tuple[float, ...] = (),
    landmarks: GeodesicLandmarks | None = None,
    descriptors: bool = False,
) -> tuple[Correspondence, Correspondence | None]:
    """One pose's map and the rival it was preferred to (None when there was none); a retry
    rotates the pose's near-degenerate ``pairs`` by ``angles``. With ``landmarks`` (the
    reference's) the map's confidence and descriptor error are computed too; with
    ``descriptors`` (and ``landmarks``) the descriptor-initialised map
    (:func:`~spectralpose.correspondence.descriptor_correspondence`) is computed too and the
    preferred of the two kept (:func:`_preferred`): not computed when the sign search's map
    scores :data:`DESCRIPTORS_BELOW` or more (see :func:`_check_mirrored` for those)."""
    with threadpool_limits(1):
        c = spectral_correspondence(
            reference,
            _rotated(pose, pairs, angles) if pairs else pose,
            reference_mesh=ref_mesh,
            pose_mesh=pose_mesh,
            schedules=schedules,
            d_init=d_init,
        )
        if landmarks is None:
            return c, None
        wks = (wave_kernel_signature(reference), wave_kernel_signature(pose))
        c = _scored(c, reference, pose, ref_mesh, pose_mesh, landmarks, wks)
        if not descriptors or c.confidence >= DESCRIPTORS_BELOW:
            return c, None
        return _against_descriptor_map(
            c, reference, pose, ref_mesh, pose_mesh, schedules, landmarks, wks
        )


def _against_descriptor_map(
    c: Correspondence,
    reference: Spectrum,
    pose: Spectrum,
    ref_mesh: Mesh,
    pose_mesh: Mesh,
    schedules: tuple,
    landmarks: GeodesicLandmarks,
    wks: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[Correspondence, Correspondence]:
    """The preferred of a scored map and the descriptor-initialised map, and the other one."""
    with threadpool_limits(1):
        if wks is None:
            wks = (wave_kernel_signature(reference), wave_kernel_signature(pose))
        d = descriptor_correspondence(
            reference, pose, reference_mesh=ref_mesh, pose_mesh=pose_mesh, schedules=schedules
        )
        d = _scored(d, reference, pose, ref_mesh, pose_mesh, landmarks, wks)
    chosen = _preferred(c, d)
    return chosen, (d if chosen is c else c)


def _check_mirrored(
    matched: list[Correspondence],
    rivals: list[Correspondence | None],
    others: list[int],
    kin: list[bool],
    spectra: list[Spectrum],
    poses: list[Mesh],
    reference: int,
    schedules: tuple,
    landmarks: GeodesicLandmarks,
    found: tuple[np.ndarray | None, list[np.ndarray], np.ndarray | None],
    runner: _Runner,
) -> tuple[list[Correspondence], list[Correspondence | None]]:
    """The descriptor map also for the poses (``kin``: of the reference's model) whose first
    map is a mirror image (:func:`~spectralpose.correspondence.map_orientation` below
    :data:`MIRRORED_BELOW`) that the reference's left/right symmetry cannot vouch for: none was
    found, or the reference has other near-symmetries too (``found``,
    :func:`~spectralpose.correspondence.near_symmetries`).

    A mirrored map is used through the reference's left/right symmetry. On a figure nearly the
    same front and back it may instead be the front/back mirror, as isometric and as
    confident (measured on the random-pose humanoid stand-in, the reference asymmetric in
    space and no left/right symmetry found: pose 3 matched on 0.30 at confidence 0.98, its
    descriptor map on 0.91 at 0.999); the descriptor map, direct by construction (its
    orientation term), is the independent check. Where the symmetry is known and the only one
    (the Sumner horse: half its first maps are mirrored) nothing is run.
    """
    lr, symmetries, _ = found
    if lr is not None and not symmetries:
        return matched, rivals
    todo = [
        j
        for j, c in enumerate(matched)
        if kin[j]
        and rivals[j] is None
        and map_orientation(poses[reference], poses[others[j]], c.match) < MIRRORED_BELOW
    ]
    if not todo:
        return matched, rivals
    log.info("checking %d mirrored maps against their descriptor maps", len(todo))
    tasks = [
        (matched[j], spectra[reference], spectra[others[j]], poses[reference], poses[others[j]])
        + (schedules, landmarks)
        for j in todo
    ]
    matched, rivals = list(matched), list(rivals)
    for j, (c, r) in zip(todo, runner.map(_against_descriptor_map, tasks), strict=True):
        matched[j], rivals[j] = c, r
    return matched, rivals


def _cap_contradicted(
    matched: list[Correspondence],
    rivals: list[Correspondence | None],
    others: list[int],
    poses: list[Mesh],
    lr: np.ndarray | None,
) -> list[Correspondence]:
    """A map chosen by its confidence over a rival whose descriptor error is lower (by
    :data:`DESCRIPTOR_MARGIN`) gets its confidence capped at ``1 − D/2``, ``D`` the fraction of
    vertices the two maps send apart (:func:`_disagreement`): the two criteria contradict
    each other, so one of the maps is wrong on at least ``D/2`` and nothing says which (the
    near-symmetries' rule, :func:`_refine_through_symmetries`, for a rival the confidence
    cannot rank). Applied to the first maps (a capped map is then repaired like any weak one)
    and again after the repairs, against the same rivals (a wider retry of the primate's pose
    3 found another front-to-back map as confident, which replaced the capped one).

    Measured (sign search against descriptor map, 57 poses of 13 development families and
    stand-ins): the random-pose primate stand-in's pose 3, matched front to back on 0.32 at
    confidence 0.975 (descriptor error 0.110) against a descriptor map on 0.84 at 0.763
    (0.080), disagreeing on 0.66: capped to 0.67 and flagged; its pose 4, right (0.93 at
    0.999) against a worse descriptor map (0.78 at 0.88) disagreeing on 0.24: capped to 0.88,
    not flagged; no map of the other families is capped below 0.85.
    """
    out = list(matched)
    for j, (c, r) in enumerate(zip(matched, rivals, strict=True)):
        if r is None or c.confidence - r.confidence < AMBIGUITY_MARGIN:
            continue
        if not r.descriptor_error < (1.0 - DESCRIPTOR_MARGIN) * c.descriptor_error:
            continue
        cap = 1.0 - _disagreement(poses[others[j]], c.match, r.match, lr) / 2
        if cap < c.confidence:
            log.info("pose %d: its map and the rival contradict on %.2f", others[j], 2 * (1 - cap))
            out[j] = replace(c, confidence=cap)
    return out


#: The descriptor map is computed for a pose whose sign-search map scores below this (a cost
#: cut: on the 11 Sumner horse poses 8 of 10 maps score above and skip it, ~2.5 s each). A
#: map scoring this high has at most ~2% of its vertices out of place, or is near-isometric
#: and wrong (a body matched front to back), which neither map's confidence sees.
DESCRIPTORS_BELOW = 0.98


def _scored(
    c: Correspondence,
    reference: Spectrum,
    pose: Spectrum,
    ref_mesh: Mesh,
    pose_mesh: Mesh,
    landmarks: GeodesicLandmarks,
    signatures: tuple[np.ndarray, np.ndarray],
) -> Correspondence:
    """The map with its confidence and its descriptor error (``signatures``: the two spectra's
    wave-kernel signatures, computed once for the maps of one pose)."""
    return replace(
        c,
        confidence=map_confidence(ref_mesh, pose_mesh, c.match, landmarks),
        descriptor_error=descriptor_error(reference, pose, c.match, signatures),
    )


def _preferred(current: Correspondence, other: Correspondence) -> Correspondence:
    """Of two maps of one pose, the more confident when their confidences lie at least
    :data:`AMBIGUITY_MARGIN` apart (the confidence's own error); closer, the confidence cannot
    rank them and the lower descriptor error
    (:func:`~spectralpose.correspondence.descriptor_error`) wins, by at least
    :data:`DESCRIPTOR_MARGIN` (the current map stays on a near-tie): wave-kernel signatures see
    the local shape a vertex lands on, which the confidence's geodesic distances miss (a paw
    on the wrong leg, a body front to back).

    Measured on the sign-search and descriptor maps of 27 poses (TOSCA cat, centaur, horse,
    the procedural humanoid and the random-pose humanoid and quadruped stand-ins; within
    0.05·√area): where the two maps' accuracies differ by more than 0.02, the lower
    descriptor error was the more accurate map's in 16 of 18 (17 with the margin: TOSCA cat
    pose 1's maps lie 0.7% apart), the higher confidence in 12
    (TOSCA cat pose 3: 0.837 matched at confidence 0.908 against 0.899 at 0.877; the
    humanoid's wave matched front to back, 0.26 at 0.89, against 0.86 at 0.88). Before, the
    descriptor map had to be more confident by ``ROUTE_MARGIN``."""
    gap = other.confidence - current.confidence
    if abs(gap) >= AMBIGUITY_MARGIN:
        return other if gap > 0 else current
    better = other.descriptor_error < (1.0 - DESCRIPTOR_MARGIN) * current.descriptor_error
    return other if better else current


#: The other map must carry the descriptors better by this fraction of the current map's
#: descriptor error to replace it (the relative counterpart of ``ROUTE_MARGIN``, the bar every
#: alternative map clears). Measured: the Sumner cat's near-ties (pose 1: 0.1527 against
#: 0.1524, 0.935 and 0.929 matched; pose 3: 1.5% apart, 0.973 and 0.982) then keep the sign
#: search's map; every decision listed in :func:`_preferred` that was right stays right. With
#: no margin the rig built from 8 of the Sumner cat's poses fitted its held-out pose 1 at 1.57%
#: of the diagonal instead of 1.42% (issue 12's bound: 1.5%).
DESCRIPTOR_MARGIN = 0.02


def _routed_match(
    via: Spectrum,
    pose: Spectrum,
    ref_mesh: Mesh,
    via_mesh: Mesh,
    pose_mesh: Mesh,
    first: np.ndarray,
    schedules: tuple,
    landmarks: GeodesicLandmarks,
) -> Correspondence:
    """The reference's map to a pose through another pose: ``first`` (reference → via) composed
    with a fresh map via → pose, scored as a map from the reference."""
    with threadpool_limits(1):
        c = spectral_correspondence(
            via, pose, reference_mesh=via_mesh, pose_mesh=pose_mesh, schedules=schedules
        )
        match = c.match[first]
        return replace(
            c,
            match=match,
            distortion=map_distortion(ref_mesh, pose_mesh, match),
            confidence=map_confidence(ref_mesh, pose_mesh, match, landmarks),
        )


def _rotated(spectrum: Spectrum, pairs: tuple[int, ...], angles: tuple[float, ...]) -> Spectrum:
    """The spectrum with each pair ``(i, i+1)`` of non-constant eigenvectors rotated."""
    v = spectrum.eigenvectors.copy()
    for i, t in zip(pairs, angles, strict=True):
        a, b = spectrum.n_zero + i, spectrum.n_zero + i + 1
        c, s = np.cos(t), np.sin(t)
        v[:, a] = c * spectrum.eigenvectors[:, a] - s * spectrum.eigenvectors[:, b]
        v[:, b] = s * spectrum.eigenvectors[:, a] + c * spectrum.eigenvectors[:, b]
    return replace(spectrum, eigenvectors=v)


def _near_degenerate_pairs(reference: Spectrum, pose: Spectrum, d: int) -> list[int]:
    """Non-overlapping pairs ``(i, i+1)`` among the first ``d`` non-constant eigenvalues lying
    within :data:`RETRY_PAIR_RTOL` of each other in either spectrum (at most two)."""
    pairs: list[int] = []
    for s in (reference, pose):
        lam = s.eigenvalues[s.n_zero : s.n_zero + d]
        for i in range(lam.size - 1):
            if lam[i + 1] - lam[i] < RETRY_PAIR_RTOL * lam[i + 1]:
                pairs.append(i)
    out: list[int] = []
    for i in sorted(set(pairs)):
        if not out or i > out[-1] + 1:
            out.append(i)
    return out[:2]


#: Two of the reference's first eigenvalues closer than this (relative) are one degenerate
#: eigenspace: a rotationally symmetric reference (measured: CraGL's cube and cylinder 0.0,
#: every other shared reference ≥ 0.023). Every pose then gets the retry's wider search:
#: measured, curvature-range AUC of CraGL's cube 0.69 → 0.81 (median over 10 vertex orders;
#: 0.75 in the 3 worst), rigid-fit residual 0.55 → 0.72; the cylinder 0.89 (unchanged), its
#: residual 0.81 → 0.88. The cube's spread comes from the sign search's 1000-vertex sample,
#: which decides between nearly tied patterns: all its 1538 vertices as that sample gave
#: 0.79–0.80 in every order, but other maps, on which the joints came out worse (0.5 / 0.4
#: instead of 0.6 / 0.6), so the sample size stayed.
DEGENERATE_RTOL = 0.005


def _has_degenerate_pair(spectrum: Spectrum, d: int) -> bool:
    lam = spectrum.eigenvalues[spectrum.n_zero : spectrum.n_zero + d]
    return bool(np.any(np.diff(lam) < DEGENERATE_RTOL * lam[1:]))


def _retry_failed_maps(
    matched: list[Correspondence],
    others: list[int],
    spectra: list[Spectrum],
    poses: list[Mesh],
    reference: int,
    schedules: tuple,
    symmetric: bool,
    runner: _Runner,
    landmarks: GeodesicLandmarks | None = None,
) -> list[Correspondence]:
    """Maps whose distortion is far above the median, or whose confidence is below
    :data:`REPAIR_BELOW`, get a wider initial search (measured: TOSCA cat pose 2, 0.60 of
    its vertices matched at confidence 0.845, is retried to 0.885 matched).

    The sign search fails when a pose mixes two eigenfunctions with close eigenvalues by a
    rotation that is not a quarter turn (measured: Sumner's cat-04). The retry searches one
    more eigenfunction and rotations of near-degenerate pairs; a retried map replaces the
    map when it is preferred (:func:`_preferred`, as the first maps were chosen: the lowest
    distortion would undo that choice on TOSCA cat pose 3, whose retried sign-search maps,
    0.837 matched, distort 0.79 against the descriptor map's 0.83 at 0.899 matched). On a
    rotationally symmetric reference (:func:`_has_degenerate_pair`) the median itself is
    unreliable (CraGL's cube: every pose's map partly wrong), so every pose is retried and
    the lowest distortion wins.
    """
    dist = np.array([c.distortion for c in matched])
    conf = np.array([c.confidence for c in matched])
    med = float(np.median(dist))
    far = dist > RETRY_DISTORTION * med if len(others) >= 3 else np.zeros(len(others), bool)
    bad = [j for j in range(len(others)) if symmetric or far[j] or conf[j] < REPAIR_BELOW]
    if not bad:
        return matched
    ref = spectra[reference]
    tasks, owner = [], []
    for j in bad:
        pose = spectra[others[j]]
        pairs = tuple(_near_degenerate_pairs(ref, pose, RETRY_D_INIT))
        grids = itertools.product(RETRY_ANGLES, repeat=len(pairs)) if pairs else [()]
        for angles in grids:
            tasks.append(
                (ref, pose, poses[reference], poses[others[j]], schedules)
                + (RETRY_D_INIT, pairs, tuple(angles), landmarks)
            )
            owner.append(j)
    log.info("retrying %d maps with %d wider searches", len(bad), len(tasks))
    out = list(matched)
    for j, (c, _) in zip(owner, runner.map(_match, tasks), strict=True):
        if symmetric:
            # the lowest distortion: measured on CraGL's cube (symmetric reference, every pose
            # retried) the highest confidence instead took its curvature-range AUC 0.79 -> 0.72
            if c.distortion < out[j].distortion:
                out[j] = c
        else:  # as the first maps were chosen: a descriptor map kept there stays unless
            # a retry is clearly more confident or, as confident, carries the descriptors better
            out[j] = _preferred(out[j], c)
    return out


def _repair_through_poses(
    matched: dict[int, Correspondence],
    spectra: list[Spectrum],
    poses: list[Mesh],
    reference: int,
    dna: np.ndarray,
    schedules: tuple,
    landmarks: GeodesicLandmarks,
    runner: _Runner,
) -> dict[int, Correspondence]:
    """The pose graph: a map below :data:`REPAIR_BELOW` is composed through well-matched poses.

    For each such pose, up to :data:`REPAIR_ROUTES` poses whose maps are trusted (confidence at
    least :data:`REPAIR_BELOW`), the nearest to it in Shape-DNA (a similar pose is easier to
    match), serve as intermediates: reference → intermediate → pose. The route of highest
    confidence wins (by more than :data:`ROUTE_MARGIN` over the direct map; the distortion
    of a composed map is not comparable with a direct one's). Repaired poses may serve in a
    second round.
    """
    out = dict(matched)
    tried: set[tuple[int, int]] = set()
    for _ in range(2):
        weak = [p for p, c in out.items() if c.confidence < REPAIR_BELOW]
        good = [p for p, c in out.items() if c.confidence >= REPAIR_BELOW]
        tasks, owner = [], []
        for p in weak:
            near = sorted((q for q in good if (q, p) not in tried), key=lambda q: dna[q, p])
            for q in near[:REPAIR_ROUTES]:
                tried.add((q, p))
                tasks.append(
                    (spectra[q], spectra[p], poses[reference], poses[q], poses[p])
                    + (out[q].match, schedules, landmarks)
                )
                owner.append(p)
        if not tasks:
            break
        log.info("repairing %d maps through %d routes", len(set(owner)), len(tasks))
        for p, c in zip(owner, runner.map(_routed_match, tasks), strict=True):
            if c.confidence > out[p].confidence + ROUTE_MARGIN:
                out[p] = c
    return out


def _for_polish(spectrum: Spectrum) -> Spectrum:
    """The eigenpairs :func:`_polished` reads."""
    return spectrum.truncated(min(spectrum.k, POLISH_K))


def _polished(
    reference: Spectrum,
    pose: Spectrum,
    ref_mesh: Mesh,
    pose_mesh: Mesh,
    c: Correspondence,
    landmarks: GeodesicLandmarks,
    k_start: int,
) -> Correspondence:
    """A pose's final map after :func:`~spectralpose.correspondence.polish_correspondence`,
    kept unless its :func:`~spectralpose.correspondence.map_confidence` falls by more than
    :data:`~spectralpose.correspondence.START_TIE`. Its confidence is the polished map's,
    but never above a cap the map carried (a rival's: the polish does not settle which of two
    maps is right)."""
    with threadpool_limits(1):
        m = polish_correspondence(reference, pose, c.match, pose_mesh=pose_mesh, k_start=k_start)
        if np.array_equal(m, c.match):
            return c
        before = map_confidence(ref_mesh, pose_mesh, c.match, landmarks)
        after = map_confidence(ref_mesh, pose_mesh, m, landmarks)
    if after < before - START_TIE:
        return c
    cap = c.confidence if c.confidence < before - 1e-9 else 1.0
    return replace(
        c,
        match=m,
        distortion=map_distortion(ref_mesh, pose_mesh, m),
        confidence=min(after, cap),
        descriptor_error=float("nan"),
    )


def _pool_worker_init(workers: int) -> None:
    """A pool worker's spectra share the cores with the other workers: cores // workers
    threads each (N workers on N cores keep one thread each). The poses' own spectra are
    pinned to :data:`SPECTRUM_THREADS`; this caps any other a task computes."""
    set_thread_budget(max(1, available_cores() // max(1, workers)))


def _near_symmetries(
    spectrum: Spectrum, mesh: Mesh, landmarks: GeodesicLandmarks
) -> tuple[np.ndarray | None, list[np.ndarray], np.ndarray]:
    with threadpool_limits(1):
        return _near_symmetry_maps(spectrum, mesh, landmarks)


#: Two maps of a pose whose confidences lie closer than this cannot be ranked by the
#: confidence: its mean absolute difference from the true fraction matched, over the 171
#: pipeline, permuted and weakened maps of 11 families of ``benchmarks/calibrate_confidence.py``
#: (before this stage existed), measured 0.099.
AMBIGUITY_MARGIN = 0.1


def _disagreement(pose_mesh: Mesh, a: np.ndarray, b: np.ndarray, lr: np.ndarray | None) -> float:
    """Fraction of reference vertices that two maps into ``pose_mesh`` send farther than
    0.05·√area apart, and (with the reference's left/right symmetry ``lr``) also farther than
    that from ``b``'s image of their mirror: as the accuracy figures count a match."""
    y, r = pose_mesh.vertices, 0.05 * np.sqrt(pose_mesh.area)
    d = np.linalg.norm(y[a] - y[b], axis=1)
    if lr is not None:
        d = np.minimum(d, np.linalg.norm(y[a] - y[b[lr]], axis=1))
    return float(np.mean(d >= r))


def _refined_from(
    reference: Spectrum,
    pose: Spectrum,
    ref_mesh: Mesh,
    pose_mesh: Mesh,
    start: np.ndarray,
    schedules: tuple,
    landmarks: GeodesicLandmarks,
) -> Correspondence:
    with threadpool_limits(1):
        c = refine_correspondence(
            reference, pose, start, reference_mesh=ref_mesh, pose_mesh=pose_mesh,
            schedules=schedules,
        )  # fmt: skip
        return replace(c, confidence=map_confidence(ref_mesh, pose_mesh, c.match, landmarks))


def _refine_through_symmetries(
    matched: dict[int, Correspondence],
    found: tuple[np.ndarray | None, list[np.ndarray], np.ndarray | None],
    spectra: list[Spectrum],
    poses: list[Mesh],
    reference: int,
    schedules: tuple,
    landmarks: GeodesicLandmarks,
    runner: _Runner,
) -> tuple[dict[int, Correspondence], dict[int, float]]:
    """Each map composed with each of the reference's near-symmetries (found only when it has
    more than its left/right one, :func:`~spectralpose.correspondence.near_symmetries`) and
    refined again from there (:func:`~spectralpose.correspondence.refine_correspondence`); the
    refined map replaces the map when its confidence is higher by more than
    :data:`ROUTE_MARGIN`.

    A figure nearly the same front and back (measured: the procedural humanoid, feet and nose
    forward) is often matched front to back: right everywhere but on the feet and the face,
    so its confidence stays high (0.90–0.95) while only ~0.27 of its vertices lie within
    0.05·√area (a thin limb's front lands on its back). Refined from the composed map, the
    right map sometimes wins (an earlier humanoid shape's wave: 0.258 → 0.979 matched), but on
    the final shape's wave and star the right maps (0.85 matched) scored 0.84–0.87, below the
    flipped ones: then only the cap below helps.
    No near-symmetry, or a rotationally symmetric reference (:func:`_has_degenerate_pair`:
    a tube, where every turn is as right and the wide retry already picks by distortion):
    nothing is run.

    When a refined map that disagrees with the chosen one on a fraction ``D`` of the vertices
    (:func:`_disagreement`) scores within :data:`AMBIGUITY_MARGIN` of it, the confidence
    cannot say which is right, and one of them is wrong on at least ``D/2``: the chosen map's
    confidence is lowered to ``1 − D/2`` (measured on the humanoid: its front-to-back maps,
    0.26–0.27 matched at 0.90–0.94, against refined rivals matched on 0.85 at 0.84–0.87).
    """
    lr, symmetries, _ = found
    caps: dict[int, float] = {}
    if not symmetries:
        return matched, caps
    tasks, owner = [], []
    for p, c in matched.items():
        for sym in symmetries:
            tasks.append(
                (spectra[reference], spectra[p], poses[reference], poses[p], c.match[sym])
                + (schedules, landmarks)
            )
            owner.append(p)
    log.info("refining %d maps through %d near-symmetries", len(matched), len(symmetries))
    out = dict(matched)
    rivals: dict[int, list[Correspondence]] = {p: [c] for p, c in matched.items()}
    for p, c in zip(owner, runner.map(_refined_from, tasks), strict=True):
        rivals[p].append(c)
        if c.confidence > out[p].confidence + ROUTE_MARGIN:
            out[p] = c
    for p, chosen in out.items():
        near = [
            _disagreement(poses[p], chosen.match, c.match, lr)
            for c in rivals[p]
            if c.confidence >= chosen.confidence - AMBIGUITY_MARGIN
        ]
        cap = 1.0 - max(near, default=0.0) / 2
        if cap < chosen.confidence:
            log.info("pose %d: a rival map as confident disagrees on %.2f", p, 2 * (1 - cap))
            out[p] = replace(chosen, confidence=cap)
            caps[p] = cap
    return out, caps


class _Runner:
    """Runs tasks in one process pool for the whole analysis (``jobs`` > 1) or in this process.

    One pool serves the spectra, the matches and the retries: a pose's match is submitted as
    soon as its spectrum and the reference's are in, so no worker idles between the stages
    and the workers start once. (The stage timings then overlap: "spectra_curvature" ends with
    the last spectrum, while the first matches are already running.)
    """

    def __init__(self, jobs: int, n_tasks: int) -> None:
        workers = min(jobs, n_tasks)
        self.pool = (
            ProcessPoolExecutor(
                max_workers=workers, initializer=_pool_worker_init, initargs=(workers,)
            )
            if workers > 1
            else None
        )

    @property
    def parallel(self) -> bool:
        return self.pool is not None

    def submit(self, fn, *args) -> Future:
        if self.pool is not None:
            return self.pool.submit(fn, *args)
        future: Future = Future()
        future.set_result(fn(*args))
        return future

    def map(self, fn, args: list[tuple]) -> list:
        return [f.result() for f in [self.submit(fn, *a) for a in args]]

    def __enter__(self) -> _Runner:
        return self

    def __exit__(self, *exc) -> None:
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)


def _matched_positions(
    meshes: list[Mesh], correspondence: list[np.ndarray], scale: list[float]
) -> list[np.ndarray]:
    """Each pose's vertices at the reference's matches, divided by the pose's relative size."""
    return [m.vertices[c] / s for m, c, s in zip(meshes, correspondence, scale, strict=True)]


def _for_matching(spectrum: Spectrum, schedules: tuple) -> Spectrum:
    """The eigenpairs a match reads (the largest schedule's), so that less is sent to a worker."""
    return spectrum.truncated(min(spectrum.k, spectrum.n_zero + max(k for k, _ in schedules) + 1))


def analyze_poses(
    meshes: Sequence[Mesh],
    *,
    reference: int = 0,
    schedules: tuple[tuple[int, int], ...] = DEFAULT_SCHEDULES,
    k_smooth: int | None = 130,
    curvature_smoothing: Smoothing = "heat",
    signal: Signal = "curvature_range",
    threshold: float | None = None,
    min_part_fraction: float = 0.01,
    neighbourhood: int = 24,
    jobs: int | None = None,
    names: Sequence[str] | None = None,
    on_bad_map: OnBadMap = "warn",
    descriptors: bool = True,
) -> PoseAnalysis:
    """Which parts of a model are rigid and which bend, from unregistered poses.

    Parameters
    ----------
    meshes : sequence of Mesh
        2 or more poses of one model; any triangulations, vertex counts and scales.
    reference : int
        Index of the pose on which the per-vertex results live.
    schedules : tuple of (k_final, step)
        Correspondence refinement schedules (see :func:`spectral_correspondence`).
    k_smooth : int or None
        Low-pass of the mean curvature (paper default 130; None: unsmoothed).
    curvature_smoothing : {"heat", "scalar"}
        ``"heat"`` diffuses the mean-curvature normal and the normal before projecting them,
        ``"scalar"`` low-passes the projected ``H`` (the paper read literally); see
        :func:`~spectralpose.curvature.smoothed_mean_curvature`. Measured through the
        registration-free maps, ``"heat"`` / ``"scalar"``: Spearman vs the oracle range on
        Sumner's horse 0.88 / 0.74, its decimated poses 0.80 / 0.51; CraGL AUC cheburashka
        0.60 / 0.57, cube 0.63 / 0.49, cylinder 0.90 / 0.88 (``"scalar"`` figures measured with
        the previous release's maps; see :data:`~spectralpose.curvature.HEAT_TIME`). With the
        symmetric reference's wide search (:data:`DEGENERATE_RTOL`) ``"heat"`` gives the cube
        0.81 and the cylinder 0.89.
    signal : {"curvature_range", "rigidity_residual"}
        Which articulation signal classifies the vertices (both are always computed). The
        paper's curvature range is the default: measured through the registration-free
        correspondence it separated CraGL's articulated vertices at least as well as the
        rigid-fit residual on two of three rigs (see the README); with the *true*
        correspondence the residual is far stronger (AUC 0.90–0.99).
    threshold : float, optional
        Override of the automatic (Otsu, area-weighted) threshold on ``signal``.
    min_part_fraction : float
        Islands below this fraction of the area are merged (see :func:`segment_parts`).
    neighbourhood : int
        Vertices per neighbourhood of the rigid-fit residual.
    jobs : int, optional
        Worker processes for the per-pose spectra and matches (default: CPU count, max 4).
        One pool serves both: each pose's match starts as soon as its spectrum is in.
    names : sequence of str, optional
        How warnings name each pose (e.g. its file); default: the mesh's ``name`` (the file's
        stem for :func:`~spectralpose.mesh.io.load_mesh`) and its index, ``"horse-01
        (meshes[1])"``.
    on_bad_map : {"warn", "drop", "raise"}
        What happens to a pose whose map confidence (:attr:`PoseAnalysis.map_confidence`)
        stays below :data:`MAP_CONFIDENCE_FLAG` after the repairs (a wider initial search,
        then routes through other poses): ``"warn"`` keeps it with a
        :class:`MapQualityWarning` naming it; ``"drop"`` also leaves it out of the per-vertex
        statistics (curvature range, rigid-fit residual; :attr:`PoseAnalysis.excluded`);
        ``"raise"`` raises :class:`MapQualityError`.
    descriptors : bool
        Also compute each pose's descriptor-initialised map
        (:func:`~spectralpose.correspondence.descriptor_correspondence`: wave-kernel
        descriptors, a functional map, ZoomOut) next to the sign search's, and keep the more
        confident of the two. It holds where the sign search breaks (a reference whose first
        eigenfunctions do not agree with the pose's up to sign and neighbour swaps). A pose
        that Shape-DNA calls another model (:class:`DifferentModelWarning`) gets neither
        this map nor the refinements through the reference's near-symmetries: both assume
        near-isometric poses.

    Returns
    -------
    PoseAnalysis

    Warns
    -----
    MeshQualityWarning
        A pose has several components (the largest is analysed).
    DifferentModelWarning
        A pose's Shape-DNA is far from the reference's: probably not the same model.
    MapQualityWarning
        A pose's map confidence stays below :data:`MAP_CONFIDENCE_FLAG`.

    Raises
    ------
    MapQualityError
        With ``on_bad_map="raise"``, a pose's map confidence stays below the flag; with
        ``"drop"``, when every other pose is dropped.
    """
    if isinstance(meshes, Mesh) or len(meshes) < 2:
        raise ValueError("meshes: pass at least two poses (a sequence of Mesh)")
    n_poses = len(meshes)
    if not -n_poses <= reference < n_poses:
        raise ValueError(f"reference: index {reference} out of range for {n_poses} poses")
    reference %= n_poses
    check_choice("signal", signal, SIGNALS)
    jobs = int(jobs) if jobs else min(4, os.cpu_count() or 1)
    schedules = tuple((int(k), int(st)) for k, st in schedules)
    check_choice("curvature_smoothing", curvature_smoothing, SMOOTHINGS)
    check_choice("on_bad_map", on_bad_map, ON_BAD_MAP)
    params = AnalysisParameters(
        reference,
        schedules,
        k_smooth,
        curvature_smoothing,
        signal,
        threshold,
        min_part_fraction,
        neighbourhood,
        jobs,
        on_bad_map,
        bool(descriptors),
    )
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    labels = _pose_labels(meshes, names)
    poses = [_prepare(m, i, labels[i]) for i, m in enumerate(meshes)]
    k = max(max(k for k, _ in schedules), k_smooth or 0, 11)
    small = min(m.n_vertices for m in poses)
    if k >= small:
        raise ValueError(
            f"schedules/k_smooth: {k} eigenpairs need more vertices than the smallest pose has "
            f"({small}); lower them"
        )
    k = max(k, min(POLISH_K, small - 1))  # the polish's basis, where the poses allow it
    others = [p for p in range(n_poses) if p != reference]
    with _Runner(jobs, n_poses) as runner:
        # the reference's spectrum first: every match needs it
        order = [reference, *others]
        pending = {
            runner.submit(_spectrum_and_curvature, poses[i], k, k_smooth, curvature_smoothing): i
            for i in order
        }
        results: list = [None] * n_poses
        heads: list = [None] * n_poses  # the eigenpairs a match reads
        match_futures: dict[int, Future] = {}
        symmetry_future: list[Future] = []
        with threadpool_limits(1):  # while the workers solve the first spectra
            landmarks = geodesic_landmarks(poses[reference])

        # Poses that Shape-DNA says are another model get neither the descriptor map nor the
        # refinements through the reference's near-symmetries: both rest on the poses being
        # near-isometric (wave-kernel descriptors and self-maps are isometry invariants), and
        # measured on SHREC07's human class (10 different models) the descriptor maps changed
        # no confidence at 1.6x the class's analysis time. Poses of one model stay below
        # DIFFERENT_MODEL_RTOL, so their analysis is unchanged.
        same_model: dict[int, bool] = {}

        def submit_ready_matches() -> None:
            if heads[reference] is None:
                return
            for p in others:
                if heads[p] is not None and p not in same_model:
                    same_model[p] = (
                        _relative_dna_distance(results[reference][0], results[p][0])
                        <= DIFFERENT_MODEL_RTOL
                    )
            if not symmetry_future and any(same_model.values()):
                if _has_degenerate_pair(heads[reference], RETRY_D_INIT):
                    # a continuous symmetry (a tube): every turn is as right, none to search
                    done: Future = Future()
                    done.set_result((None, [], None))
                    symmetry_future.append(done)
                else:
                    symmetry_future.append(
                        runner.submit(
                            _near_symmetries, heads[reference], poses[reference], landmarks
                        )
                    )
            for p in others:
                if heads[p] is not None and p not in match_futures:
                    match_futures[p] = runner.submit(
                        _match,
                        heads[reference],
                        heads[p],
                        poses[reference],
                        poses[p],
                        schedules,
                        4,
                        (),
                        (),
                        landmarks,
                        descriptors and same_model[p],
                    )

        for future in as_completed(pending):
            done = pending[future]
            results[done] = future.result()
            heads[done] = _for_matching(results[done][0], schedules)
            if runner.parallel:  # in this process a match would run now: keep the stages apart
                submit_ready_matches()
        spectra = [r[0] for r in results]
        timings["spectra_curvature"] = time.perf_counter() - t0
        t1 = time.perf_counter()
        submit_ready_matches()
        first = [match_futures[p].result() for p in others]
        matched = [c for c, _ in first]
        rivals: list[Correspondence | None] = [r for _, r in first]
        found: tuple[np.ndarray | None, list[np.ndarray], np.ndarray | None] = (
            symmetry_future[0].result() if symmetry_future else (None, [], None)
        )
        if descriptors and not _has_degenerate_pair(heads[reference], RETRY_D_INIT):
            matched, rivals = _check_mirrored(
                matched,
                rivals,
                others,
                [same_model[p] for p in others],
                heads,
                poses,
                reference,
                schedules,
                landmarks,
                found,
                runner,
            )
        matched = _cap_contradicted(matched, rivals, others, poses, found[0])
        matched = _retry_failed_maps(
            matched,
            others,
            heads,
            poses,
            reference,
            schedules,
            _has_degenerate_pair(heads[reference], RETRY_D_INIT),
            runner,
            landmarks,
        )
        dnas = [shape_dna(s, 10, normalization="area") for s in spectra]
        pairwise = np.array([[shape_dna_distance(a, b) for b in dnas] for a in dnas])
        repaired = _repair_through_poses(
            dict(zip(others, matched, strict=True)),
            heads,
            poses,
            reference,
            pairwise,
            schedules,
            landmarks,
            runner,
        )
        kin = {p: c for p, c in repaired.items() if same_model[p]}
        kin, caps = _refine_through_symmetries(
            kin,
            found,
            heads,
            poses,
            reference,
            schedules,
            landmarks,
            runner,
        )
        repaired.update(kin)
        # the repairs may have replaced a capped map by another as contradicted: cap it again
        matched = _cap_contradicted([repaired[p] for p in others], rivals, others, poses, found[0])
        k_start = max(k for k, _ in schedules)
        ref_polish = _for_polish(spectra[reference])
        polish = [
            (ref_polish, _for_polish(spectra[p]), poses[reference], poses[p])
            + (c, landmarks, k_start)
            for p, c in zip(others, matched, strict=True)
        ]
        matched = runner.map(_polished, polish)
    ref_spec = spectra[reference]
    norm = shape_dna_distance(dnas[reference], np.zeros_like(dnas[reference]))
    dna_dist = pairwise[reference] / norm
    for i in np.flatnonzero(dna_dist > DIFFERENT_MODEL_RTOL):
        warnings.warn(
            f"{labels[i]}: Shape-DNA differs from the reference's by {dna_dist[i]:.2f} (relative;"
            f" poses of one model stay below {DIFFERENT_MODEL_RTOL}); probably a different "
            "model: the analysis is unlikely to mean anything",
            DifferentModelWarning,
            stacklevel=2,
        )

    distortion = np.zeros(n_poses)
    confidence = np.ones(n_poses)
    correspondence: list[np.ndarray] = [np.empty(0, dtype=np.int64)] * n_poses
    correspondence[reference] = np.arange(poses[reference].n_vertices, dtype=np.int64)
    for p, c in zip(others, matched, strict=True):
        correspondence[p] = c.match
        distortion[p] = c.distortion
        confidence[p] = c.confidence
    # Mirror images: an intrinsically symmetric model may be matched to its mirror image,
    # which moves every per-vertex signal to the other side of an asymmetric pose. Detect
    # orientation-reversing maps and compose them with the reference's own symmetry.
    orientation = np.ones(n_poses)
    for p in others:
        orientation[p] = map_orientation(poses[reference], poses[p], correspondence[p])
    mirrored = [p for p in others if orientation[p] < MIRRORED_BELOW]
    if mirrored:
        with threadpool_limits(1):  # the near-symmetry search's first self-map, when it ran
            sym, sym_conf = _scored_symmetry(ref_spec, poses[reference], landmarks, found[2])
        if sym is not None:
            for p in mirrored:
                composed = correspondence[p][sym]
                if sym_conf >= 0.99:  # an isometry: the confidence stays
                    correspondence[p] = composed
                    orientation[p] = map_orientation(poses[reference], poses[p], composed)
                    continue
                with threadpool_limits(1):
                    score = map_confidence(poses[reference], poses[p], composed, landmarks)
                if score >= confidence[p] - 0.05:  # the symmetry is itself approximate
                    correspondence[p], confidence[p] = composed, min(score, caps.get(p, 1.0))
                    orientation[p] = map_orientation(poses[reference], poses[p], composed)
    flagged = [p for p in others if confidence[p] < MAP_CONFIDENCE_FLAG]
    if on_bad_map == "drop" and len(flagged) == len(others):
        raise MapQualityError(
            f"meshes: every pose but the reference has an unreliable map (confidence "
            f"{np.round(confidence, 2).tolist()}); nothing is left to analyse; check that the "
            "poses are of one model, or pass on_bad_map='warn'"
        )
    excluded = np.zeros(n_poses, dtype=bool)
    for p in flagged:
        what = (
            f"{labels[p]}: its map to the reference stays unreliable after the repairs "
            f"(confidence {confidence[p]:.2f}, flagged below {MAP_CONFIDENCE_FLAG})"
        )
        if on_bad_map == "raise":
            raise MapQualityError(
                f"{what}; pass on_bad_map='drop' to leave it out, or remove the pose"
            )
        if on_bad_map == "drop":
            excluded[p] = True
        warnings.warn(
            f"{what}; "
            + (
                "it is left out of the per-vertex statistics"
                if on_bad_map == "drop"
                else "its per-vertex signals may be wrong (on_bad_map='drop' leaves it out)"
            ),
            MapQualityWarning,
            stacklevel=2,
        )
    kept = [p for p in range(n_poses) if not excluded[p]]
    timings["correspondence"] = time.perf_counter() - t1

    t2 = time.perf_counter()
    scale = [np.sqrt(s.area / ref_spec.area) for s in spectra]  # size of pose p / reference
    curv = [r[1] * scale[p] for p, r in enumerate(results)]
    carried = np.stack([curv[p][correspondence[p]] for p in kept])
    cmin, cmax = carried.min(axis=0), carried.max(axis=0)
    ref_mesh = poses[reference]
    positions = _matched_positions(poses, correspondence, scale)
    positions = [positions[p] for p in kept if p != reference]
    with threadpool_limits(1):  # deterministic whatever the BLAS thread count
        residual = rigid_fit_residuals(ref_mesh, positions, size=neighbourhood).max(axis=0)
    sig = residual if signal == "rigidity_residual" else cmax - cmin
    thr = otsu_threshold(sig, weights=ref_spec.mass) if threshold is None else float(threshold)
    parts, art = segment_parts(
        ref_mesh, sig > thr, ref_spec.mass, min_part_fraction=min_part_fraction
    )
    timings["classification"] = time.perf_counter() - t2
    timings["total"] = time.perf_counter() - t0
    return PoseAnalysis(
        meshes=poses,
        correspondence=correspondence,
        mean_curvature=curv,
        curvature_min=cmin,
        curvature_max=cmax,
        curvature_range=cmax - cmin,
        rigidity_residual=residual,
        articulated=art,
        parts=parts,
        threshold=thr,
        shape_dna_distance=dna_dist,
        orientation=orientation,
        map_distortion=distortion,
        map_confidence=confidence,
        excluded=excluded,
        parameters=params,
        timings=timings,
        spectra=spectra,
    )
