"""Pose analysis end to end: the 11 Sumner horse poses (8,431 vertices each).

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python -m pytest \\
        benchmarks/bench_pose_analysis.py --benchmark-enable -q -p no:cacheprovider -s

The stage breakdown (``PoseAnalysis.timings``: spectra + curvature, correspondence,
classification) is stored in each benchmark's ``extra_info`` and printed; the peak memory of
the whole run (the main process and its workers) is measured in a fresh subprocess.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from spectralpose import MeshQualityWarning, analyze_poses, load_mesh  # 0.2 trees: no pose/

DATA = Path(
    os.environ.get("SPECTRALPOSE_DATA", Path(__file__).resolve().parents[2] / "shared/data")
)
HORSE = DATA / "sumner_deftransfer" / "horse-poses"


def horse_meshes():
    if not HORSE.is_dir():
        pytest.skip(f"{HORSE} not found (set SPECTRALPOSE_DATA)")
    files = [HORSE / "horse-reference.obj", *sorted(HORSE.glob("horse-[0-9]*.obj"))]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)  # the hoof slit: a boundary
        return [load_mesh(p) for p in files]


@pytest.mark.parametrize("jobs", [1, 2])
@pytest.mark.benchmark(group="pose-analysis-horse-11")
def test_horse_end_to_end(benchmark, jobs):
    meshes = horse_meshes()
    result = benchmark.pedantic(
        analyze_poses,
        args=(meshes,),
        kwargs={"jobs": jobs, "k_smooth": 130},
        rounds=2,
        iterations=1,
    )
    benchmark.extra_info["timings"] = result.timings
    print(f"\njobs={jobs}: {json.dumps({k: round(v, 2) for k, v in result.timings.items()})}")


SCRIPT = """
import resource, sys, warnings, json
sys.path.insert(0, {bench!r})
from bench_pose_analysis import horse_meshes
from spectralpose.pose.analysis import analyze_poses
a = analyze_poses(horse_meshes(), jobs=2, k_smooth=130)
own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
print(json.dumps({{"self_MiB": own / 1024, "largest_worker_MiB": kids / 1024}}))
"""


def test_horse_peak_memory():
    horse_meshes()
    code = SCRIPT.format(bench=str(Path(__file__).parent))
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=900, check=True
    )
    print("\npeak memory:", proc.stdout.strip().splitlines()[-1])
