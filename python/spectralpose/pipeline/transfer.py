"""``spectralpose transfer``: a source rig learnt from its poses, the target rigged from one mesh
like it, every source pose carried onto the target (paper Section 7.3).

Writes into the output folder: the target in every source pose (``<target>-<pose>.obj``, or
``.ply`` when the target was a PLY file), ``transfer.glb`` (the target rig, the transferred
poses as key frames one second apart), ``transfer.json`` (the matching and the files) and, with
figures, ``index.html`` with the pictures of :mod:`spectralpose.viz.transfer`. Several targets:
one sub-folder each, named after the file.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .._files import dumps, write_text_atomic
from ..errors import InvalidMeshError, RigError

__all__ = ["transfer_files"]

#: Frames per second of ``transfer.glb``; key pose ``p`` at ``p`` seconds.
FPS = 30.0


def _load_target(path: Path) -> tuple[Any, list[str]]:
    """The target mesh; one the gate refuses as non-manifold is repaired
    (:func:`~spectralpose.mesh.repair.load_manifold_mesh`) with a note."""
    from ..mesh.io import load_mesh
    from ..mesh.repair import load_manifold_mesh

    try:
        return load_mesh(path), []
    except InvalidMeshError as exc:
        if "non-manifold" not in str(exc) and "bow-tie" not in str(exc):
            raise
        mesh, kept = load_manifold_mesh(path)
        return mesh, [
            f"{path}: non-manifold parts dropped ({kept.size} vertices kept); the written "
            "poses are of the repaired mesh"
        ]


def transfer_files(
    sources: Sequence[str | Path],
    targets: Sequence[str | Path],
    out: str | Path,
    *,
    parameters: Any = None,
    jobs: int | None = 1,
) -> dict[str, Any]:
    """Run the transfer (module docstring). Returns a summary per target with ``files`` and
    ``warnings``.

    Raises
    ------
    RigError
        Fewer than two source poses (the source rig is learnt from them), no target, or
        skeletons too different to match (:class:`~spectralpose.errors.SkeletonMatchError`).
    InvalidMeshError
        A file the gate refuses (and the repair cannot save).
    """
    from threadpoolctl import threadpool_limits

    from ..mesh.gate import Mesh
    from ..mesh.io import save_mesh
    from ..rig import build_rig, interpolate, match_skeletons, save_gltf, transfer_pose
    from ..rig.transfer import target_rig
    from .parameters import BatchParameters
    from .stages import load_inputs, pose_analysis_stage

    params = parameters or BatchParameters()
    src = [str(p) for p in sources]
    if len(src) < 2:
        raise RigError(
            f"sources: the source rig is learnt from its poses: pass at least 2 (got "
            f"{len(src)}); to animate a single mesh, rig it with build_rig_from_mesh"
        )
    if not targets:
        raise RigError("targets: pass at least one target mesh")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results: list[dict[str, Any]] = []
    with warnings.catch_warnings(record=True) as record, threadpool_limits(1):
        warnings.simplefilter("always")
        inputs = load_inputs(src, params.reference % len(src))
        analysis = pose_analysis_stage(inputs, params, jobs=jobs)
        source_rig = build_rig(analysis)
        t_source = time.perf_counter() - t0
        poses = [source_rig.fit_pose(p) for p in range(len(analysis.meshes))]
        names = [str(n) for n in inputs.names]
        from ..viz.report import resolve_up

        # each character's own vertical (a Sumner OBJ's +y, a TOSCA OFF's +z)
        up_s = resolve_up(analysis.reference, params.up, path=inputs.sources[inputs.reference])
        for target in targets:
            tpath = Path(target)
            folder = out if len(targets) == 1 else out / tpath.stem
            folder.mkdir(parents=True, exist_ok=True)
            t1 = time.perf_counter()
            mesh, notes = _load_target(tpath)
            rig_t = target_rig(source_rig, mesh, source_poses=poses)
            match = match_skeletons(source_rig, rig_t, source_poses=poses)
            moved = [transfer_pose(source_rig, p, rig_t, match) for p in poses]
            ext = ".ply" if tpath.suffix.lower() == ".ply" else ".obj"
            files = []
            for name, pose in zip(names, moved, strict=True):
                f = f"{tpath.stem}-{Path(name).stem}{ext}"
                save_mesh(folder / f, Mesh.from_arrays(rig_t.deform(pose), rig_t.faces))
                files.append(f)
            anim = interpolate(rig_t, moved, [float(p) for p in range(len(moved))], fps=FPS)
            save_gltf(folder / "transfer.glb", rig_t, animation=anim)
            ch_s, ch_t = match.source_chains, match.target_chains

            def label(names_: tuple[str, ...], chain: tuple[int, ...]) -> str:
                return "-".join(names_[j] for j in chain)

            limbs = [(int(a), int(b)) for a, b in match.chain_pairs]
            summary: dict[str, Any] = {
                "source": ", ".join(Path(s).name for s in src),
                "target": tpath.name,
                "n_poses": len(moved),
                "n_joints": {"source": source_rig.n_joints, "target": rig_t.n_joints},
                "match": {
                    "score": match.score,
                    "paired_in": (
                        names[match.source_posture] if match.source_posture >= 0 else "rest"
                    ),
                    "source_limbs": [label(match.source_names, ch_s[a]) for a, _ in limbs],
                    "target_limbs": [label(match.target_names, ch_t[b]) for _, b in limbs],
                    "costs": [float(c) for c in match.chain_costs],
                    "unmatched_source_limbs": list(match.unmatched_limbs[0]),
                    "unmatched_target_limbs": list(match.unmatched_limbs[1]),
                    "unmatched_target_joints": list(match.unmatched_target),
                },
                "poses": files,
                "notes": notes,
                "seconds": {"source_rig": t_source, "target": time.perf_counter() - t1},
            }
            if params.figures:
                from ..viz.transfer import write_transfer_figures, write_transfer_page

                up_t = resolve_up(mesh, params.up, path=tpath)
                figs = write_transfer_figures(
                    folder, source_rig, rig_t, match, poses, moved, names=names, up=(up_s, up_t)
                )
                write_transfer_page(folder, summary, figs)
                summary["figures"] = figs
            write_text_atomic(folder / "transfer.json", dumps(summary))
            summary["folder"] = str(folder)
            results.append(summary)
    caught = [f"{type(w.message).__name__}: {w.message}" for w in record]
    return {"targets": results, "warnings": caught}
