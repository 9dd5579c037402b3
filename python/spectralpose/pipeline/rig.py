"""The rig stage: a rig learnt from a model's poses, written as ``rig.glb``, ``rig.bvh`` and
``rig.json`` (with pictures and a page when asked), and ``spectralpose rig``'s whole run.

The input poses become a key-frame animation, one key pose per second
(:data:`KEY_SECONDS`) sampled at :data:`FPS`, so key pose ``p`` is frame ``p * FPS``.
Reconstruction error of pose ``p``: the distance from each vertex of the rig deformed into its
fitted pose to the pose's own surface (exact point-to-triangle distance), as a fraction of the
rest mesh's bounding-box diagonal. It needs no vertex correspondence, so it is defined for
unregistered poses; it ignores slides along the surface (a lower bound of the vertex error).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._files import dumps, write_text_atomic
from ..errors import SpectralPoseError

__all__ = [
    "FPS",
    "KEY_SECONDS",
    "bone_segmentation",
    "item_rig_stage",
    "rig_failure",
    "rig_files",
    "rig_stage",
    "surface_errors",
]

#: Frames per second of the key-frame animation of the input poses.
FPS = 30.0
#: Seconds between consecutive key poses.
KEY_SECONDS = 1.0


def surface_errors(rig: Any, poses: Sequence[Any], analysis: Any) -> np.ndarray:
    """(P, n) distance of each deformed rest vertex to pose ``p``'s surface / the diagonal."""
    from .. import _igl

    diag = rig.diagonal
    ref_area = analysis.reference.area
    out = np.empty((len(poses), rig.n_vertices))
    for p, pose in enumerate(poses):
        mesh = analysis.meshes[p]
        scale = np.sqrt(mesh.area / ref_area)  # fit_pose works at the reference's size
        d2 = _igl.point_mesh_squared_distance(rig.deform(pose), mesh.vertices / scale, mesh.faces)
        out[p] = np.sqrt(d2) / diag
    return out


def rig_stage(
    out: Path,
    analysis: Any,
    skeleton: Any,
    joints: Any,
    *,
    names: Sequence[str],
    figures: bool = True,
    up: str = "z",
    segmentations: Sequence[Sequence[str]] = (),
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Build the rig of ``analysis`` on ``skeleton``/``joints``, fit every input pose, write
    ``rig.glb`` (rest mesh, skin, the poses as an animation), ``rig.bvh`` and ``rig.json``
    (and with ``figures`` the rig pictures and ``rig.html``). Returns the files (relative to
    ``out``) and the summary (``n_joints``, ``method``, ``reconstruction``: error mean, p95
    and per pose, ...; with ground-truth ``segmentations`` (Princeton ``.seg`` files per pose)
    ``segmentation``: the Rand index of the bones, each vertex labelled by its largest-weight
    bone and carried to every pose by the correspondence).

    Raises
    ------
    RigError, SpectralPoseError, ValueError
        When no rig can be built (the caller records the reason); nothing is written then.
    """
    from ..rig import build_rig, interpolate, save_bvh, save_gltf

    t0 = time.perf_counter()
    if getattr(skeleton, "n_cycles", 0):
        joints = None  # build_rig removes loops round holes (or refuses a handle), new joints
    rig = build_rig(analysis, skeleton=skeleton, joints=joints)
    t_build = time.perf_counter() - t0
    poses = [rig.fit_pose(p) for p in range(len(analysis.meshes))]
    t_fit = time.perf_counter() - t0 - t_build
    err = surface_errors(rig, poses, analysis)
    times = [KEY_SECONDS * p for p in range(len(poses))]
    anim = interpolate(rig, poses, times, fps=FPS)
    save_gltf(out / "rig.glb", rig, animation=anim)
    save_bvh(out / "rig.bvh", rig, anim)
    per_pose = [
        {
            "name": str(name),
            "frame": round(t * FPS),
            "mean": float(e.mean()),
            "p95": float(np.quantile(e, 0.95)),
            "max": float(e.max()),
        }
        for name, t, e in zip(names, times, err, strict=True)
    ]
    summary: dict[str, Any] = {
        "n_joints": rig.n_joints,
        "method": rig.method,
        "max_influences": int(np.diff(rig.weights.indptr).max()),
        "reconstruction": {
            "measure": "deformed vertex to the pose's surface / bbox diagonal",
            "mean": float(err.mean()),
            "p95": float(np.quantile(err, 0.95)),
            "per_pose": per_pose,
        },
        "animation": {"fps": FPS, "n_frames": anim.n_frames, "key_seconds": KEY_SECONDS},
        "seconds": {"build": t_build, "fit": t_fit},
        "warnings": list(rig.info.get("warnings", [])),
    }
    if segmentations:
        summary["segmentation"] = bone_segmentation(rig, analysis, segmentations)
    files: dict[str, Any] = {"glb": "rig.glb", "bvh": "rig.bvh", "json": "rig.json"}
    if figures:
        from ..viz.rig import write_rig_figures, write_rig_page

        figs = write_rig_figures(out, rig, poses, err, names=names, up=up)
        files["figures"] = figs
        files["page"] = "rig.html"
        write_rig_page(out, summary, figs)
    doc = {
        **summary,
        "joint_names": list(rig.joint_names),
        "parents": rig.parents.tolist(),
        "joint_positions": rig.joint_positions.tolist(),
        "bone_tails": rig.bone_tails.tolist(),
        "poses": [
            {
                "name": str(name),
                "rotations_wxyz": pose.rotations.tolist(),
                "translation": pose.translation.tolist(),
            }
            for name, pose in zip(names, poses, strict=True)
        ],
        "files": files,
    }
    write_text_atomic(out / "rig.json", dumps(doc))
    summary["seconds"]["total"] = time.perf_counter() - t0
    return files, summary


def bone_segmentation(
    rig: Any, analysis: Any, segmentations: Sequence[Sequence[str]]
) -> dict[str, Any] | None:
    """:func:`~spectralpose.pipeline.scores.segmentation_scores` of the rig's bones (each
    reference vertex labelled by its largest-weight bone, a bone split in the middle by
    :func:`~spectralpose.rig.build_rig` counted once: ``rig.info["segment_of_joint"]``) in
    place of the rigid parts."""
    import dataclasses

    from ..rig.model import dominant_joint
    from .scores import segmentation_scores

    segment = np.asarray(rig.info.get("segment_of_joint", np.arange(rig.n_joints)))
    bones = dataclasses.replace(analysis, parts=segment[dominant_joint(rig.weights)])
    scores = segmentation_scores(bones, segmentations)
    if scores is not None:
        scores["metric"] = (
            "Rand index of the rig's bones (largest skin weight) against each Princeton "
            "segmentation, on faces; 1 = identical"
        )
    return scores


def rig_failure(exc: BaseException) -> dict[str, Any]:
    """The ``summary["rig"]`` of an item whose rig could not be built."""
    return {"failure": {"type": type(exc).__name__, "message": str(exc)}}


def rig_files(
    paths: Sequence[str | Path],
    out: str | Path,
    *,
    parameters: Any = None,
    jobs: int | None = 1,
) -> dict[str, Any]:
    """``spectralpose rig``: pose analysis, skeleton and joints of the reference pose, then
    :func:`rig_stage` into ``out`` (``rig.glb``, ``rig.bvh``, ``rig.json``, ``rig.html``,
    ``index.html`` = ``rig.html``). Returns the rig summary with ``files`` and ``warnings``.

    Raises
    ------
    ValueError
        Fewer than two poses (a rig from poses needs them; see
        :func:`~spectralpose.rig.build_rig_from_mesh` for a single mesh).
    RigError, SpectralPoseError
        When the analysis, skeleton or rig cannot be built.
    """
    from threadpoolctl import threadpool_limits

    from .parameters import BatchParameters
    from .stages import load_inputs, pose_analysis_stage

    params = parameters or BatchParameters()
    sources = [str(p) for p in paths]
    if len(sources) < 2:
        raise ValueError(
            f"paths: a rig learnt from poses needs at least 2 poses (got {len(sources)}); "
            "pass more poses of the model"
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings(record=True) as record, threadpool_limits(1):
        warnings.simplefilter("always")
        inputs = load_inputs(sources, params.reference % len(sources))
        analysis = pose_analysis_stage(inputs, params, jobs=jobs)
        from ..skeleton import extract_skeleton
        from ..skeleton.joints import detect_joints

        spectra = analysis.spectra
        spec = None if spectra is None else spectra[inputs.reference]
        skel = extract_skeleton(analysis.reference, spectrum=spec)
        joints = detect_joints(skel, analysis)
        up = params.up
        if up == "auto":
            from ..viz.report import resolve_up

            up = resolve_up(analysis.reference, up)
        files, summary = rig_stage(
            out, analysis, skel, joints, names=inputs.names, figures=params.figures, up=up
        )
    caught = [f"{type(w.message).__name__}: {w.message}" for w in record]
    if params.figures:
        write_text_atomic(out / "index.html", (out / "rig.html").read_text(encoding="utf-8"))
        files["report"] = "index.html"
    return {**summary, "files": files, "warnings": caught + summary.get("warnings", [])}


def item_rig_stage(
    out: Path,
    analysis: Any,
    skeleton: Any,
    joints: Any,
    params: Any,
    inputs: Any,
    summary: dict[str, Any],
) -> dict[str, Any] | None:
    """The batch item's rig: :func:`rig_stage`; ``{"skipped": reason}`` for a model no rig
    applies to (its skeleton has a cycle: a torus); otherwise, when it fails, a warning,
    ``{"failure": {"type", "message"}}`` and no rig file (a half-written one is removed): the
    item's other outputs are kept and the batch marks it "partial".

    Sets ``summary["rig"]``; with ground-truth segmentations the item's
    ``summary["segmentation"]`` becomes the bones' score (:func:`bone_segmentation`: the rig's
    bones are the segmentation the Princeton benchmark compares) and the rigid parts' score
    moves to ``summary["segmentation_parts"]``. Returns the rig's files, or None."""
    from ..viz.report import resolve_up

    if getattr(skeleton, "n_cycles", 0):
        from ..rig.build import capped_genus

        n = skeleton.n_cycles
        genus = capped_genus(skeleton, analysis.reference)
        if genus > 0:
            summary["rig"] = {
                "skipped": f"the skeleton has {n} cycle(s) and the surface genus {genus}; a "
                "rig needs a tree"
            }
            return None
        # loops round open holes: build_rig removes them and detects its own joints
        joints = None
    try:
        files, summary["rig"] = rig_stage(
            out,
            analysis,
            skeleton,
            joints,
            names=inputs.names,
            figures=params.figures,
            up=resolve_up(analysis.reference, params.up),
            segmentations=inputs.segmentations,
        )
    except (SpectralPoseError, ValueError, np.linalg.LinAlgError) as exc:
        for name in ("rig.glb", "rig.bvh", "rig.json", "rig.html"):
            (out / name).unlink(missing_ok=True)
        warnings.warn(f"rig: not built ({type(exc).__name__}: {exc})", stacklevel=1)
        summary["rig"] = rig_failure(exc)
        return None
    if summary["rig"].get("segmentation") is not None:
        summary["segmentation_parts"] = summary.get("segmentation")
        summary["segmentation"] = summary["rig"]["segmentation"]
    return files
