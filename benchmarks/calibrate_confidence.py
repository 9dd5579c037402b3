"""Calibration of the map confidence's flag, judged leave-one-family-out.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 nice .venv/bin/python \\
        benchmarks/calibrate_confidence.py [--families a,b,...] [--cache maps.json]

For every family with known correspondence (those of ``bench_correspondence.py``, plus the
procedural stand-ins of ``_figure_sets.py``), the pipeline's maps (``analyze_poses``) and four
kinds of broken map derived from each: its mirror image, a limb's matches permuted (a geodesic
ball of ~15% of the area scrambled), a part mirrored (the same ball sent to its mirror side),
and a weakened pipeline (``spectral_correspondence`` on 1,000 samples up to k = 20, no sign
search beyond 2 eigenfunctions). The threshold is fitted and judged on the pipeline's, the
permuted and the weakened maps (:data:`CALIBRATION_KINDS`). Each map gets its confidence
(``map_confidence``) and its accuracy (fraction of reference vertices within 0.05·√area of
the truth or its mirror).

"Bad" = accuracy below 0.8. For each family in turn, the flag threshold is chosen on the
*other* families only: the highest threshold that flags at most 10% of their good maps
(the issue's false-flag budget). It is then applied to the held-out family. The recall and
false-flag rate reported are over the held-out predictions, so no map is judged by a
threshold fitted on it. The shipped ``MAP_CONFIDENCE_FLAG`` is also evaluated as is.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_correspondence import FAMILIES, STAND_INS, family, figures

from spectralpose.errors import SpectralPoseWarning
from spectralpose.pose.analysis import MAP_CONFIDENCE_FLAG, analyze_poses
from spectralpose.pose.correspondence import (
    _edge_graph,
    geodesic_landmarks,
    map_confidence,
    spectral_correspondence,
)

#: Area of the scrambled / mirrored ball of a synthetic broken map (a limb's worth).
BALL_AREA = 0.15

#: The kinds of map the threshold is fitted and judged on. The two mirror kinds are built with
#: the evaluation's own mirror map (a principal-plane reflection, poor on a family with no
#: pose symmetric in space, e.g. TOSCA centaur) and the accuracy criterion counts a vertex
#: matched to the truth's mirror as matched, so a partly mirrored map scores as high as the
#: map it came from: they cannot say whether a map is good; they are reported apart.
CALIBRATION_KINDS = ("pipeline", "limb_permuted", "weakened")

BAD_BELOW = 0.8
FALSE_FLAG_BUDGET = 0.10


load_family = family


def _ball(reference, seed: int) -> np.ndarray:
    """Vertices of a geodesic ball of :data:`BALL_AREA` of the area around a random vertex."""
    from scipy.sparse.csgraph import dijkstra

    rng = np.random.default_rng(seed)
    c = int(rng.integers(reference.n_vertices))
    d = dijkstra(_edge_graph(reference), directed=False, indices=[c])[0]
    order = np.argsort(d)
    area = np.bincount(
        reference.faces.reshape(-1), np.repeat(reference.face_areas / 3, 3), reference.n_vertices
    )
    k = int(np.searchsorted(np.cumsum(area[order]) / area.sum(), BALL_AREA)) + 1
    return order[:k]


def family_rows(name: str) -> list[dict]:
    meshes, truth, mirror = load_family(name)
    ref, sqa = meshes[0], float(np.sqrt(meshes[0].area))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpectralPoseWarning)
        a = analyze_poses(meshes, k_smooth=None, jobs=1)
    lm = geodesic_landmarks(ref)
    rows = []
    for p in range(1, len(meshes)):
        m = a.correspondence[p]
        variants = {"pipeline": m, "mirrored": m[mirror]}
        ball = _ball(ref, p)
        perm = m.copy()
        perm[ball] = m[np.random.default_rng(p).permutation(ball)]
        variants["limb_permuted"] = perm
        part = m.copy()
        part[ball] = m[mirror[ball]]
        variants["part_mirrored"] = part
        assert a.spectra is not None
        spec_r, spec_p = a.spectra[0], a.spectra[p]
        weak = spectral_correspondence(
            spec_r,
            spec_p,
            reference_mesh=ref,
            pose_mesh=meshes[p],
            schedules=((20, 4),),
            d_init=2,
            n_samples=1000,
            n_probe=300,
            full_iterations=0,
        ).match
        variants["weakened"] = weak
        for kind, v in variants.items():
            acc, _ = figures(meshes[p], v, truth[p], mirror, sqa)
            conf = (
                float(a.map_confidence[p])
                if kind == "pipeline"
                else map_confidence(ref, meshes[p], v, lm)
            )
            rows.append(
                {"family": name, "pose": p, "kind": kind, "accuracy": acc, "confidence": conf}
            )
        print(
            name,
            p,
            [
                (r["kind"][:4], round(r["accuracy"], 3), round(r["confidence"], 3))
                for r in rows[-5:]
            ],
            flush=True,
        )
    pipe = [r["accuracy"] for r in rows if r["kind"] == "pipeline"]
    print(
        f"{name} ({ref.n_vertices} vertices, {len(pipe)} poses): pipeline mean "
        f"{np.mean(pipe):.3f} worst {min(pipe):.3f}; analysis {a.timings['total']:.1f} s",
        flush=True,
    )
    return rows


def rates(rows: list[dict], threshold: float) -> tuple[float, float, int, int]:
    bad = [r for r in rows if r["accuracy"] < BAD_BELOW]
    good = [r for r in rows if r["accuracy"] >= BAD_BELOW]
    recall = np.mean([r["confidence"] < threshold for r in bad]) if bad else float("nan")
    false = np.mean([r["confidence"] < threshold for r in good]) if good else float("nan")
    return float(recall), float(false), len(bad), len(good)


def fit_threshold(rows: list[dict]) -> float:
    """The highest threshold flagging at most :data:`FALSE_FLAG_BUDGET` of the good maps."""
    good = np.sort([r["confidence"] for r in rows if r["accuracy"] >= BAD_BELOW])
    if good.size == 0:
        return 1.0
    k = int(np.floor(FALSE_FLAG_BUDGET * good.size))  # at most k good maps strictly below
    return float(good[k])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--families", default=",".join((*FAMILIES, *STAND_INS)))
    ap.add_argument("--cache", default="", help="JSON of rows: read the families it has")
    args = ap.parse_args()
    cache = Path(args.cache) if args.cache else None
    rows: list[dict] = json.loads(cache.read_text()) if cache and cache.exists() else []
    have = {r["family"] for r in rows}
    for name in args.families.split(","):
        if name not in have:
            rows += family_rows(name)
            if cache:
                cache.write_text(json.dumps(rows, indent=0))
    everything = rows
    rows = [r for r in everything if r["kind"] in CALIBRATION_KINDS]
    names = sorted({r["family"] for r in rows})
    held: list[dict] = []
    print("\nleave-one-family-out (threshold fitted on the other families):")
    for name in names:
        thr = fit_threshold([r for r in rows if r["family"] != name])
        test = [dict(r, threshold=thr) for r in rows if r["family"] == name]
        held += test
        rec, fal, nb, ng = rates(test, thr)
        print(
            f"  {name:24s} threshold {thr:.3f}: recall {rec:.2f} ({nb} bad), "
            f"false {fal:.2f} ({ng} good)"
        )
    bad = [r for r in held if r["accuracy"] < BAD_BELOW]
    good = [r for r in held if r["accuracy"] >= BAD_BELOW]
    rec = np.mean([r["confidence"] < r["threshold"] for r in bad])
    fal = np.mean([r["confidence"] < r["threshold"] for r in good])
    print(
        f"held out, all families: recall {rec:.3f} of {len(bad)} bad, "
        f"false flags {fal:.3f} of {len(good)} good"
    )
    rec, fal, nb, ng = rates(rows, MAP_CONFIDENCE_FLAG)
    print(
        f"shipped flag {MAP_CONFIDENCE_FLAG}: recall {rec:.3f} of {nb} bad, "
        f"false {fal:.3f} of {ng} good"
    )
    print("by kind (shipped flag; the mirror kinds are not in the calibration):")
    for kind in ("pipeline", "mirrored", "limb_permuted", "part_mirrored", "weakened"):
        sub = [r for r in everything if r["kind"] == kind]
        rec, fal, nb, ng = rates(sub, MAP_CONFIDENCE_FLAG)
        print(
            f"  {kind:14s} {len(sub):3d} maps: recall {rec:.2f} ({nb} bad), "
            f"false {fal:.2f} ({ng} good)"
        )
    acc = np.array([r["accuracy"] for r in rows])
    conf = np.array([r["confidence"] for r in rows])
    print(
        f"correlation {np.corrcoef(acc, conf)[0, 1]:.3f}, "
        f"mean |conf − acc| {np.mean(np.abs(conf - acc)):.3f}"
    )


if __name__ == "__main__":
    main()
