"""Command line: ``spectralpose analyze``, ``batch``, ``rig``, ``transfer``, ``dna`` and ``demo``.

Exit codes: 0 success, 1 the analysis (or some input) failed, 2 usage error. Errors are one line
on stderr (``error: <type>: <message>``); ``--debug`` adds the traceback. Progress bars go to
stderr when it is a terminal (``--progress``/``--no-progress`` decide otherwise, ``--quiet``
turns them off with the warnings), ``--json`` prints one JSON object on stdout. Messages name
the files as the user passed them. Only this module prints.
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import sys
import threading
import time
import traceback
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__
from .errors import SpectralPoseError
from .mesh.gate import Mesh
from .mesh.io import SUPPORTED_EXTENSIONS as MESH_SUFFIXES
from .pipeline.parameters import UP_CHOICES
from .spectral.dna import shape_dna, shape_dna_distances
from .spectral.spectrum import laplace_spectrum


@dataclass
class _Item:
    name: str
    path: Path | None
    label: str | None
    dna: dict[str, np.ndarray]
    n_vertices: int
    seconds: float


def _warn_line(message: warnings.WarningMessage) -> str:
    return f"warning: {message.message}"


def _collect(paths: Sequence[str]) -> list[tuple[Path, str | None]]:
    """Mesh files from files and folders; a folder with sub-folders labels files by sub-folder."""
    out: list[tuple[Path, str | None]] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            files = sorted(
                (q for q in p.rglob("*") if q.suffix.lower() in MESH_SUFFIXES and q.is_file()),
                key=lambda q: str(q),
            )
            for q in files:
                rel = q.relative_to(p)
                out.append((q, rel.parts[0] if len(rel.parts) > 1 else None))
        else:
            out.append((p, None))
    return out


def _label_for(path: Path, labels: dict[str, str], tsv: Path) -> str | None:
    for key in (str(path), path.name, path.stem):
        if key in labels:
            return labels[key]
    try:
        rel = str(path.resolve().relative_to(tsv.resolve().parent))
    except ValueError:
        return None
    return labels.get(rel)


def _dna_of(mesh: Mesh, n: int, what: str = "") -> dict[str, np.ndarray]:
    spec = laplace_spectrum(mesh.main_component(what=what or mesh.name or "mesh"), max(n, 2))
    return {
        "lambda1": shape_dna(spec, n, normalization="lambda1"),
        "area": shape_dna(spec, n, normalization="area"),
    }


def _print_table(items: list[_Item], n: int, normalization: str, out=None) -> None:
    out = out or sys.stdout  # bound when called (capture, redirect_stdout)
    width = max([len("shape")] + [len(it.name) for it in items])
    head = "  ".join(f"{'λ' + str(i):>8}" for i in range(n))
    print(f"{'shape':<{width}}  {head}", file=out)
    for it in items:
        vals = "  ".join(f"{v:8.2f}" for v in it.dna[normalization])
        print(f"{it.name:<{width}}  {vals}", file=out)


def _print_distances(items: list[_Item], d: np.ndarray, out=None) -> None:
    out = out or sys.stdout  # bound when called (capture, redirect_stdout)
    width = max(len(it.name) for it in items)
    print(" " * width + "  " + "  ".join(f"{i:>7d}" for i in range(len(items))), file=out)
    for i, it in enumerate(items):
        print(f"{it.name:<{width}}  " + "  ".join(f"{x:7.3f}" for x in d[i]), file=out)


def _cmd_dna(args: argparse.Namespace) -> int:
    files = _collect(args.paths)
    if not files:
        print("error: no mesh files (.obj, .off, .ply) found in the given paths", file=sys.stderr)
        return 2
    labels: dict[str, str] = {}
    if args.labels:
        from .batch.items import read_label_tsv

        labels = read_label_tsv(Path(args.labels))
    from .mesh.io import load_mesh

    items: list[_Item] = []
    failed = 0
    for path, folder_label in files:
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                mesh = load_mesh(path)
                dna = _dna_of(mesh, args.n, str(path))
            for w in caught:
                print(_warn_line(w), file=sys.stderr)
        except (SpectralPoseError, ValueError, OSError) as exc:
            failed += 1
            text = str(exc)  # file errors start with the file already
            where = "" if text.startswith(f"{path}: ") else f"{path}: "
            print(f"error: {type(exc).__name__}: {where}{text}", file=sys.stderr)
            continue
        label = _label_for(path, labels, Path(args.labels)) if args.labels else folder_label
        items.append(_Item(path.stem, path, label, dna, mesh.n_vertices, time.perf_counter() - t0))
    if not items:
        return 1
    names = [it.name for it in items]
    if len(set(names)) < len(names):  # disambiguate equal stems with their parent folder
        for it in items:
            if it.path is not None:
                it.name = f"{it.path.parent.name}/{it.path.stem}"
    print(f"Shape-DNA ({args.normalization} normalization, first {args.n} eigenvalues)")
    _print_table(items, args.n, args.normalization)
    dnas = np.stack([it.dna[args.normalization] for it in items])
    d = shape_dna_distances(dnas)
    print("\nShape-DNA distances (index-weighted Euclidean)")
    _print_distances(items, d)
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(
                ["shape", "label", "n_vertices"] + [f"lambda{i}" for i in range(args.n)]
            )
            for it in items:
                writer.writerow(
                    [it.name, it.label or "", it.n_vertices]
                    + [f"{v:.12g}" for v in it.dna[args.normalization]]
                )
    from .batch.evaluation import retrieval_by_normalization

    by_norm = retrieval_by_normalization(
        {norm: np.stack([it.dna[norm] for it in items]) for norm in ("lambda1", "area")},
        [it.label for it in items],
    )
    if by_norm is not None:
        print("\nLeave-one-out retrieval")
        for norm, s in by_norm.items():
            print(
                f"  {norm:<8} NN {s.nearest_neighbor:.3f}  first tier {s.first_tier:.3f}  "
                f"second tier {s.second_tier:.3f}  ({s.n_items} shapes)"
            )
    return 1 if failed else 0


class _UsageError(Exception):
    """A command-line mistake found after parsing (exit code 2)."""


def _wants_progress(args: argparse.Namespace) -> bool:
    """``--progress``/``--no-progress`` as given; by default a bar only when stderr is a
    terminal (in a log file, tqdm's redraws pile up as lines); never with ``--quiet``."""
    if getattr(args, "quiet", False):
        return False
    chosen = getattr(args, "progress", None)
    if chosen is not None:
        return bool(chosen)
    isatty = getattr(sys.stderr, "isatty", None)
    return bool(isatty and isatty())


def _progress_bar(total: int, *, show: bool, unit: str):
    """A tqdm bar on stderr (None when not shown or tqdm is missing)."""
    if not show:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency; degrade to no bar
        return None
    isatty = getattr(sys.stderr, "isatty", None)
    terminal = bool(isatty and isatty())
    # forced onto a file (--progress): redraw rarely, each redraw is a line in the log
    bar = tqdm(
        total=total,
        file=sys.stderr,
        unit=unit,
        dynamic_ncols=terminal,
        leave=False,
        mininterval=0.1 if terminal else 30.0,
    )
    if not terminal:
        return bar
    # a step can take minutes (the correspondence of 10 poses): keep the elapsed time ticking
    stop = threading.Event()

    def tick() -> None:
        while not stop.wait(1.0):
            bar.refresh()

    threading.Thread(target=tick, daemon=True, name="spectralpose-progress").start()
    close = bar.close

    def close_and_stop() -> None:
        stop.set()
        close()

    bar.close = close_and_stop
    return bar


def _parameters(args: argparse.Namespace):
    from .pipeline import BatchParameters

    try:
        return BatchParameters(
            k=args.k,
            n_dna=args.n_dna,
            k_smooth=None if args.k_smooth == 0 else args.k_smooth,
            curvature_smoothing=args.curvature_smoothing,
            signal=args.signal,
            reference=args.reference,
            figures=not args.no_figures,
            up=args.up,
            rig=not getattr(args, "no_rig", False),
        )
    except ValueError as exc:
        raise _UsageError(str(exc)) from None


def _print_warnings(doc: dict, quiet: bool) -> None:
    if not quiet:
        for w in doc.get("warnings", []):
            print(f"warning: {w}", file=sys.stderr)


def _print_dna_rows(names: list[str], rows: list[list[float]], out=None) -> None:
    out = out or sys.stdout  # bound when called (capture, redirect_stdout)
    n = len(rows[0])
    width = max([len("pose")] + [len(x) for x in names])
    print(f"{'pose':<{width}}  " + "  ".join(f"{'λ' + str(i):>8}" for i in range(n)), file=out)
    for name, row in zip(names, rows, strict=True):
        print(f"{name:<{width}}  " + "  ".join(f"{v:8.2f}" for v in row), file=out)


def _print_analysis(doc: dict, out_dir: Path) -> None:
    s = doc["summary"]
    dna = doc["shape_dna"]
    print(f"Shape-DNA λ_i / λ_1 (paper Table 1), first {dna['n']} eigenvalues")
    _print_dna_rows(dna["names"], dna["lambda1"])
    if doc["kind"] == "model":
        print(
            f"\npose analysis: {s['n_parts']} rigid parts, "
            f"{100 * s['articulated_fraction']:.0f} % of the area articulated "
            f"({s['signal']} > {s['threshold']:.4g}); reference {s['reference_name']}"
        )
        if s.get("segmentation"):
            print(f"ground truth: Rand index {s['segmentation']['rand_index_mean']:.3f}")
    sk, jn = s.get("skeleton"), s.get("joints")
    if sk is not None:
        print(
            f"skeleton: {sk['n_nodes']} nodes, {sk['n_ends']} ends, {sk['n_branches']} branch "
            f"points; joints: {0 if jn is None else jn['n_joints']}"
        )
    else:
        print("skeleton: not built (see the warnings)")
    print(f"\nreport: {out_dir / 'index.html'}")
    print(f"results: {out_dir / 'result.json'}  ({doc['timings']['total']:.1f} s)")


def _run_analysis(paths: list[str], out_dir: Path, args: argparse.Namespace, params) -> dict:
    from .pipeline import analyze_files, analyze_steps

    steps = analyze_steps(len(paths), figures=params.figures, rig=params.rig)
    bar = _progress_bar(len(steps), show=_wants_progress(args), unit="step")
    seen: list[str] = []

    def progress(name: str) -> None:
        seen.append(name)
        if bar is not None:
            bar.set_description(name)
            bar.update(max(0, min(len(seen) - 1, len(steps)) - bar.n))

    try:
        return analyze_files(paths, out_dir, parameters=params, jobs=args.jobs, progress=progress)
    finally:
        if bar is not None:
            bar.update(len(steps) - bar.n)
            bar.close()


def _cmd_analyze(args: argparse.Namespace) -> int:
    paths = [str(p) for p in args.poses]
    missing = [p for p in paths if not Path(p).is_file()]
    if missing:
        raise _UsageError(f"POSE_FILE: no such file: {', '.join(missing)}")
    n = len(paths)
    if n >= 2 and not -n <= args.reference < n:
        raise _UsageError(f"--reference: index {args.reference} out of range for {n} poses")
    params = _parameters(args)
    out_dir = Path(args.output)
    doc = _run_analysis(paths, out_dir, args, params)
    _print_warnings(doc, args.quiet)
    if n == 1 and not args.quiet:
        print(
            f"note: one pose given ({paths[0]}): the rigidity analysis (rigid parts, articulated "
            "area, bending joints) needs 2 or more poses of one model and was skipped; computed "
            "the spectrum, Shape-DNA and skeleton. Pass the other poses as more POSE_FILEs.",
            file=sys.stderr,
        )
    if args.json:
        print(_json({**doc, "out": str(out_dir), "report": str(out_dir / "index.html")}))
    else:
        _print_analysis(doc, out_dir)
    return 0


def _json(doc: dict) -> str:
    from ._files import dumps

    return dumps(doc, indent=None)


def _cmd_batch(args: argparse.Namespace) -> int:
    from .batch import run_batch

    if not Path(args.folder).is_dir():
        raise _UsageError(f"DIR: not a folder ({args.folder!r})")
    if args.jobs < 1:
        raise _UsageError(f"--jobs: must be at least 1 (got {args.jobs})")
    params = _parameters(args)
    bar = None

    def on_ignored(message: str) -> None:
        if not args.quiet:
            print(f"warning: {message}", file=sys.stderr)

    def on_record(rec: dict) -> None:
        nonlocal bar
        lines = []
        if rec["status"] == "failed":
            err = rec["error"]
            lines.append(f"failed: {rec['item']}: {err['type']}: {err['message']}")
        for f in rec.get("failed_inputs", []):
            lines.append(f"{rec['status']}: {rec['item']}: {_skipped(f, args.folder)}")
        for line in lines:  # errors are printed even with --quiet
            (bar.write(line, file=sys.stderr) if bar is not None else print(line, file=sys.stderr))
        if bar is not None:
            bar.set_postfix_str(rec["item"], refresh=False)
            bar.update(1)

    def on_items(n_items: int) -> None:
        nonlocal bar
        bar = _progress_bar(n_items, show=_wants_progress(args), unit="item")

    try:
        result = run_batch(
            args.folder,
            args.output,
            group_by=args.group_by,
            labels=args.labels,
            parameters=params,
            jobs=args.jobs,
            scheduler=args.scheduler,
            resume=args.resume,
            on_record=on_record,
            on_ignored=on_ignored,
            on_items=on_items,
        )
    finally:
        if bar is not None:
            bar.close()
    out_dir = Path(args.output)
    batch_doc = json.loads((out_dir / "batch.json").read_text(encoding="utf-8"))
    if args.json:
        print(_json({**batch_doc, "out": str(out_dir), "report": str(out_dir / "index.html")}))
    else:
        print(_batch_line(batch_doc))
        for norm, sc in (batch_doc.get("retrieval") or {}).items():
            print(
                f"Shape-DNA retrieval ({norm}): NN {sc['nearest_neighbor']:.3f}  first tier "
                f"{sc['first_tier']:.3f}  second tier {sc['second_tier']:.3f}  "
                f"({sc['n_items']} shapes)"
            )
        print(f"summary: {out_dir / 'summary.jsonl'}")
        print(f"report: {out_dir / 'index.html'}")
    return 0 if result.ok else 1


def _skipped(failed: dict, folder: str) -> str:
    """``"off/126.off skipped (MeshFileError: file is empty ...)"``: a file left out of its
    model, named relative to the batch folder (its message without the path it starts with)."""
    path = Path(failed["path"])
    try:
        shown = path.relative_to(folder).as_posix()
    except ValueError:
        shown = str(path)
    message = failed["message"]
    if message.startswith(f"{failed['path']}: "):
        message = message[len(failed["path"]) + 2 :]
    return f"{shown} skipped ({failed['type']}: {message})"


def _batch_line(b: dict) -> str:
    """The batch's counts in one line: items by status (they add up to the items), then files
    (analysed + not analysed + taken from an earlier run = the meshes found)."""
    n_reused = b["n_items"] - b["n_computed"]
    line = (
        f"{b['n_items']} items: {b['n_ok']} ok, {b['n_partial']} partial, {b['n_failed']} "
        f"failed"
        + (f" ({n_reused} from an earlier run)" if n_reused else "")
        + f"; {b['n_meshes']} files: {b['n_analysed']} analysed"
    )
    if b["n_reused_files"]:
        line += f", {b['n_reused_files']} from an earlier run"
    if b["n_failed_files"]:
        line += (
            f", {b['n_failed_files']} not analysed ({b['n_files_in_failed_items']} in failed "
            f"items, {b['n_files_left_out']} left out of partial items)"
        )
    return line + f"; {b['wall_seconds']:.1f} s, {b['meshes_per_minute']:.1f} meshes/min"


def _cmd_rig(args: argparse.Namespace) -> int:
    from .pipeline.rig import rig_files

    paths = [str(p) for p in args.poses]
    missing = [p for p in paths if not Path(p).is_file()]
    if missing:
        raise _UsageError(f"POSE_FILE: no such file: {', '.join(missing)}")
    n = len(paths)
    if n < 2:
        raise _UsageError(f"POSE_FILE: a rig learnt from poses needs at least 2 poses (got {n})")
    if not -n <= args.reference < n:
        raise _UsageError(f"--reference: index {args.reference} out of range for {n} poses")
    params = _parameters(args)
    out_dir = Path(args.output)
    doc = rig_files(paths, out_dir, parameters=params, jobs=args.jobs)
    _print_warnings(doc, args.quiet)
    if args.json:
        print(_json({**doc, "out": str(out_dir)}))
        return 0
    e = doc["reconstruction"]
    print(
        f"rig: {doc['n_joints']} joints, weights {doc['method']!r}, "
        f"<= {doc['max_influences']} influences; {doc['animation']['n_frames']} frames at "
        f"{doc['animation']['fps']:g} fps (key pose p at frame p * {doc['animation']['fps']:g})"
    )
    print(
        f"reconstruction error (to each pose's surface, % of the diagonal): mean "
        f"{100 * e['mean']:.2f}, p95 {100 * e['p95']:.2f}"
    )
    for r in e["per_pose"]:
        print(f"  {r['name']}: mean {100 * r['mean']:.2f}  p95 {100 * r['p95']:.2f}")
    for key in ("glb", "bvh", "json", "report"):
        if key in doc["files"]:
            print(f"{key}: {out_dir / doc['files'][key]}")
    return 0


def _cmd_transfer(args: argparse.Namespace) -> int:
    from .pipeline.transfer import transfer_files

    sources = [str(p) for p in args.source]
    targets = [str(p) for p in args.target]
    missing = [p for p in sources + targets if not Path(p).is_file()]
    if missing:
        raise _UsageError(f"--source/--target: no such file: {', '.join(missing)}")
    if len(sources) < 2:
        raise _UsageError(
            f"--source: the source rig is learnt from its poses: pass at least 2 (got "
            f"{len(sources)})"
        )
    params = _parameters(args)
    out_dir = Path(args.output)
    doc = transfer_files(sources, targets, out_dir, parameters=params, jobs=args.jobs)
    _print_warnings(doc, args.quiet)
    if args.json:
        print(_json({**doc, "out": str(out_dir)}))
        return 0
    for t in doc["targets"]:
        m = t["match"]
        print(
            f"transfer onto {t['target']}: {t['n_poses']} poses, {t['n_joints']['target']} "
            f"joints; match score {m['score']:.3f}"
        )
        for a, b in zip(m["source_limbs"], m["target_limbs"], strict=True):
            print(f"  {a}  ->  {b}")
        for side in ("source", "target"):
            lost = m[f"unmatched_{side}_limbs"]
            if lost:
                print(f"  unmatched {side} limbs: {', '.join(lost)}")
        for note in t["notes"]:
            print(f"note: {note}")
        print(f"out: {t['folder']}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from .mesh import Mesh
    from .mesh.io import save_mesh
    from .pipeline import BatchParameters
    from .samples import figure_poses

    out = Path(args.output)
    sample = out / "sample"
    sample.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    quadrupeds = figure_poses(4, kind="quadruped", seed=0)
    humanoids = figure_poses(2, kind="humanoid", seed=1)
    paths = []

    def y_up(mesh):  # the samples are z up; OBJ's convention is y up (spectralpose.viz.orientation)
        return Mesh.from_arrays(mesh.vertices[:, [0, 2, 1]] * [1, 1, -1], mesh.faces)

    for i, fig in enumerate(quadrupeds):
        paths.append(str(sample / f"quadruped-pose{i}.obj"))
        save_mesh(paths[-1], y_up(fig.mesh))
    # the Shape-DNA comparison set adds two humanoid poses (written, not analysed)
    figures = [(f"quadruped-pose{i}", "quadruped", f) for i, f in enumerate(quadrupeds)]
    figures += [(f"humanoid-pose{i}", "humanoid", f) for i, f in enumerate(humanoids)]
    for name, kind, fig in figures:
        if kind == "humanoid":
            save_mesh(sample / f"{name}.obj", y_up(fig.mesh))
    params = BatchParameters(n_dna=max(args.n, 2))
    report_dir = out / "report"
    doc = _run_analysis(paths, report_dir, args, params)
    _print_warnings(doc, args.quiet)

    items: list[_Item] = []
    for i, (name, kind, fig) in enumerate(figures):
        if kind == "quadruped":
            dna = {
                "lambda1": np.asarray(doc["shape_dna"]["lambda1"][i]),
                "area": np.asarray(doc["shape_dna"]["area"][i]),
            }
        else:
            dna = _dna_of(fig.mesh, args.n)
        items.append(_Item(name, None, kind, dna, fig.mesh.n_vertices, 0.0))
    print(f"spectralpose {__version__} demo: the procedural sample, meshed independently per pose")
    print(f"(poses written to {sample}; the quadruped's are analysed)\n")
    print("Normalized eigenvalues λ_i / λ_1 (paper Table 1)")
    _print_table(items, args.n, "lambda1")
    d = shape_dna_distances(np.stack([it.dna["area"] for it in items]))
    labels = np.array([it.label for it in items])
    same = labels[:, None] == labels[None, :]
    off = ~np.eye(len(items), dtype=bool)
    within, between = d[same & off].max(), d[~same].min()
    print("\nShape-DNA distances (area normalization, index-weighted)")
    _print_distances(items, d)
    print(
        f"\nlargest distance within a model {within:.3f}  <  smallest between models "
        f"{between:.3f}: {'models told apart' if within < between else 'NOT separated'}"
    )
    s = doc["summary"]
    sk, jn = s.get("skeleton"), s.get("joints")
    print(
        f"\nPose analysis of the {len(paths)} quadruped poses: {s['n_parts']} rigid parts, "
        f"{100 * s['articulated_fraction']:.0f} % of the area articulated; skeleton "
        + ("not built" if sk is None else f"with {sk['n_ends']} ends")
        + f", {0 if jn is None else jn['n_joints']} joints"
    )
    print(f"vertices per pose: {', '.join(str(it.n_vertices) for it in items)}")
    print(f"\nreport: {report_dir / 'index.html'}")
    print(f"total time {time.perf_counter() - t0:.1f} s")
    return 0 if within < between else 1


def _add_analysis_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--k-smooth",
        type=int,
        default=130,
        help="curvature low-pass eigenpairs (paper: 130; 0: none)",
    )
    p.add_argument(
        "--curvature-smoothing",
        choices=("heat", "scalar"),
        default="heat",
        help="heat: diffuse the curvature normal and the normal before projecting (default); "
        "scalar: the paper's low-pass of the projected mean curvature",
    )
    p.add_argument(
        "--signal",
        choices=("curvature_range", "rigidity_residual"),
        default="curvature_range",
        help="articulation signal that classifies the vertices (default: the paper's range)",
    )
    p.add_argument(
        "--k",
        type=int,
        default=40,
        help="eigenpairs of each pose's own spectrum (Shape-DNA, skeleton field)",
    )
    p.add_argument("--n-dna", type=int, default=10, help="Shape-DNA length (λ_0 included)")
    p.add_argument("--reference", type=int, default=0, help="index of the reference pose")
    p.add_argument(
        "--up",
        choices=UP_CHOICES,
        default="auto",
        help="vertical axis of the meshes, for the pictures (auto: OBJ's +y convention, "
        "four legs, else the longest extent; the choice is in the report)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip PNGs and coloured PLYs")


def _add_progress_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar on stderr (default: only when stderr is a terminal)",
    )


def _add_output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no warnings")
    _add_progress_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--debug", action="store_true", help="show tracebacks of errors")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="spectralpose", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"spectralpose {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("dna", help="Shape-DNA table, distances and retrieval of mesh files")
    d.add_argument("paths", nargs="+", help="mesh files or folders (walked recursively)")
    d.add_argument("--n", type=int, default=10, help="number of eigenvalues (λ_0 included)")
    d.add_argument("--normalization", choices=("lambda1", "area"), default="lambda1")
    d.add_argument("--csv", help="also write the table to this CSV file")
    d.add_argument("--labels", help="TSV of 'path<TAB>label' rows for retrieval scores")
    d.set_defaults(func=_cmd_dna)

    a = sub.add_parser(
        "analyze",
        help="the whole pipeline on the poses of one model, with a report",
        description="Spectra, Shape-DNA, pose analysis (rigidity map, parts), skeleton and "
        "joints of the poses of one model (one file: spectrum, Shape-DNA and skeleton); writes "
        "results, coloured PLYs, PNG figures and OUT/index.html.",
    )
    a.add_argument("poses", nargs="+", metavar="POSE_FILE", help="mesh files (OBJ/OFF/PLY)")
    a.add_argument("-o", "--output", required=True, metavar="OUT", help="result folder")
    a.add_argument("--jobs", type=int, default=None, help="worker processes (default: CPUs, ≤4)")
    _add_analysis_options(a)
    a.add_argument("--no-rig", action="store_true", help="skip the rig (rig.glb, ...) of a model")
    _add_output_options(a)
    a.set_defaults(func=_cmd_analyze)

    b = sub.add_parser(
        "batch",
        help="analyse a folder of meshes, resumable, locally or on Dask",
        description="One result folder per item (the poses of one model, or one file), "
        "summary.jsonl, a Shape-DNA retrieval table and OUT/index.html. Exit code 1 when any "
        "item failed (the others complete).",
    )
    b.add_argument("folder", metavar="DIR", help="folder of mesh files (walked recursively)")
    b.add_argument("-o", "--output", required=True, metavar="OUT", help="batch result folder")
    b.add_argument(
        "--group-by",
        metavar="folder|pattern:REGEX|tsv:FILE|shrec07",
        help="which files are poses of one model (default: every file alone)",
    )
    b.add_argument("--labels", metavar="TSV", help="'path<TAB>label' rows for retrieval scores")
    b.add_argument("--jobs", type=int, default=1, help="worker processes (or Dask workers)")
    b.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT|dask-local",
        help="run the items on a Dask cluster (needs the 'dask' extra)",
    )
    b.add_argument(
        "--resume",
        action="store_true",
        help="skip items already complete for the same parameters and inputs",
    )
    _add_analysis_options(b)
    b.add_argument("--no-rig", action="store_true", help="skip the rig (rig.glb, ...) of a model")
    _add_output_options(b)
    b.set_defaults(func=_cmd_batch)

    r = sub.add_parser(
        "rig",
        help="a rig learnt from the poses of one model: glTF, BVH, JSON and a report",
        description="Pose analysis of the poses, the reference's skeleton and joints, a rig "
        "(hierarchy, skin weights learnt from the poses) fitted to every pose; writes "
        "OUT/rig.glb (mesh, skin, the poses as key frames, one per second), OUT/rig.bvh, "
        "OUT/rig.json and OUT/index.html.",
    )
    r.add_argument("poses", nargs="+", metavar="POSE_FILE", help="2+ mesh files (OBJ/OFF/PLY)")
    r.add_argument("-o", "--output", required=True, metavar="OUT", help="result folder")
    r.add_argument("--jobs", type=int, default=None, help="worker processes (default: CPUs, ≤4)")
    _add_analysis_options(r)
    _add_output_options(r)
    r.set_defaults(func=_cmd_rig)

    t = sub.add_parser(
        "transfer",
        help="poses of one character carried onto another (no markers): meshes, glTF, report",
        description="A rig learnt from the source poses, each target rigged from its one mesh "
        "like it (limbs matched, knees and elbows copied), every source pose carried onto the "
        "target; writes the target in every pose (OBJ, or PLY for a PLY target), "
        "OUT/transfer.glb, OUT/transfer.json and OUT/index.html (one folder per target when "
        "there are several).",
    )
    t.add_argument("--source", nargs="+", required=True, metavar="POSE", help="2+ source poses")
    t.add_argument("--target", nargs="+", required=True, metavar="MESH", help="target mesh(es)")
    t.add_argument("-o", "--output", required=True, metavar="OUT", help="result folder")
    t.add_argument("--jobs", type=int, default=None, help="worker processes (default: CPUs, ≤4)")
    _add_analysis_options(t)
    _add_output_options(t)
    t.set_defaults(func=_cmd_transfer)

    m = sub.add_parser("demo", help="the README's main job: the full analysis of the sample")
    m.add_argument("-o", "--output", default="demo-output", help="folder for sample and report")
    m.add_argument("--n", type=int, default=8, help="number of eigenvalues (λ_0 included)")
    m.add_argument("--jobs", type=int, default=None, help="worker processes (default: CPUs, ≤4)")
    m.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    _add_progress_option(m)
    m.set_defaults(func=_cmd_demo, debug=False, json=False)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "n", 2) < 2:
        parser.error("--n must be at least 2")
    debug = getattr(args, "debug", False)
    as_json = getattr(args, "json", False)
    if not debug:
        logging.getLogger("distributed").setLevel(logging.ERROR)
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        return 130
    except _UsageError as exc:
        print(f"{parser.prog} {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        if debug:
            traceback.print_exc()
        message = " ".join(str(exc).split()) or repr(exc)
        notes = getattr(exc, "__notes__", None)
        if notes:
            message += f" ({'; '.join(notes)})"
        if as_json:
            print(
                json.dumps(
                    {"status": "failed", "error": {"type": type(exc).__name__, "message": message}}
                )
            )
        print(f"error: {type(exc).__name__}: {message}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
