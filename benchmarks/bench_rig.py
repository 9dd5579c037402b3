"""The rig (issue 12) on the 11 Sumner horse poses (8,431 vertices each), with the analysis it
is built from timed in the same run (the targets are ratios to it):

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python -m pytest \\
        benchmarks/bench_rig.py --benchmark-enable -q -p no:cacheprovider -s \\
        --benchmark-columns=min,median,max,rounds

* ``analysis``: ``analyze_poses`` of the 11 poses, ``jobs=1``;
* ``build_rig``: from that analysis (skeleton, joints, weights="poses");
* ``correspondence`` / ``fit_new_pose``: a pose the analysis never saw (horse-10, held out:
  the analysis uses the reference and horse-01..09) matched to the reference
  (``pose_targets``: its spectrum, Shape-DNA check, spectral map), and ``fit_pose`` of the
  same mesh (correspondence + fit to its targets + articulated ICP on its surface); the fit
  alone is the difference;
* ``export``: ``save_gltf`` (61-frame animation) + ``save_bvh`` of the rig.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import pytest

from spectralpose import MeshQualityWarning, load_mesh
from spectralpose.pose.analysis import analyze_poses
from spectralpose.rig import build_rig, interpolate, pose_targets, save_bvh, save_gltf

DATA = Path(
    os.environ.get("SPECTRALPOSE_DATA", Path(__file__).resolve().parents[2] / "shared/data")
)
HORSE = DATA / "sumner_deftransfer" / "horse-poses"
MEDIANS: dict[str, float] = {}


def _meshes() -> list:
    if not HORSE.is_dir():
        pytest.skip(f"{HORSE} not found (set SPECTRALPOSE_DATA)")
    files = [HORSE / "horse-reference.obj", *sorted(HORSE.glob("horse-[0-9]*.obj"))]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        return [load_mesh(p) for p in files]


@pytest.fixture(scope="module")
def meshes():
    return _meshes()


@pytest.fixture(scope="module")
def analysis(meshes):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return analyze_poses(meshes[:-1], jobs=1)


@pytest.fixture(scope="module")
def rig(analysis):
    return build_rig(analysis)


def _record(benchmark, name: str) -> None:
    if benchmark.stats is not None:
        MEDIANS[name] = benchmark.stats.stats.median


@pytest.mark.benchmark(group="rig-horse")
def test_analysis(benchmark, meshes):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        benchmark.pedantic(analyze_poses, args=(meshes[:-1],), kwargs={"jobs": 1}, rounds=2)
    _record(benchmark, "analysis")


@pytest.mark.benchmark(group="rig-horse")
def test_build_rig(benchmark, analysis):
    benchmark.pedantic(build_rig, args=(analysis,), rounds=3)
    _record(benchmark, "build_rig")


@pytest.mark.benchmark(group="rig-horse")
def test_correspondence(benchmark, rig, meshes):
    benchmark.pedantic(pose_targets, args=(rig, meshes[-1]), rounds=3)
    _record(benchmark, "correspondence")


@pytest.mark.benchmark(group="rig-horse")
def test_fit_new_pose(benchmark, rig, meshes):
    benchmark.pedantic(rig.fit_pose, args=(meshes[-1],), rounds=3)
    _record(benchmark, "fit_new_pose")


@pytest.mark.benchmark(group="rig-horse")
def test_export(benchmark, rig, tmp_path):
    anim = interpolate(rig, [rig.rest_pose(), rig.fit_pose(3)], [0.0, 2.0], fps=30)

    def export() -> None:
        save_gltf(tmp_path / "horse.glb", rig, animation=anim)
        save_bvh(tmp_path / "horse.bvh", rig, anim)

    benchmark.pedantic(export, rounds=5)
    _record(benchmark, "export")


def test_ratios():
    """Printed last: the issue's targets as ratios of this run's medians."""
    if {"analysis", "build_rig", "correspondence", "fit_new_pose"} - set(MEDIANS):
        pytest.skip("run with --benchmark-enable to time")
    m = MEDIANS
    fit = m["fit_new_pose"] - m["correspondence"]
    print(
        f"\nbuild_rig / analysis = {m['build_rig'] / m['analysis']:.2f} (target <= 0.5); "
        f"fit after correspondence = {fit:.3f} s, / correspondence = "
        f"{fit / m['correspondence']:.2f}, / analysis = {fit / m['analysis']:.3f} (target <= 0.1 "
        f"of the analysis); export = {m.get('export', 0):.3f} s (target <= 1 s)"
    )
