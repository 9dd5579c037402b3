"""spectralpose against LaPy at each library's *defaults*: no thread variables, both cores.

Every run is a fresh process whose environment has no ``OMP_NUM_THREADS``,
``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS`` (removed if the caller set them), so each
library picks its own threads: LaPy's ARPACK runs on OpenBLAS' default pool, spectralpose
splits its dense products over the free cores (``spectral/parallel.py``). Two more peers
are the pinned figures: ``spectralpose-1`` (``threads=1``) and ``lapy-1`` (LaPy with
``OMP_NUM_THREADS=OPENBLAS_NUM_THREADS=1``). ``lapy-ctor`` is LaPy with its constructor's own
defaults too (``Solver(TriaMesh(v, f)).eigs(k)``: consistent FEM mass, SuperLU); the other LaPy
peers use its faster lumped-mass CHOLMOD configuration, the yardstick of issue 16. On a
loaded machine LaPy's default OpenBLAS pool thrashes (measured: 40–160 s wall for 17–21 s of
CPU at 25k vertices), so there the pinned LaPy is the fairer yardstick. Rounds are
interleaved (peer A, B, C, A, B, C, ...) so that a change of load hits every peer alike;
medians are reported.

Besides the wall time each child reports the CPU time (user + system, all its threads) of
the solve: CPU / wall above 1 is the proof that more than one core worked.

Usage (from the repository root; the full run takes ~15 min on a quiet 2-core machine)::

    .venv/bin/python benchmarks/bench_spectrum_defaults.py \\
        --mesh torus-25k torus-100k torus-400k --k 130 --rounds 3 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
PEERS = ("spectralpose", "lapy", "spectralpose-1", "lapy-1", "lapy-ctor")


def _child(peer: str, mesh: str, k: int) -> None:
    from _spectrum_cases import mesh_arrays, run_lapy, run_lapy_constructor_defaults

    import spectralpose
    from spectralpose.spectral.spectrum import LaplaceOperator, laplace_spectrum

    v, f = mesh_arrays(mesh)
    t0, c0 = time.perf_counter(), os.times()
    info: dict = {}
    if peer in ("lapy", "lapy-1"):
        run_lapy(v, f, k)
    elif peer == "lapy-ctor":
        run_lapy_constructor_defaults(v, f, k)
    elif peer == "spectralpose":
        info = laplace_spectrum(spectralpose.Mesh.from_arrays(v, f), k).info
    else:
        info = LaplaceOperator(spectralpose.Mesh.from_arrays(v, f)).spectrum(k, threads=1).info
    wall, c1 = time.perf_counter() - t0, os.times()
    cpu = (c1.user - c0.user) + (c1.system - c0.system)
    row = {"wall": wall, "cpu": cpu, "n_vertices": int(v.shape[0])}
    print(json.dumps({**row, "threads": info.get("threads")}))


def _measure(peer: str, mesh: str, k: int) -> dict:
    env = {key: val for key, val in os.environ.items() if key not in THREAD_VARS}
    if peer.endswith("-1"):  # the pinned peers: one thread everywhere
        env.update(dict.fromkeys(THREAD_VARS, "1"))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", peer, mesh, str(k)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, env=env, cwd=HERE)
    assert proc.stdout is not None
    out = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed")
    row = json.loads(out.decode().strip().splitlines()[-1])
    row.update(peer=peer, mesh=mesh, k=k, peak_mib=usage.ru_maxrss / 1024, load=os.getloadavg()[0])
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mesh", nargs="+", default=["torus-25k", "torus-100k", "torus-400k"])
    parser.add_argument("--k", nargs="+", type=int, default=[130])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--peers", nargs="+", default=list(PEERS), choices=PEERS)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    cpu_model = next(
        (
            line.split(":", 1)[1].strip()
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith("model name")
        ),
        "?",
    )
    print(f"cpu: {cpu_model}, {os.cpu_count()} cores, load at start {os.getloadavg()}")
    rows = []
    for mesh in args.mesh:
        for k in args.k:
            for _ in range(args.rounds):
                for peer in args.peers:
                    r = _measure(peer, mesh, k)
                    rows.append(r)
                    print(
                        f"{mesh:<11} k={k:<4} {peer:<15} wall {r['wall']:7.2f} s  cpu "
                        f"{r['cpu']:7.2f} s  cpu/wall {r['cpu'] / r['wall']:4.2f}  threads "
                        f"{r['threads']}  peak {r['peak_mib']:6.0f} MiB  load {r['load']:.1f}",
                        flush=True,
                    )
                    if args.json:
                        args.json.write_text(json.dumps(rows, indent=1))
    print(f"\n{'mesh':<11} {'k':>4} " + " ".join(f"{p:>15}" for p in args.peers) + "  sp/LaPy")
    for mesh in args.mesh:
        for k in args.k:
            med = {
                p: statistics.median(
                    r["wall"] for r in rows if (r["mesh"], r["k"], r["peer"]) == (mesh, k, p)
                )
                for p in args.peers
            }
            ratio = med["spectralpose"] / med["lapy"] if {"spectralpose", "lapy"} <= set(med) else 0
            # the same ratio per round (each round's two runs minutes apart at most): a drift
            # of the machine's speed over the rounds cancels in these, not in the medians
            paired = [
                a["wall"] / b["wall"]
                for a, b in zip(
                    (
                        r
                        for r in rows
                        if (r["mesh"], r["k"], r["peer"]) == (mesh, k, "spectralpose")
                    ),
                    (r for r in rows if (r["mesh"], r["k"], r["peer"]) == (mesh, k, "lapy")),
                    strict=False,
                )
            ]
            spread = (
                f"  per round {min(paired):.2f}-{max(paired):.2f} (median "
                f"{statistics.median(paired):.2f})"
                if paired
                else ""
            )
            print(
                f"{mesh:<11} {k:>4} "
                + " ".join(f"{med[p]:>14.2f}s" for p in args.peers)
                + f"  {ratio:.2f}{spread}"
            )
    print(f"load at end {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    if len(sys.argv) == 5 and sys.argv[1] == "--child":
        _child(sys.argv[2], sys.argv[3], int(sys.argv[4]))
    else:
        raise SystemExit(main())
