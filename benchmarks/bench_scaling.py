"""Cost curve: wall time and peak memory of each stage against the vertex count.

Every case runs in a fresh process (its address space capped with ``RLIMIT_AS``,
``--cap-gib``, default 10 GiB, so a run can never take a shared machine down); the parent
reads the case's figures from the child. Stages:

* ``spectrum-k10`` / ``-k50`` / ``-k130``: ``laplace_spectrum(mesh, k)`` at its defaults (the
  free cores), from the mesh arrays (gate, assembly, factorization, eigensolve);
* ``analysis``: ``analyze_poses`` of 4 poses (defaults: k_smooth = 130, jobs = min(4, cores));
* ``skeleton``: ``extract_skeleton`` of the reference pose (its own field and spectrum);
* ``rig``: ``build_rig(analysis)`` (skeleton, joints, weights learnt from the poses).

The three pose stages run in one child, one after the other; each stage's peak is the
resident high-water mark after ``/proc/self/clear_refs`` reset it at the stage's start
(whole process: the interpreter, the meshes, the earlier stages' results).

Meshes: procedural (a grid torus for the spectrum; ``samples.figure_poses`` quadrupeds at
growing resolution for the pose stages) and upsampled real ones (TOSCA cat ``cat0`` for the
spectrum; Sumner horse reference + 3 poses for the pose stages, ``igl.upsample`` 0–2 times,
which keeps the poses' vertex correspondence). The fitted exponent per stage is the slope
of log(time) against log(vertices) over the cases that ran, by least squares.

Usage (from the repository root)::

    .venv/bin/python benchmarks/bench_scaling.py --json benchmarks/scaling.json \\
        --plot benchmarks/scaling.png
    .venv/bin/python benchmarks/bench_scaling.py --only spectrum --sizes 5k 25k  # a subset
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
GIB = 1024**3

#: torus grids (n_u, n_v = n_u / 2): 2·n_v² vertices
TORI = {
    "5k": (100, 50),
    "25k": (224, 112),
    "100k": (448, 224),
    "400k": (896, 448),
    "1M": (1414, 707),
}
#: cat0 (27,894 vertices) upsampled this many times: 28k, 111k, 446k
CAT_UPSAMPLE = {"28k": 0, "111k": 1, "446k": 2}
#: figure resolutions: 5·r² vertices (5.2k, 20k, 45k)
FIGURES = {"5k": 32, "20k": 64, "45k": 95}
#: horse upsampling: 8.4k, 34k, 135k
HORSE_UPSAMPLE = {"8k": 0, "34k": 1, "135k": 2}
SPECTRUM_KS = (10, 50, 130)
#: sizes that run fewer k (k = 130 at 1M vertices is ~7 GiB and many minutes on 2 cores)
SPECTRUM_KS_AT = {"1M": (10, 50)}


def _status(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) * 1024
    raise RuntimeError(field)


def _reset_peak() -> None:
    Path("/proc/self/clear_refs").write_text("5")  # resets VmHWM to the current RSS


def _data() -> Path:
    return Path(os.environ.get("SPECTRALPOSE_DATA", HERE.parents[0].parent / "shared" / "data"))


def _upsample(v: np.ndarray, f: np.ndarray, times: int) -> tuple[np.ndarray, np.ndarray]:
    import igl

    for _ in range(times):
        v, f = igl.upsample(v, f)
    return np.ascontiguousarray(v, dtype=np.float64), np.ascontiguousarray(f, dtype=np.int64)


def _spectrum_mesh(family: str, size: str):
    import igl
    from _spectrum_cases import torus

    import spectralpose

    if family == "torus":
        v, f = torus(*TORI[size])
    else:
        v, f = igl.read_triangle_mesh(str(_data() / "tosca" / "cat" / "cat0.off"))
        v, f = _upsample(v, f, CAT_UPSAMPLE[size])
    return spectralpose.Mesh.from_arrays(v, f)


def _pose_meshes(family: str, size: str) -> list:
    import spectralpose
    from spectralpose import samples

    if family == "figure":
        return [p.mesh for p in samples.figure_poses(4, resolution=FIGURES[size])]
    import igl

    folder = _data() / "sumner_deftransfer" / "horse-poses"
    files = [folder / "horse-reference.obj", *sorted(folder.glob("horse-0[1-3].obj"))]
    out = []
    for path in files:
        v, f = igl.read_triangle_mesh(str(path))
        v, f = _upsample(v, f, HORSE_UPSAMPLE[size])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out.append(spectralpose.Mesh.from_arrays(v, f))
    return out


def _timed(fn):
    _reset_peak()
    t0, c0 = time.perf_counter(), os.times()
    out = fn()
    wall, c1 = time.perf_counter() - t0, os.times()
    # children: a worker pool's processes once it has shut down (analyze_poses' does)
    cpu = sum(getattr(c1, a) - getattr(c0, a) for a in ("user", "system"))
    cpu += sum(getattr(c1, a) - getattr(c0, a) for a in ("children_user", "children_system"))
    return out, {"wall": wall, "cpu": cpu, "peak_mib": _status("VmHWM") / 2**20}


def _child(kind: str, family: str, size: str) -> None:
    from spectralpose import laplace_spectrum

    rows = []
    if kind == "spectrum":
        from spectralpose.spectral.memory import spectrum_memory

        mesh = _spectrum_mesh(family, size)
        for k in SPECTRUM_KS_AT.get(size, SPECTRUM_KS):
            spec, row = _timed(lambda k=k: laplace_spectrum(mesh, k))
            row.update(
                stage=f"spectrum-k{k}",
                n_vertices=mesh.n_vertices,
                threads=spec.info["threads"],
                estimate_mib=spectrum_memory(mesh.n_vertices, k) / 2**20,
            )
            rows.append(row)
            print(json.dumps(row), flush=True)
            del spec
    else:
        from spectralpose import analyze_poses
        from spectralpose.rig import build_rig
        from spectralpose.skeleton import extract_skeleton

        meshes = _pose_meshes(family, size)
        n = meshes[0].n_vertices
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # (wall and the main process' memory; the pool workers' CPU and memory are apart)
            analysis, row = _timed(lambda: analyze_poses(meshes))
            rows.append({**row, "stage": "analysis", "n_vertices": n})
            print(json.dumps(rows[-1]), flush=True)
            _, row = _timed(lambda: extract_skeleton(meshes[0]))
            rows.append({**row, "stage": "skeleton", "n_vertices": n})
            print(json.dumps(rows[-1]), flush=True)
            _, row = _timed(lambda: build_rig(analysis))
            rows.append({**row, "stage": "rig", "n_vertices": n})
            print(json.dumps(rows[-1]), flush=True)


def _run_case(kind: str, family: str, size: str, cap_gib: float, timeout: float) -> list[dict]:
    cap = int(cap_gib * GIB)

    def limit() -> None:  # in the child, before exec
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", kind, family, size]
    try:
        proc = subprocess.run(
            cmd, capture_output=True, text=True, cwd=HERE, preexec_fn=limit, timeout=timeout
        )
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        status = f"timed out after {timeout:.0f} s"
    else:
        out = proc.stdout
        status = "ok" if proc.returncode == 0 else (proc.stderr.strip().splitlines() or ["?"])[-1]
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    for r in rows:
        r.update(family=family, size=size)
    if status != "ok":
        rows.append({"family": family, "size": size, "kind": kind, "error": status})
    return rows


def fit_exponent(n: list[float], t: list[float]) -> float:
    """Least-squares slope of log t against log n."""
    return float(np.polyfit(np.log(n), np.log(t), 1)[0])


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_t, ax_c, ax_m) = plt.subplots(1, 3, figsize=(15, 4.6))
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if "stage" in r:
            groups.setdefault((r["stage"], r["family"]), []).append(r)
    for (stage, family), rs in sorted(groups.items()):
        rs = sorted(rs, key=lambda r: r["n_vertices"])
        n = [r["n_vertices"] for r in rs]
        style = "-o" if family in ("torus", "figure") else "--s"
        label = f"{stage} ({family})"
        ax_t.loglog(n, [r["wall"] for r in rs], style, ms=4, label=label)
        cpu = [(a, r["cpu"]) for a, r in zip(n, rs, strict=True) if r.get("cpu") is not None]
        if cpu:
            ax_c.loglog(*zip(*cpu, strict=True), style, ms=4, label=label)
        ax_m.loglog(n, [r["peak_mib"] / 1024 for r in rs], style, ms=4, label=label)
    ax_t.set(xlabel="vertices", ylabel="wall time (s)", title="wall time (shared machine)")
    ax_c.set(xlabel="vertices", ylabel="CPU time, all threads (s)", title="CPU time")
    ax_m.set(xlabel="vertices", ylabel="peak resident memory (GiB)", title="peak memory")
    for ax in (ax_t, ax_c, ax_m):
        ax.grid(True, which="both", alpha=0.3)
    ax_t.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", choices=["spectrum", "poses"], help="one kind of case")
    parser.add_argument("--sizes", nargs="+", help="size labels to run (default: all)")
    parser.add_argument("--families", nargs="+", default=["torus", "cat", "figure", "horse"])
    parser.add_argument("--cap-gib", type=float, default=10.0)
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds per case")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--plot", type=Path)
    parser.add_argument("--from-json", type=Path, help="only fit and plot these rows")
    args = parser.parse_args(argv)
    rows: list[dict] = []
    if args.from_json:
        rows = json.loads(args.from_json.read_text())
    else:
        print(f"load at start {os.getloadavg()}", flush=True)
        cases = [("spectrum", "torus", s) for s in TORI]
        cases += [("spectrum", "cat", s) for s in CAT_UPSAMPLE]
        cases += [("poses", "figure", s) for s in FIGURES]
        cases += [("poses", "horse", s) for s in HORSE_UPSAMPLE]
        for kind, family, size in cases:
            if args.only and kind != args.only:
                continue
            if family not in args.families or (args.sizes and size not in args.sizes):
                continue
            new = _run_case(kind, family, size, args.cap_gib, args.timeout)
            for r in new:
                print(json.dumps(r), flush=True)
            rows += new
            if args.json:
                old = json.loads(args.json.read_text()) if args.json.is_file() else []
                args.json.write_text(json.dumps(old + new, indent=1))
        print(f"load at end {os.getloadavg()}", flush=True)
    stages = sorted({(r["stage"], r["family"]) for r in rows if "stage" in r})
    print("\n| stage | family | vertices | wall | CPU | peak |\n|---|---|---:|---:|---:|---:|")
    for stage, family in stages:
        for r in sorted(
            (r for r in rows if r.get("stage") == stage and r["family"] == family),
            key=lambda r: r["n_vertices"],
        ):
            print(
                f"| {stage} | {family} | {r['n_vertices']:,} | {r['wall']:.1f} s | "
                + ("–" if r.get("cpu") is None else f"{r['cpu']:.1f} s")
                + f" | {r['peak_mib']:.0f} MiB |"
            )
    print(
        "\n| stage | family | vertices | exponent (wall) | exponent (CPU) | exponent (peak) |"
        "\n|---|---|---|---:|---:|---:|"
    )
    for stage, family in stages:
        rs = sorted(
            (r for r in rows if r.get("stage") == stage and r["family"] == family),
            key=lambda r: r["n_vertices"],
        )
        if len(rs) >= 2:
            n = [r["n_vertices"] for r in rs]
            fits: list[float | None] = [fit_exponent(n, [r["wall"] for r in rs])]
            cpu = [(r["n_vertices"], r["cpu"]) for r in rs if r.get("cpu") is not None]
            fits.append(
                fit_exponent([a for a, _ in cpu], [max(c, 1e-3) for _, c in cpu])
                if len(cpu) >= 2
                else None
            )
            fits.append(fit_exponent(n, [r["peak_mib"] for r in rs]))
            span = f"{rs[0]['n_vertices']:,}–{rs[-1]['n_vertices']:,} ({len(rs)})"
            cells = ["–" if x is None else f"{x:.2f}" for x in fits]
            print(f"| {stage} | {family} | {span} | " + " | ".join(cells) + " |")
    if args.plot and rows:
        _plot(rows, args.plot)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    if len(sys.argv) == 5 and sys.argv[1] == "--child":
        _child(sys.argv[2], sys.argv[3], sys.argv[4])
    else:
        raise SystemExit(main())
