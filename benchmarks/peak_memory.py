"""Peak resident memory of each spectrum peer, one fresh subprocess per (peer, mesh, k).

Usage (from the repository root)::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/peak_memory.py \
        --mesh cat-111k torus-100k --k 130

Each child imports everything, builds the mesh arrays (``_spectrum_cases.mesh_arrays``), notes
its resident memory, runs the peer once and exits; the parent reads the child's own peak RSS
from ``os.wait4`` (``ru_maxrss``, per child, unlike ``RUSAGE_CHILDREN`` which keeps the
maximum over all children). "peak" is the whole process (interpreter, libraries, mesh, solve);
"before solve" is the resident memory just before the peer starts, so peak − before is what the
solve itself added on top. Target: spectralpose under 1 GiB at ~100k vertices, k = 130.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
GIB = 1024**3


def _status_kib(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise RuntimeError(f"/proc/self/status has no {field}")


def _child(peer: str, mesh: str, k: int) -> None:
    from _spectrum_cases import PEERS, mesh_arrays
    from threadpoolctl import threadpool_limits

    v, f = mesh_arrays(mesh)
    before = _status_kib("VmRSS")
    with threadpool_limits(limits=1):
        t0 = time.perf_counter()
        lam = PEERS[peer](v, f, k)
        seconds = time.perf_counter() - t0
    out = {
        "rss_before_solve_kib": before,
        "hwm_kib": _status_kib("VmHWM"),
        "seconds": seconds,
        "n_vertices": int(v.shape[0]),
        "lambda_max": float(lam[-1]),
    }
    print(json.dumps(out))


def _measure(peer: str, mesh: str, k: int) -> dict:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", peer, mesh, str(k)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, env=env, cwd=HERE)
    assert proc.stdout is not None
    stdout = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed with exit code {proc.returncode}")
    result = json.loads(stdout.decode().strip().splitlines()[-1])
    result.update(peer=peer, mesh=mesh, k=k, peak_kib=int(usage.ru_maxrss))  # Linux: KiB
    return result


def main(argv: list[str] | None = None) -> int:
    from _spectrum_cases import KS, MESHES, PEERS

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mesh", nargs="+", default=["cat-111k"], choices=MESHES)
    parser.add_argument(
        "--k", nargs="+", type=int, default=[130], help=f"e.g. {' '.join(map(str, KS))}"
    )
    parser.add_argument("--peers", nargs="+", default=list(PEERS), choices=list(PEERS))
    parser.add_argument("--json", type=Path, help="also write the rows to this JSON file")
    args = parser.parse_args(argv)

    rows = []
    print(
        f"{'mesh':<11} {'n':>7} {'k':>4} {'peer':<28} {'peak MiB':>9} {'before MiB':>10} "
        f"{'solve adds':>10} {'s':>6}"
    )
    for mesh in args.mesh:
        for k in args.k:
            for peer in args.peers:
                r = _measure(peer, mesh, k)
                rows.append(r)
                peak, before = r["peak_kib"] / 1024, r["rss_before_solve_kib"] / 1024
                print(
                    f"{mesh:<11} {r['n_vertices']:>7} {k:>4} {peer:<28} {peak:>9.0f} "
                    f"{before:>10.0f} {peak - before:>10.0f} {r['seconds']:>6.1f}",
                    flush=True,
                )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    worst = [
        r
        for r in rows
        if r["peer"] == "spectralpose" and r["n_vertices"] >= 90_000 and r["k"] >= 130
    ]
    for r in worst:
        verdict = "under" if r["peak_kib"] * 1024 < GIB else "OVER"
        print(
            f"spectralpose {r['mesh']} k={r['k']}: peak {r['peak_kib'] / 1024:.0f} MiB, "
            f"{verdict} the 1 GiB target"
        )
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--child":
        sys.path.insert(0, str(HERE))
        _child(sys.argv[2], sys.argv[3], int(sys.argv[4]))
    else:
        sys.path.insert(0, str(HERE))
        raise SystemExit(main())
