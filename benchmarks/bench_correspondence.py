"""Correspondence accuracy and time per pose: spectralpose's maps against pyFM's, side by side.

    .venv/bin/python -m pip install pyfmaps      # pyFM 1.3.1, only for this benchmark
    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_correspondence.py \\
        [--poses N] [--families a,b,...] [--no-pyfm] [--out results.json]

Families with known correspondence: Sumner cat and horse, TOSCA cat, horse, centaur and
victoria (vertex ids shared within a family), and the procedural quadruped and humanoid of
``spectralpose.samples`` (each pose meshed on its own grid, vertex order shuffled; the truth is
each reference vertex carried by its bone's transform), and the stand-ins :data:`STAND_INS`
(not in the default list; pass them with ``--families``). A reference vertex counts as matched
when the matched vertex lies within 0.05·√area of the true point or of its left/right mirror
(the mirror from the family's most symmetric pose, reflected in its best principal plane; the
procedural figures are symmetric in y by construction). The mean error is the Euclidean
distance to the nearer of the two, over √area.

Ours: ``analyze_poses(meshes, k_smooth=None, jobs=1)`` (its maps, mirror handling and repairs;
the time per pose is the analysis' total, spectra included, over the non-reference poses);
``--without-descriptors`` also runs it with ``descriptors=False`` (the sign search alone) first,
side by side.
pyFM: its documented default pipeline (NOTES.md): ``preprocess(n_descr=100, descr_type="WKS",
subsample_step=5, k_process=100)``, ``fit(K=(35, 35), w_descr=1, w_lap=1e-2, w_dcomm=1e-1,
w_orient=0)``, ``zoomout_refine(nit=15, step=1)``, ``get_p2p(n_jobs=1)``; timed per pose pair,
its own eigensolves included. ``--poses N`` keeps the first N non-reference poses per family.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from spectralpose import Mesh, load_mesh
from spectralpose.errors import SpectralPoseWarning
from spectralpose.pose.analysis import analyze_poses
from spectralpose.pose.correspondence import nearest_neighbors

DATA = Path(
    os.environ.get("SPECTRALPOSE_DATA", Path(__file__).resolve().parents[2] / "shared/data")
)
FAMILIES = (
    "sumner-horse",
    "sumner-cat",
    "tosca-cat",
    "tosca-horse",
    "tosca-centaur",
    "tosca-victoria",
    "procedural-quadruped",
    "procedural-humanoid",
)

#: Stand-ins for pose sets nobody tuned on (``_figure_sets.py``): random poses (no pose, the
#: reference included, mirror-symmetric in space), a humanoid whose arms are as long as its
#: legs (a great ape's build, :data:`PRIMATE`) in random poses, and a coarser quadruped
#: (3.2k vertices).
STAND_INS = ("random-quadruped", "random-humanoid", "random-primate", "coarse-quadruped")

#: The primate stand-in's build: arms 1.45 times the humanoid's (as long as its legs).
PRIMATE = {"arms": 1.45}


def _load(path: Path) -> Mesh:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpectralPoseWarning)
        return load_mesh(path).main_component()


def _principal_mirror(mesh: Mesh) -> tuple[float, np.ndarray]:
    v = mesh.vertices - mesh.vertices.mean(axis=0)
    _, _, vt = np.linalg.svd(v, full_matrices=False)
    best: tuple[float, np.ndarray] | None = None
    for axis in range(3):
        idx, d = nearest_neighbors(v - 2.0 * np.outer(v @ vt[axis], vt[axis]), v)
        if best is None or d.mean() < best[0]:
            best = (float(d.mean() / np.sqrt(mesh.area)), idx)
    assert best is not None
    return best


def family(name: str) -> tuple[list[Mesh], list[np.ndarray], np.ndarray]:
    """Meshes (reference first), the true position of every reference vertex in each pose, and
    the reference's true mirror map."""
    if name in STAND_INS:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from _figure_sets import figure_set

        kind = name.split("-")[1]
        if kind == "primate":
            from spectralpose.samples import FigureProportions

            prop = FigureProportions(**PRIMATE)
            return figure_set("humanoid", poses="random", n=6, seed=7, proportions=prop)
        if name.startswith("random-"):
            return figure_set(kind, poses="random", n=6, seed=7)
        return figure_set(kind, poses="standard", n=5, resolution=30, seed=3)
    if name.startswith("procedural-"):
        from spectralpose.samples import figure_poses

        figs = figure_poses(5, kind=name.split("-")[1], seed=0)  # type: ignore[arg-type]
        rng = np.random.default_rng(100)
        x = figs[0].mesh.vertices
        h = np.c_[x, np.ones(len(x))]
        truth = [
            np.einsum("nij,nj->ni", f.bone_transforms[figs[0].bone_of_vertex][:, :3], h)
            for f in figs
        ]
        meshes = [figs[0].mesh]
        for f in figs[1:]:
            perm = rng.permutation(f.mesh.n_vertices)
            meshes.append(Mesh.from_arrays(f.mesh.vertices[perm], np.argsort(perm)[f.mesh.faces]))
            # the truth is per reference vertex: unchanged by the pose's vertex order
        mirror = nearest_neighbors(x * [1.0, -1.0, 1.0], x)[0]
        return meshes, truth, mirror
    source, fam = name.split("-")
    if source == "sumner":
        folder = DATA / f"sumner_deftransfer/{fam}-poses"
        files = [folder / f"{fam}-reference.obj", *sorted(folder.glob(f"{fam}-[0-9]*.obj"))]
    else:
        files = sorted(
            (DATA / "tosca" / fam).glob(f"{fam}*.off"), key=lambda p: int(p.stem[len(fam) :])
        )
    if not files:
        sys.exit(f"{name}: no meshes under {DATA} (set SPECTRALPOSE_DATA)")
    meshes = [_load(f) for f in files]
    if len({m.n_vertices for m in meshes}) != 1:
        sys.exit(f"{name}: the poses' vertex counts differ: the shared-id truth does not hold")
    mirror = min((_principal_mirror(m) for m in meshes), key=lambda t: t[0])[1]
    return meshes, [m.vertices for m in meshes], mirror


def figures(
    mesh: Mesh, match: np.ndarray, truth: np.ndarray, mirror: np.ndarray, sqa: float
) -> tuple[float, float]:
    got = mesh.vertices[match]
    e = np.minimum(np.linalg.norm(got - truth, axis=1), np.linalg.norm(got - truth[mirror], axis=1))
    return float(np.mean(e < 0.05 * sqa)), float(np.mean(e) / sqa)


def pyfm_map(reference: Mesh, pose: Mesh) -> np.ndarray:
    from pyFM.functional import FunctionalMapping
    from pyFM.mesh import TriMesh

    fm = FunctionalMapping(
        TriMesh(pose.vertices, pose.faces), TriMesh(reference.vertices, reference.faces)
    )
    fm.preprocess(n_descr=100, descr_type="WKS", subsample_step=5, k_process=100, verbose=False)
    fm.fit(K=(35, 35), w_descr=1, w_lap=1e-2, w_dcomm=1e-1, w_orient=0, verbose=False)
    fm.zoomout_refine(nit=15, step=1, verbose=False)
    return np.asarray(fm.get_p2p(n_jobs=1), dtype=np.int64)  # reference vertex -> pose vertex


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--poses", type=int, default=0, help="first N non-reference poses (0: all)")
    ap.add_argument("--no-pyfm", action="store_true")
    ap.add_argument(
        "--without-descriptors",
        action="store_true",
        help="also run the analysis with descriptors=False (the sign search alone), side by side",
    )
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    rows: dict[str, dict] = {}
    for name in args.families.split(","):
        meshes, truth, mirror = family(name)
        if args.poses:
            meshes, truth = meshes[: args.poses + 1], truth[: args.poses + 1]
        ref, sqa = meshes[0], float(np.sqrt(meshes[0].area))
        base = None
        if args.without_descriptors:  # the sign search alone, side by side
            t = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SpectralPoseWarning)
                base = analyze_poses(meshes, k_smooth=None, jobs=1, descriptors=False)
            base_t = (time.perf_counter() - t) / (len(meshes) - 1)
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SpectralPoseWarning)  # confidence printed instead
            a = analyze_poses(meshes, k_smooth=None, jobs=1)
        ours_t = (time.perf_counter() - t) / (len(meshes) - 1)
        row: dict = {"n_vertices": ref.n_vertices, "ours_s_per_pose": ours_t, "poses": []}
        if base is not None:
            row["sign_only_s_per_pose"] = base_t
        for p in range(1, len(meshes)):
            acc, err = figures(meshes[p], a.correspondence[p], truth[p], mirror, sqa)
            pose = {"ours": acc, "ours_err": err, "confidence": float(a.map_confidence[p])}
            if base is not None:
                pose["sign_only"] = figures(
                    meshes[p], base.correspondence[p], truth[p], mirror, sqa
                )[0]
                pose["sign_only_confidence"] = float(base.map_confidence[p])
            if not args.no_pyfm:
                t = time.perf_counter()
                m = pyfm_map(ref, meshes[p])
                pose["pyfm_s"] = time.perf_counter() - t
                pose["pyfm"], pose["pyfm_err"] = figures(meshes[p], m, truth[p], mirror, sqa)
            row["poses"].append(pose)
            print(name, p, {k: round(v, 3) for k, v in pose.items()}, flush=True)
        ours = [q["ours"] for q in row["poses"]]
        line = (
            f"{name} ({ref.n_vertices} vertices, {len(ours)} poses): ours mean {np.mean(ours):.3f} "
            f"worst {min(ours):.3f} err {np.mean([q['ours_err'] for q in row['poses']]):.4f} "
            f"{ours_t:.1f} s/pose"
        )
        if base is not None:
            so = [q["sign_only"] for q in row["poses"]]
            line += (
                f" | sign search only: mean {np.mean(so):.3f} worst {min(so):.3f} "
                f"{base_t:.1f} s/pose (time ratio {ours_t / base_t:.2f})"
            )
        if not args.no_pyfm:
            pf = [q["pyfm"] for q in row["poses"]]
            line += (
                f" | pyFM mean {np.mean(pf):.3f} worst {min(pf):.3f} err "
                f"{np.mean([q['pyfm_err'] for q in row['poses']]):.4f} "
                f"{np.median([q['pyfm_s'] for q in row['poses']]):.1f} s/pose"
            )
        print(line, flush=True)
        rows[name] = row
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
