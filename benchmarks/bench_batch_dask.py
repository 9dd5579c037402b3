"""A corpus through ``spectralpose batch``: ``--jobs 2`` against ``--scheduler dask-local``
(a LocalCluster of 2 workers × 1 thread on loopback) in one run, with the same results.

The corpus (symlinks into ``SPECTRALPOSE_DATA``): the development SHREC07 classes
(``psb_shrec07/off``, grouped ``--group-by shrec07``, 5 models, 30 meshes) and pose families
(``--group-by folder``): Sumner cat and horse, TOSCA cat, centaur, horse and victoria.
Each corpus part is one ``spectralpose batch`` command per executor, local first, then Dask;
the throughput is meshes analysed / wall time (process and cluster start included), the
comparison is every item's ``result.json`` with its timings, dates and versions removed,
and every ``.npz`` array of the item folders.

Usage (from the repository root; a stated subset with ``--families``)::

    .venv/bin/python benchmarks/bench_batch_dask.py --out /tmp/corpus \\
        --families shrec07 sumner-cat sumner-horse tosca-cat tosca-centaur tosca-horse \\
        tosca-victoria --json benchmarks/batch_dask.json
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
FAMILIES = {
    "sumner-cat": "sumner_deftransfer/cat-poses",
    "sumner-horse": "sumner_deftransfer/horse-poses",
    "tosca-cat": "tosca/cat",
    "tosca-centaur": "tosca/centaur",
    "tosca-horse": "tosca/horse",
    "tosca-victoria": "tosca/victoria",
}
#: keys of result.json that may differ between runs of the same inputs
VOLATILE = {"timings", "analysis_timings", "created", "finished", "seconds", "versions"}
ARGS = ["--k-smooth", "30", "--up", "auto", "--quiet", "--json"]


def _data() -> Path:
    return Path(os.environ.get("SPECTRALPOSE_DATA", HERE.parent.parent / "shared" / "data"))


def _strip(doc):
    if isinstance(doc, dict):
        return {k: _strip(v) for k, v in doc.items() if k not in VOLATILE}
    if isinstance(doc, list):
        return [_strip(v) for v in doc]
    return doc


def _corpus(root: Path, families: list[str]) -> list[tuple[str, Path, str]]:
    """(name, folder, --group-by) of each corpus part, folders of symlinks under ``root``."""
    parts = []
    if "shrec07" in families:
        src = _data() / "psb_shrec07"
        work = root / "shrec07"
        (work / "off").mkdir(parents=True, exist_ok=True)
        for f in sorted((src / "off").glob("*.off")):
            link = work / "off" / f.name
            if not link.exists():
                link.symlink_to(f.resolve())
        if not (work / "seg").exists():
            (work / "seg").symlink_to((src / "seg").resolve())
        parts.append(("shrec07", work / "off", "shrec07"))
    fam = [f for f in families if f in FAMILIES]
    if fam:
        work = root / "families"
        for name in fam:
            folder = work / name
            folder.mkdir(parents=True, exist_ok=True)
            for f in sorted((_data() / FAMILIES[name]).iterdir()):
                if f.suffix in (".obj", ".off", ".ply") and not (folder / f.name).exists():
                    (folder / f.name).symlink_to(f.resolve())
        parts.append(("families", work, "folder"))
    return parts


def _batch(folder: Path, out: Path, group_by: str, executor: list[str]) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "spectralpose.cli", "batch", str(folder), "-o", str(out)]
    cmd += ["--group-by", group_by, *ARGS, *executor]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"{' '.join(cmd)}: exit {proc.returncode}\n{proc.stderr[-2000:]}")
    doc = json.loads(proc.stdout)
    return {"wall": wall, "n_analysed": doc["n_analysed"], "n_ok": doc["n_ok"], "doc": doc}


def _compare(a: Path, b: Path) -> list[str]:
    """Differences between two batch folders' items (empty: the same results)."""
    diffs = []
    items_a = sorted(p.name for p in (a / "items").iterdir())
    items_b = sorted(p.name for p in (b / "items").iterdir())
    if items_a != items_b:
        return [f"items differ: {items_a} vs {items_b}"]
    for item in items_a:
        ra = _strip(json.loads((a / "items" / item / "result.json").read_text()))
        rb = _strip(json.loads((b / "items" / item / "result.json").read_text()))
        if ra != rb:
            keys = [k for k in set(ra) | set(rb) if ra.get(k) != rb.get(k)]
            diffs.append(f"{item}: result.json differs in {sorted(keys)}")
        for npz in sorted((a / "items" / item).rglob("*.npz")):
            other = b / "items" / item / npz.relative_to(a / "items" / item)
            with np.load(npz) as x, np.load(other) as y:
                for k in x.files:
                    if k not in ("meta", "info") and not np.array_equal(x[k], y[k]):
                        diffs.append(f"{item}: {npz.name}[{k}] differs")
    return diffs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="work folder (replaced)")
    parser.add_argument("--families", nargs="+", default=["shrec07", *FAMILIES])
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    rows = []
    print(f"load at start {os.getloadavg()}", flush=True)
    for name, folder, group_by in _corpus(args.out / "corpus", args.families):
        runs = {}
        for label, executor in [
            ("jobs2", ["--jobs", "2"]),
            ("dask", ["--scheduler", "dask-local", "--jobs", "2"]),
        ]:
            r = _batch(folder, args.out / f"{name}-{label}", group_by, executor)
            runs[label] = r
            print(
                f"{name:<9} {label:<6} {r['n_analysed']:>3} meshes, {r['n_ok']} items ok, "
                f"{r['wall']:7.1f} s = {60 * r['n_analysed'] / r['wall']:5.1f} meshes/min, "
                f"load {os.getloadavg()[0]:.1f}",
                flush=True,
            )
        diffs = _compare(args.out / f"{name}-jobs2", args.out / f"{name}-dask")
        print(f"{name:<9} same results: {not diffs}", *diffs[:20], sep="\n  ", flush=True)
        rows.append(
            {
                "part": name,
                "families": args.families,
                **{f"{k}_wall": v["wall"] for k, v in runs.items()},
                **{f"{k}_meshes": v["n_analysed"] for k, v in runs.items()},
                "same_results": not diffs,
                "differences": diffs,
            }
        )
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1))
    print(f"load at end {os.getloadavg()}")
    return 0 if all(r["same_results"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
