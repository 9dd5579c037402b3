"""Where a multi-threaded spectrum's CPU time goes: the calling thread against the helpers.

On a machine shared with other jobs the wall time cannot show a second core at work (the
process gets less than one core), but the per-thread CPU times can: with ``threads=2`` the
helper thread's CPU time is the dense work taken off the calling thread, and the calling
thread's CPU time is the critical path a free machine would see as wall time. The
factorization is done before the timed region (it is single-threaded either way).

Usage (from the repository root)::

    .venv/bin/python benchmarks/thread_cpu.py --mesh torus-100k --k 130 --rounds 2
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(HERE))
    from _spectrum_cases import mesh_arrays

    import spectralpose
    from spectralpose.spectral.spectrum import LaplaceOperator

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mesh", default="torus-100k")
    parser.add_argument("--k", type=int, default=130)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args(argv)
    v, f = mesh_arrays(args.mesh)
    mesh = spectralpose.Mesh.from_arrays(v, f)
    print(f"{args.mesh} ({v.shape[0]:,} vertices), k = {args.k}, load {os.getloadavg()}")
    for _ in range(args.rounds):
        for threads in (1, 2):
            op = LaplaceOperator(mesh)
            op._factorization()
            c0, main0, t0 = os.times(), time.thread_time(), time.perf_counter()
            op.spectrum(args.k, threads=threads)
            wall, c1, main = time.perf_counter() - t0, os.times(), time.thread_time() - main0
            cpu = (c1.user - c0.user) + (c1.system - c0.system)
            print(
                f"threads {threads}: wall {wall:6.2f} s, process CPU {cpu:6.2f} s, calling "
                f"thread {main:6.2f} s, helper threads {cpu - main:6.2f} s",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
