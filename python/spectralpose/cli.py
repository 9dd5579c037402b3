"""Command line: ``spectralpose dna`` and ``spectralpose demo``.

Exit codes: 0 success, 1 some input failed (the others are still reported), 2 usage error.
Only this module prints.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__
from .dna import retrieval_scores, shape_dna, shape_dna_distances
from .errors import SpectralPoseError
from .mesh import Mesh
from .spectrum import laplace_spectrum

MESH_SUFFIXES = (".obj", ".off", ".ply")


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


def _read_labels(path: Path) -> dict[str, str]:
    labels: dict[str, str] = {}
    with path.open(newline="") as fh:
        for row in csv.reader(fh, delimiter="\t"):
            if not row or row[0].startswith("#"):
                continue
            if len(row) < 2:
                raise ValueError(f"{path}: expected 'path<TAB>label' rows (got {row!r})")
            if row[0].lower() in ("path", "file") and row[1].lower() in ("label", "class"):
                continue
            labels[row[0]] = row[1]
    return labels


def _label_for(path: Path, labels: dict[str, str], tsv: Path) -> str | None:
    for key in (str(path), path.name, path.stem):
        if key in labels:
            return labels[key]
    try:
        rel = str(path.resolve().relative_to(tsv.resolve().parent))
    except ValueError:
        return None
    return labels.get(rel)


def _prepare(mesh: Mesh) -> Mesh:
    topo = mesh.report.topology
    if topo is not None and (topo.n_components > 1 or topo.n_unreferenced_vertices):
        warnings.warn(
            f"{mesh.name}: using the largest of {topo.n_components} components",
            UserWarning,
            stacklevel=2,
        )
        return mesh.largest_component().mesh
    return mesh


def _dna_of(mesh: Mesh, n: int) -> dict[str, np.ndarray]:
    spec = laplace_spectrum(_prepare(mesh), max(n, 2))
    return {
        "lambda1": shape_dna(spec, n, normalization="lambda1"),
        "area": shape_dna(spec, n, normalization="area"),
    }


def _print_table(items: list[_Item], n: int, normalization: str, out=sys.stdout) -> None:
    width = max([len("shape")] + [len(it.name) for it in items])
    head = "  ".join(f"{'λ' + str(i):>8}" for i in range(n))
    print(f"{'shape':<{width}}  {head}", file=out)
    for it in items:
        vals = "  ".join(f"{v:8.2f}" for v in it.dna[normalization])
        print(f"{it.name:<{width}}  {vals}", file=out)


def _print_distances(items: list[_Item], d: np.ndarray, out=sys.stdout) -> None:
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
        labels = _read_labels(Path(args.labels))
    from .io import load_mesh

    items: list[_Item] = []
    failed = 0
    for path, folder_label in files:
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                mesh = load_mesh(path)
                dna = _dna_of(mesh, args.n)
            for w in caught:
                print(_warn_line(w), file=sys.stderr)
        except (SpectralPoseError, ValueError, OSError) as exc:
            failed += 1
            print(f"error: {path}: {type(exc).__name__}: {exc}", file=sys.stderr)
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
            w = csv.writer(fh)
            w.writerow(["shape", "label", "n_vertices"] + [f"lambda{i}" for i in range(args.n)])
            for it in items:
                w.writerow(
                    [it.name, it.label or "", it.n_vertices]
                    + [f"{v:.12g}" for v in it.dna[args.normalization]]
                )
    labelled = [it for it in items if it.label is not None]
    if len(labelled) >= 2 and len({it.label for it in labelled}) >= 2:
        print("\nLeave-one-out retrieval")
        for norm in ("lambda1", "area"):
            dd = shape_dna_distances(np.stack([it.dna[norm] for it in labelled]))
            s = retrieval_scores(dd, [it.label for it in labelled])
            print(
                f"  {norm:<8} NN {s.nearest_neighbor:.3f}  first tier {s.first_tier:.3f}  "
                f"second tier {s.second_tier:.3f}  ({s.n_items} shapes)"
            )
    return 1 if failed else 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from .io import save_mesh
    from .samples import figure_poses

    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    figures = [("quadruped", f) for f in figure_poses(4, kind="quadruped", seed=0)]
    figures += [("humanoid", f) for f in figure_poses(2, kind="humanoid", seed=1)]
    items: list[_Item] = []
    for i, (kind, fig) in enumerate(figures):
        name = f"{kind}-pose{i if kind == 'quadruped' else i - 4}"
        save_mesh(out / f"{name}.obj", fig.mesh)
        t1 = time.perf_counter()
        items.append(_Item(name, None, kind, _dna_of(fig.mesh, args.n), fig.mesh.n_vertices, 0.0))
        items[-1].seconds = time.perf_counter() - t1
    print(f"spectralpose {__version__} demo: Shape-DNA of {len(items)} procedural poses")
    print(f"(poses meshed independently; written to {out})\n")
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
    print(f"\nvertices per pose: {', '.join(str(it.n_vertices) for it in items)}")
    print(f"total time {time.perf_counter() - t0:.1f} s")
    return 0 if within < between else 1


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
    m = sub.add_parser("demo", help="Shape-DNA of procedural sample poses (the README's demo)")
    m.add_argument("-o", "--output", default="demo-output", help="folder for the sample meshes")
    m.add_argument("--n", type=int, default=8, help="number of eigenvalues (λ_0 included)")
    m.set_defaults(func=_cmd_demo)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "n", 2) < 2:
        parser.error("--n must be at least 2")
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        return 130
    except (SpectralPoseError, ValueError, OSError) as exc:
        print(f"error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
