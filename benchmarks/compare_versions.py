"""Pose analysis of the 11 Sumner horse poses: another version against this tree, side by side.

    git archive <commit> python/spectralpose | tar -x -C /tmp/old
    cp .venv/lib/python3.11/site-packages/spectralpose/_core*.so /tmp/old/python/spectralpose/
    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/compare_versions.py \\
        /tmp/old/python 4

Several other copies may be given, comma-separated (each printed by its path).
Each round runs each version in a fresh process (interleaved, jobs = 2), so the figures include
the process start and first-call costs; the medians and their ratio are printed at the end.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

CODE = """
import sys, time, json, warnings
warnings.simplefilter("ignore")
sys.path.insert(0, {bench!r})
other = {other!r}
if other:  # bypass the editable install's finder so that the other copy is imported
    sys.path.insert(0, other)
    sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in type(f).__module__]
import spectralpose
assert spectralpose.__file__.startswith(other or {here!r}), spectralpose.__file__
from bench_pose_analysis import horse_meshes
from spectralpose import analyze_poses  # the public name: 0.2 trees have no pose/
m = horse_meshes()
t = time.perf_counter()
a = analyze_poses(m, jobs=2, k_smooth=130)
print(json.dumps(dict(a.timings, wall=time.perf_counter() - t)))
"""


def main() -> None:
    others, rounds = sys.argv[1].split(","), int(sys.argv[2]) if len(sys.argv) > 2 else 4
    bench = Path(__file__).resolve().parent
    here = str(bench.parent / "python")
    paths = {("other" if len(others) == 1 else o): o for o in others}
    paths["this"] = ""
    rows: dict[str, list[dict]] = {n: [] for n in paths}
    for _ in range(rounds):
        for name, other in paths.items():
            code = CODE.format(bench=str(bench), other=other, here=here)
            out = subprocess.run(
                [sys.executable, "-c", code], capture_output=True, text=True, check=True
            ).stdout
            rows[name].append(json.loads(out.strip().splitlines()[-1]))
            print(name, {k: round(v, 2) for k, v in rows[name][-1].items()}, flush=True)
    med = {n: {k: float(np.median([r[k] for r in rs])) for k in rs[0]} for n, rs in rows.items()}
    for n, m in med.items():
        print(n, "median", {k: round(v, 2) for k, v in m.items()})
    for n in paths:
        if n != "this":
            print(f"ratio this / {n} (wall): {med['this']['wall'] / med[n]['wall']:.2f}")


if __name__ == "__main__":
    main()
