"""Markdown table of a ``bench_spectrum.py`` run: medians per (mesh, k, peer) and ratios.

Usage::

    .venv/bin/python benchmarks/summarize.py benchmarks/results.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

PEERS = ("spectralpose", "lapy", "scipy-eigsh", "spectralpose-arpack-superlu")
MESH_ORDER = ("torus-5k", "cat-5k", "torus-25k", "cat-28k", "torus-100k", "cat-111k")


def _fmt(seconds: float) -> str:
    return f"{seconds * 1000:.0f} ms" if seconds < 1 else f"{seconds:.2f} s"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("json", type=Path)
    args = parser.parse_args(argv)
    data = json.loads(args.json.read_text())
    cells: dict[tuple[str, int], dict[str, dict]] = {}
    n_of: dict[str, int] = {}
    for b in data["benchmarks"]:
        info = b["extra_info"]
        cells.setdefault((info["mesh"], info["k"]), {})[info["peer"]] = b
        n_of[info["mesh"]] = info["n_vertices"]

    head = ["mesh", "n", "k", *PEERS, "sp/LaPy", "sp/scipy", "rounds", "sp solves"]
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join(["---"] * len(head)) + "|")
    order = {m: i for i, m in enumerate(MESH_ORDER)}
    for mesh, k in sorted(cells, key=lambda mk: (order.get(mk[0], 99), mk[1])):
        row = cells[(mesh, k)]
        med = {p: row[p]["stats"]["median"] for p in PEERS if p in row}
        sp = med.get("spectralpose")
        ratio = [
            f"{sp / med[p]:.2f}" if sp is not None and p in med else "–"
            for p in ("lapy", "scipy-eigsh")
        ]
        rounds = row[next(iter(row))]["stats"]["rounds"]
        solves = row.get("spectralpose", {}).get("extra_info", {}).get("solves", "–")
        print(
            f"| {mesh} | {n_of[mesh]:,} | {k} | "
            + " | ".join(_fmt(med[p]) if p in med else "–" for p in PEERS)
            + f" | {ratio[0]} | {ratio[1]} | {rounds} | {solves} |"
        )
    mi = data["machine_info"]
    print(
        f"\nnproc {mi.get('nproc')}, BLAS {', '.join(mi.get('blas', []))}, "
        f"load average at start {mi.get('loadavg_at_start')}, started {data['datetime']}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
