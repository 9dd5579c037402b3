"""This tree's eigensolver against another version of ``spectrum.py``: the same bits? how fast?

    git show main:python/spectralpose/spectral/spectrum.py > /tmp/spectrum_ref.py
    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python \\
        benchmarks/compare_spectrum_bits.py /tmp/spectrum_ref.py --k 130 --rounds 0 \\
        $D/cragl_skinning/cube/cube.obj $D/tosca/victoria/victoria0.off   # D=/work/shared/data

The reference file is loaded as a sibling module of ``spectralpose.spectral.spectrum`` (its
relative imports resolve against this tree), so it must be a ``spectrum.py`` of a compatible
version. For every mesh (its largest component) the reference's k eigenpairs are compared bit
for bit with this tree's at one thread, and at two where the mesh is large enough to split;
``--rounds N`` then times the reference, one thread and two threads side by side (interleaved,
factorization outside the timed region) and prints the medians and their ratios.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
import warnings

import numpy as np


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("reference", help="path of the other spectrum.py")
    p.add_argument("meshes", nargs="+", help="mesh files")
    p.add_argument("--k", type=int, default=130)
    p.add_argument("--tol", type=float, default=1e-8, help="1e-8: the pose analysis' tolerance")
    p.add_argument("--rounds", type=int, default=0)
    args = p.parse_args(argv)

    from spectralpose import load_mesh
    from spectralpose.errors import SpectralPoseError
    from spectralpose.spectral import parallel
    from spectralpose.spectral.spectrum import LaplaceOperator

    name = "spectralpose.spectral._reference_spectrum"
    spec = importlib.util.spec_from_file_location(name, args.reference)
    if spec is None or spec.loader is None:
        p.error(f"reference: cannot load {args.reference}")
    ref = importlib.util.module_from_spec(spec)
    sys.modules[name] = ref
    spec.loader.exec_module(ref)

    for path in args.meshes:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                mesh = load_mesh(path).main_component(what="mesh")
            except SpectralPoseError as exc:
                print(f"{os.path.basename(path)}: skipped ({exc})", flush=True)
                continue
        k = min(args.k, mesh.n_vertices - 2)
        ops = {"reference": ref.LaplaceOperator(mesh), "tree": LaplaceOperator(mesh)}
        base = ops["reference"].spectrum(k, tol=args.tol)
        counts = [1] + ([2] if mesh.n_vertices >= 2 * parallel.MIN_ROWS_PER_THREAD else [])
        line = [f"{os.path.basename(path)} n={mesh.n_vertices} k={k}"]
        for threads in counts:
            got = ops["tree"].spectrum(k, tol=args.tol, threads=threads)
            same = np.array_equal(base.eigenvalues, got.eigenvalues) and np.array_equal(
                base.eigenvectors, got.eigenvectors
            )
            dval = np.max(np.abs(base.eigenvalues - got.eigenvalues))
            dvec = np.max(np.abs(base.eigenvectors - got.eigenvectors))
            line.append(
                f"threads={threads}: bit-identical={same} (values {dval:.1e}, vectors {dvec:.1e})"
            )
        print("; ".join(line), flush=True)
        if args.rounds <= 0:
            continue
        ref_op, tree_op = ops["reference"], ops["tree"]
        runs = {
            "reference": (ref_op, {}),
            "tree-1": (tree_op, {"threads": 1}),
            "tree-2": (tree_op, {"threads": 2}),
        }
        walls: dict[str, list[float]] = {key: [] for key in runs}
        cpus: dict[str, list[float]] = {key: [] for key in runs}
        for _ in range(args.rounds):
            for key, (op, kw) in runs.items():
                t, c = time.perf_counter(), time.process_time()
                op.spectrum(k, tol=args.tol, **kw)
                walls[key].append(time.perf_counter() - t)
                cpus[key].append(time.process_time() - c)  # all threads of the process
        for what, times in (("wall", walls), ("cpu", cpus)):
            med = {key: float(np.median(v)) for key, v in times.items()}
            print(
                f"  {what} medians (s) {', '.join(f'{key} {v:.2f}' for key, v in med.items())}; "
                f"tree-1 / reference {med['tree-1'] / med['reference']:.2f}, "
                f"tree-2 / reference {med['tree-2'] / med['reference']:.2f}; "
                f"load {os.getloadavg()[0]:.1f}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
