"""The pipeline of one model (or one file), stage by stage, into a result folder.

:func:`analyze_files` runs the stages on the poses of one model (load, pose analysis, spectra
and Shape-DNA, skeleton, joints, figures, report) or on one file alone (spectrum, Shape-DNA,
skeleton) and writes a result folder; each stage is a function of its own below.
:func:`spectralpose.batch.run_batch` runs it on every item of a folder.

Result folder (``spectralpose analyze -o OUT`` and ``OUT/items/<id>/`` of a batch)::

    result.json             the document below; written last: its presence marks a complete run
    index.html              the report (relative links only; opens from disk)
    analysis.npz            PoseAnalysis.save (models only)
    spectra/<pose>.npz      Spectrum.save of every pose (k = parameters.k)
    skeleton.npz .json .obj Skeleton.save / to_json / to_obj polyline, on the reference pose
    joints.npz .json .obj   Joints of the skeleton (bending peaks for models)
    bones.npy               (n_ref,) int64: the bone (row of Joints.bones) carrying each vertex
                            of the reference pose, -1 where none (Joints.bone_of_vertex)
    meshes/pose<p>_range.ply, pose<p>_parts.ply
                            every pose coloured by the curvature range (the rigidity map, carried
                            through the correspondence) and by rigid part (models only)
    figures/*.png           eigenfunctions.png (Fig. 2), curvature.png (Fig. 4),
                            rigidity_residual.png, parts.png (Fig. 8), skeleton.png (Figs. 7/9)

``result.json`` (:class:`~spectralpose.pipeline.result.ResultDocument`, schema
``RESULT_SCHEMA``) holds: ``schema``, ``kind`` ("model" or "single"),
``status`` ("ok"), ``created`` (UTC ISO time), ``versions`` (spectralpose, python, numpy, scipy,
igl), ``parameters`` (:class:`BatchParameters` as a dict), ``params_hash`` (SHA-256 over the
parameters, the spectralpose version and the inputs' content hashes; ``--resume`` compares it),
``inputs`` (path, name, size, blake2b, n_vertices, n_faces per pose), ``timings`` (seconds per
stage and ``total``), ``summary`` (see :func:`analyze_files`), ``shape_dna`` (``n``, ``names``,
``lambda1`` and ``area`` rows), ``files`` (relative paths of every output), ``warnings`` (strings)
and ``failed_inputs`` (files of a batch model that could not be read and were left out).
"""

from __future__ import annotations

import datetime
import hashlib
import json
import logging
import os
import platform
import re
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._files import dumps, file_digest, save_atomic, write_text_atomic
from ..errors import SpectralPoseError
from ..mesh.gate import Mesh
from ..pose.analysis import MAP_CONFIDENCE_FLAG
from ..skeleton.extract import Skeleton
from ..skeleton.joints import Joints
from ..spectral.spectrum import Spectrum
from .parameters import BatchParameters
from .result import RESULT_SCHEMA, ResultDocument
from .scores import segmentation_scores

__all__ = [
    "Progress",
    "analyze_files",
    "analyze_steps",
    "error_info",
    "params_hash",
    "safe_id",
    "utc_now",
    "versions",
]

log = logging.getLogger(__name__)


Progress = Callable[[str], None]


def versions() -> dict[str, str]:
    """Versions of spectralpose and the numerical libraries it runs on."""
    from importlib.metadata import PackageNotFoundError, version

    import scipy

    from .. import __version__

    out = {
        "spectralpose": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
    }
    for dist in ("libigl", "cholespy"):
        try:
            out["igl" if dist == "libigl" else dist] = version(dist)
        except PackageNotFoundError:
            out["igl" if dist == "libigl" else dist] = "missing"
    return out


def params_hash(parameters: BatchParameters, digests: Sequence[str], kind: str) -> str:
    """The identity of an item's results: parameters, version and input contents."""
    from .. import __version__

    payload = json.dumps(
        {
            "parameters": parameters.to_json(),
            "spectralpose": __version__,
            "kind": kind,
            "inputs": list(digests),
        },
        sort_keys=True,
    )
    return hashlib.sha256(payload.encode()).hexdigest()


def utc_now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def safe_id(text: str) -> str:
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._") or "item"
    return s[:120]


def _unique_names(paths: Sequence[str]) -> list[str]:
    stems = [Path(p).stem for p in paths]
    if len(set(stems)) == len(stems):
        return [safe_id(s) for s in stems]
    return [f"{i}_{safe_id(s)}" for i, s in enumerate(stems)]


def error_info(exc: BaseException) -> dict[str, str]:
    text = " ".join(str(exc).split())
    message = text or repr(exc)
    notes = getattr(exc, "__notes__", None)
    if notes:
        message += f" ({'; '.join(notes)})"
    return {"type": type(exc).__name__, "message": message}


class _Steps:
    def __init__(self, progress: Progress | None) -> None:
        self.progress = progress
        self.timings: dict[str, float] = {}
        self._t = time.perf_counter()
        self._name: str | None = None

    def __call__(self, name: str) -> None:
        self.done()
        self._name = name
        if self.progress is not None:
            self.progress(name)

    def done(self) -> None:
        now = time.perf_counter()
        if self._name is not None:
            self.timings[self._name] = self.timings.get(self._name, 0.0) + now - self._t
        self._t = now
        self._name = None


def analyze_steps(n_files: int, *, figures: bool = True, rig: bool = True) -> list[str]:
    """The stage names :func:`analyze_files` reports through ``progress``, in order."""
    steps = ["load"]
    if n_files >= 2:
        steps.append("pose analysis")  # its spectra are reused by the next stage
    steps += ["spectra", "skeleton", "joints"]
    if rig and n_files >= 2:
        steps.append("rig")
    if figures:
        steps.append("figures")
    steps.append("report")
    return steps


def analyze_files(
    paths: Sequence[str | Path],
    out: str | Path,
    *,
    parameters: BatchParameters | None = None,
    jobs: int | None = 1,
    progress: Progress | None = None,
    segmentations: Sequence[Sequence[str]] = (),
    label: str | None = None,
    digests: Sequence[str] | None = None,
    skip_bad: bool = False,
    same_model: bool = True,
) -> dict[str, Any]:
    """Run the whole pipeline on the poses of one model (or on one file) and write ``out``.

    Two or more files: spectra and Shape-DNA of every pose, :func:`analyze_poses` (rigidity
    map, parts), the skeleton of the reference pose and its joints (peaks of the skeleton's
    bending across the poses, :func:`~spectralpose.skeleton.joints.skeleton_bending`). One file: its
    spectrum, Shape-DNA and skeleton (joints from the skeleton alone). Pictures, coloured PLYs
    and ``index.html`` follow unless ``parameters.figures`` is False. ``result.json`` is
    written last.

    Parameters
    ----------
    paths : sequence of str or Path
        Mesh files (OBJ/OFF/PLY); the poses of one model, reference at ``parameters.reference``.
    out : str or Path
        Result folder (created; files of the same names are replaced).
    parameters : BatchParameters, optional
    jobs : int or None, default 1
        Worker processes inside :func:`analyze_poses` (None: its default).
    progress : callable, optional
        Called with each stage name of :func:`analyze_steps` as it starts.
    segmentations : sequence of sequence of str
        Ground-truth face segmentations per pose (Princeton ``.seg``), scored when given.
    label : str, optional
        Class label recorded in the document.
    digests : sequence of str, optional
        The inputs' :func:`file_digest` (computed when missing).
    skip_bad : bool, default False
        A file that cannot be read is left out (listed in ``failed_inputs`` with its error)
        and the others are analysed (one left: as a single file); by default it raises.
    same_model : bool, default True
        The files are poses of one model: with ``--up auto`` a pose whose up only the longest
        axis decides takes the four-legs direction of the other poses. False (different models
        grouped, e.g. a SHREC07 class): each file's up is decided alone.

    Returns
    -------
    dict
        The ``result.json`` document (module docstring). ``summary`` holds ``n_poses``,
        ``reference``, ``n_vertices``, and for models ``signal``, ``threshold``, ``n_parts``,
        ``articulated_fraction`` (share of the reference's *area*; ``articulated_vertex_fraction``
        is the share of its vertices), ``part_area_fractions`` (area share of each rigid part,
        the parts legend's numbers), ``orientation`` (per pose: ``up``, ``rule``, ``detail``,
        with figures), ``shape_dna_distance`` (relative, per pose), ``map_confidence`` (per pose,
        0 to 1, the reference 1; below ``map_flag`` the map is flagged), ``excluded`` (per pose,
        left out of the rigidity statistics), ``segmentation``
        (or null); for both ``skeleton`` (``n_nodes``, ``n_ends``, ``n_branches``,
        ``n_cycles``) and ``joints`` (``n_joints``, ``n_bones``, ``method``, ``signal``) or
        null when no skeleton could be built (the reason is in ``warnings``).

    Raises
    ------
    MeshFileError, InvalidMeshError, OSError
        When a file cannot be read or fails the mesh gate.
    ValueError, SpectralPoseError
        When the analysis cannot run (too few vertices for the parameters, ...).
    """
    from threadpoolctl import threadpool_limits

    params = parameters or BatchParameters()
    sources: list[str] = [str(p) for p in paths]
    if not sources:
        raise ValueError("paths: no mesh file given")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    n = len(sources)
    if n >= 2 and not -n <= params.reference < n:
        raise ValueError(f"reference: index {params.reference} out of range for {n} poses")
    steps = _Steps(progress)
    t_start = time.perf_counter()

    # one BLAS thread: the dense work here is small blocks (k ≤ a few hundred), where threaded
    # BLAS only spins; measured 2.0 s → 0.05 s for laplace_spectrum(k=40) at 2.4k vertices on a
    # loaded 2-core machine. Parallelism comes from processes (jobs) instead.
    with warnings.catch_warnings(record=True) as record, threadpool_limits(1):
        warnings.simplefilter("always")
        steps("load")
        inputs = load_inputs(
            sources,
            params.reference % n if n >= 2 else 0,
            digests=digests,
            segmentations=segmentations,
            skip_bad=skip_bad,
        )
        k_need = max(params.k, params.n_dna)
        small = min(m.n_vertices for m in inputs.meshes)
        if k_need >= small:
            smallest = inputs.sources[[m.n_vertices for m in inputs.meshes].index(small)]
            raise ValueError(
                f"k: {k_need} eigenpairs need more vertices than {smallest} has ({small}); "
                "lower --k"
            )
        analysis = None
        if inputs.n >= 2:
            steps("pose analysis")
            analysis = pose_analysis_stage(inputs, params, jobs=jobs)
        steps("spectra")
        spectra = spectra_stage(inputs, analysis, k_need)
        files: dict[str, Any] = {"spectra": save_spectra(out, inputs.names, spectra)}
        summary: dict[str, Any] = {
            "n_poses": inputs.n,
            "reference": inputs.reference,
            "reference_name": inputs.names[inputs.reference],
            "n_vertices": [m.n_vertices for m in inputs.meshes],
        }
        if analysis is not None:
            analysis.save(out / "analysis.npz")
            files["analysis"] = "analysis.npz"
            summary.update(analysis_summary(analysis, spectra[inputs.reference], inputs))

        steps("skeleton")
        ref_mesh = inputs.meshes[inputs.reference] if analysis is None else analysis.reference
        skel = skeleton_stage(ref_mesh, spectra[inputs.reference], inputs.sources[inputs.reference])
        summary["skeleton"] = None
        if skel is not None:
            files["skeleton"], summary["skeleton"] = save_skeleton(out, skel)
        steps("joints")
        joints = joints_stage(skel, analysis)
        summary["joints"] = None
        if joints is not None:
            assert skel is not None
            files["joints"], summary["joints"] = save_joints(out, joints, skel)
        if params.rig and analysis is not None and joints is not None:
            from .rig import item_rig_stage

            steps("rig")
            rig_files = item_rig_stage(out, analysis, skel, joints, params, inputs, summary)
            if rig_files is not None:
                files["rig"] = rig_files

        if params.figures:
            from ..viz import report

            steps("figures")
            drawn = inputs.meshes if analysis is None else analysis.meshes
            ups = report.orientations(drawn, inputs.sources, params.up, shared=same_model)
            summary["orientation"] = [
                {"name": nm, **u.to_json()} for nm, u in zip(inputs.names, ups, strict=True)
            ]
            files["figures"], files["meshes"] = report.write_figures(
                out,
                meshes=drawn,
                names=inputs.names,
                spectra=spectra,
                analysis=analysis,
                skeleton=skel,
                joints=joints,
                eigenfunctions=params.eigenfunctions,
                up=[u.up for u in ups],
            )
        caught = [f"{type(w.message).__name__}: {w.message}" for w in record]

    steps("report")
    files["report"] = "index.html"
    files["result"] = "result.json"
    document = result_document(params, inputs, spectra, summary, files, caught, label)
    from ..viz import report

    document.timings = {**steps.timings, "total": time.perf_counter() - t_start}
    report.write_item_report(out, document.to_json())
    steps.done()
    document.timings = {**steps.timings, "total": time.perf_counter() - t_start}
    doc = document.to_json()
    write_text_atomic(out / "result.json", dumps(doc))
    return doc


# --- the stages ---------------------------------------------------------------------------------
@dataclass
class Inputs:
    """The poses of one run after loading: what was read, what was left out, the reference."""

    sources: list[str]
    names: list[str]
    digests: list[str]
    all_digests: list[str]
    loaded: list[Mesh]
    meshes: list[Mesh]
    reference: int
    segmentations: Sequence[Sequence[str]]
    failed_inputs: list[dict[str, str]]
    records: list[dict[str, Any]]

    @property
    def n(self) -> int:
        return len(self.sources)


def load_inputs(
    sources: Sequence[str],
    reference: int,
    *,
    digests: Sequence[str] | None = None,
    segmentations: Sequence[Sequence[str]] = (),
    skip_bad: bool = False,
) -> Inputs:
    """Read every mesh file (the gate checks it) and keep its largest component.

    With ``skip_bad`` (and 2+ files), a file that cannot be read is left out and listed in
    ``failed_inputs``; the reference moves to the first readable pose if it was the one.
    """
    from ..mesh.io import load_mesh

    sources = list(sources)
    n = len(sources)
    names = _unique_names(sources)
    ref = reference
    digests = list(digests) if digests is not None else [file_digest(p) for p in sources]
    all_digests = list(digests)
    failed_inputs: list[dict[str, str]] = []
    loaded: list[Any] = []
    for i, p in enumerate(sources):
        try:
            loaded.append(load_mesh(p, name=names[i]))
        except Exception as exc:
            if not skip_bad or n < 2:
                raise
            failed_inputs.append({"path": p, **error_info(exc)})
            loaded.append(None)
    if failed_inputs:
        good = [i for i, m in enumerate(loaded) if m is not None]
        if not good:
            reasons = "; ".join(f"{f['type']}: {f['message']}" for f in failed_inputs)
            raise ValueError(f"paths: none of the {n} files could be read ({reasons})")
        if ref not in good:
            warnings.warn(
                f"reference: {sources[ref]} could not be read; {sources[good[0]]} is the "
                "reference instead",
                stacklevel=1,
            )
            ref = good[0]
        ref = good.index(ref)
        sources = [sources[i] for i in good]
        names = [names[i] for i in good]
        digests = [digests[i] for i in good]
        if segmentations:
            segmentations = [segmentations[i] for i in good]
        loaded = [loaded[i] for i in good]
        if len(sources) < 2:
            ref = 0
            warnings.warn(
                f"pose analysis: skipped: {sources[0]} is the only one of the {n} files that "
                "could be read, and the rigidity analysis needs 2 or more poses of one model; "
                "analysed as a single file (spectrum, Shape-DNA, skeleton)",
                stacklevel=1,
            )
    meshes = [m.main_component(what=sources[i]) for i, m in enumerate(loaded)]
    records = [
        {
            "path": p,
            "name": names[i],
            "size": os.path.getsize(p),
            "blake2b": digests[i],
            "n_vertices": loaded[i].n_vertices,
            "n_faces": loaded[i].n_faces,
            "n_vertices_analysed": meshes[i].n_vertices,
        }
        for i, p in enumerate(sources)
    ]
    return Inputs(
        sources,
        names,
        digests,
        all_digests,
        loaded,
        meshes,
        ref,
        segmentations,
        failed_inputs,
        records,
    )


def pose_analysis_stage(inputs: Inputs, params: BatchParameters, *, jobs: int | None) -> Any:
    """:func:`~spectralpose.pose.analysis.analyze_poses` of the poses (2+)."""
    from ..pose.analysis import analyze_poses

    return analyze_poses(
        inputs.meshes,
        reference=inputs.reference,
        k_smooth=params.k_smooth,
        curvature_smoothing=params.curvature_smoothing,
        signal=params.signal,
        jobs=jobs,
        names=inputs.sources,
    )


def spectra_stage(inputs: Inputs, analysis: Any, k: int) -> list[Spectrum]:
    """``k`` eigenpairs of every pose: the analysis' spectra truncated when it has enough."""
    from ..spectral.spectrum import laplace_spectrum

    if (
        analysis is not None
        and analysis.spectra is not None
        and all(s.k >= k for s in analysis.spectra)
    ):
        # the analysis' spectra (same meshes, more pairs): truncated, not recomputed
        return [s.truncated(k) for s in analysis.spectra]
    return [laplace_spectrum(m, k) for m in inputs.meshes]


def save_spectra(out: Path, names: Sequence[str], spectra: Sequence[Spectrum]) -> list[str]:
    """``spectra/<name>.npz`` of every pose; their relative paths."""
    (out / "spectra").mkdir(exist_ok=True)
    files = []
    for name, s in zip(names, spectra, strict=True):
        files.append(f"spectra/{name}.npz")
        s.save(out / "spectra" / f"{name}.npz")
    return files


def analysis_summary(analysis: Any, reference: Spectrum, inputs: Inputs) -> dict[str, Any]:
    """The pose analysis' part of ``summary``."""
    return {
        "signal": analysis.parameters.signal,
        "threshold": _finite(analysis.threshold),
        "n_parts": analysis.n_parts,
        "articulated_fraction": float(
            np.sum(reference.mass[analysis.articulated]) / reference.area
        ),
        "articulated_vertex_fraction": float(analysis.articulated.mean()),
        "part_area_fractions": [float(x) for x in analysis.part_area_fractions],
        "shape_dna_distance": [float(x) for x in analysis.shape_dna_distance],
        "map_confidence": [_finite(x) for x in analysis.map_confidence],
        "map_flag": float(MAP_CONFIDENCE_FLAG),
        "excluded": [bool(x) for x in analysis.excluded],
        "analysis_timings": analysis.timings,
        "segmentation": segmentation_scores(analysis, inputs.segmentations)
        if any(inputs.segmentations)
        else None,
    }


def skeleton_stage(mesh: Mesh, spectrum: Spectrum, source: str = "") -> Skeleton | None:
    """The reference pose's skeleton, or None (with a warning naming ``source``, its file) when
    it cannot be built."""
    from ..skeleton import extract_skeleton

    try:
        return extract_skeleton(mesh, spectrum=spectrum)
    except (SpectralPoseError, ValueError) as exc:
        on = f" on {source}" if source else ""
        warnings.warn(f"skeleton: not built{on} ({type(exc).__name__}: {exc})", stacklevel=1)
    return None


def save_skeleton(out: Path, skel: Skeleton) -> tuple[dict[str, str], dict[str, Any]]:
    """``skeleton.npz`` / ``.json`` / ``.obj``; their paths and the skeleton's summary."""
    skel.save(out / "skeleton.npz")
    write_text_atomic(out / "skeleton.json", skel.to_json())
    skel.to_obj(out / "skeleton.obj")
    files = {"npz": "skeleton.npz", "json": "skeleton.json", "obj": "skeleton.obj"}
    summary = {
        "n_nodes": skel.n_nodes,
        "n_ends": len(skel.ends),
        "n_branches": len(skel.branches),
        "n_cycles": skel.n_cycles,
        "field": skel.info.get("field"),
    }
    return files, summary


def joints_stage(skel: Skeleton | None, analysis: Any) -> Joints | None:
    """The skeleton's joints (bending peaks with an analysis), or None (with a warning)."""
    from ..skeleton.joints import detect_joints

    if skel is None:
        return None
    try:
        return detect_joints(skel, analysis)
    except (SpectralPoseError, ValueError) as exc:
        warnings.warn(f"joints: not found ({type(exc).__name__}: {exc})", stacklevel=1)
    return None


def save_joints(out: Path, joints: Joints, skel: Skeleton) -> tuple[dict[str, str], dict[str, Any]]:
    """``joints.npz`` / ``.json`` / ``.obj`` and ``bones.npy``; their paths and the summary."""
    joints.save(out / "joints.npz")
    write_text_atomic(out / "joints.json", joints.to_json())
    joints.to_obj(out / "joints.obj")
    bones = joints.bone_of_vertex(skel)
    save_atomic(lambda path: np.save(path, bones), out / "bones.npy")
    files = {"npz": "joints.npz", "json": "joints.json", "obj": "joints.obj", "bones": "bones.npy"}
    summary = {
        "n_joints": joints.n_joints,
        "n_bones": int(joints.bones.shape[0]),
        "method": joints.method,
        "signal": joints.signal,
        "kinds": {
            str(k): int(c) for k, c in zip(*np.unique(joints.kind, return_counts=True), strict=True)
        },
    }
    return files, summary


def result_document(
    params: BatchParameters,
    inputs: Inputs,
    spectra: Sequence[Spectrum],
    summary: dict[str, Any],
    files: dict[str, Any],
    warnings_: list[str],
    label: str | None,
) -> ResultDocument:
    """The run's :class:`ResultDocument` (timings filled in by the caller)."""
    from .. import __version__
    from ..spectral.dna import shape_dna

    n_dna = params.n_dna
    dna_l1 = np.stack([shape_dna(s, n_dna, normalization="lambda1") for s in spectra])
    dna_area = np.stack([shape_dna(s, n_dna, normalization="area") for s in spectra])
    hash_kind = "model" if len(inputs.all_digests) >= 2 else "single"
    return ResultDocument(
        schema=RESULT_SCHEMA,
        kind="model" if inputs.n >= 2 else "single",
        status="ok",
        label=label,
        created=utc_now(),
        versions=versions(),
        spectralpose=__version__,
        parameters=params.to_json(),
        params_hash=params_hash(params, inputs.all_digests, hash_kind),
        inputs=inputs.records,
        timings={},
        summary=summary,
        shape_dna={
            "n": n_dna,
            "names": inputs.names,
            "lambda1": dna_l1.tolist(),
            "area": dna_area.tolist(),
        },
        files=files,
        warnings=warnings_,
        failed_inputs=inputs.failed_inputs,
    )
