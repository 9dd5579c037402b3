"""Pose transfer (issue 13): the 10 Sumner horse poses carried onto the camel, timed beside
building the horse's rig in the same run (the target is a ratio to it):

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python -m pytest \\
        benchmarks/bench_transfer.py --benchmark-enable -q -p no:cacheprovider -s \\
        --benchmark-columns=min,median,max,rounds

* ``build_rig``: the horse's rig from the analysis of its 11 poses (weights="poses");
* ``target_rig``: the camel (one mesh, repaired) rigged like the horse (skeleton, bone heat,
  limbs re-jointed: done once per pair of characters);
* ``transfer_10``: between the two existing rigs, ``match_skeletons`` and ``transfer_pose``
  of the 10 fitted horse poses (the poses are fitted beforehand: they belong to the source).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import pytest

import spectralpose as sp
from spectralpose import MeshQualityWarning, load_mesh
from spectralpose.mesh.repair import load_manifold_mesh
from spectralpose.rig import build_rig
from spectralpose.rig.transfer import target_rig

DATA = Path(
    os.environ.get("SPECTRALPOSE_DATA", Path(__file__).resolve().parents[2] / "shared/data")
)
SUMNER = DATA / "sumner_deftransfer"
MEDIANS: dict[str, float] = {}


@pytest.fixture(scope="module")
def analysis():
    horse = SUMNER / "horse-poses"
    if not horse.is_dir():
        pytest.skip(f"{horse} not found (set SPECTRALPOSE_DATA)")
    files = [horse / "horse-reference.obj", *sorted(horse.glob("horse-[0-9]*.obj"))]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        meshes = [load_mesh(p) for p in files]
        warnings.simplefilter("ignore")
        return sp.analyze_poses(meshes, jobs=1)


@pytest.fixture(scope="module")
def horse_rig(analysis):
    return build_rig(analysis)


@pytest.fixture(scope="module")
def camel():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_manifold_mesh(SUMNER / "camel-poses" / "camel-reference.obj")[0]


@pytest.fixture(scope="module")
def camel_rig(horse_rig, camel):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return target_rig(horse_rig, camel)


def _record(benchmark, name: str) -> None:
    if benchmark.stats is not None:
        MEDIANS[name] = benchmark.stats.stats.median


@pytest.mark.benchmark(group="transfer-horse-camel")
def test_build_rig(benchmark, analysis):
    benchmark.pedantic(build_rig, args=(analysis,), rounds=3)
    _record(benchmark, "build_rig")


@pytest.mark.benchmark(group="transfer-horse-camel")
def test_target_rig(benchmark, horse_rig, camel):
    def run():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return target_rig(horse_rig, camel)

    benchmark.pedantic(run, rounds=2)
    _record(benchmark, "target_rig")


@pytest.mark.benchmark(group="transfer-horse-camel")
def test_transfer_10(benchmark, horse_rig, camel_rig):
    poses = [horse_rig.fit_pose(p) for p in range(1, 11)]

    def run():
        m = sp.match_skeletons(horse_rig, camel_rig)
        return [sp.transfer_pose(horse_rig, p, camel_rig, m) for p in poses]

    benchmark.pedantic(run, rounds=3)
    _record(benchmark, "transfer_10")


def test_ratios():
    """Printed last: the issue's target as a ratio of this run's medians."""
    if {"build_rig", "transfer_10"} - set(MEDIANS):
        pytest.skip("run with --benchmark-enable to time")
    m = MEDIANS
    print(
        f"\ntransfer of 10 poses / build_rig = {m['transfer_10'] / m['build_rig']:.3f} "
        f"(target <= 0.2); target_rig / build_rig = "
        f"{m.get('target_rig', float('nan')) / m['build_rig']:.3f}"
    )
