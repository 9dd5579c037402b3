"""End-to-end runs: one model's whole pipeline into a result folder, and resumable batches.

:func:`analyze_files` runs the pipeline on the poses of one model (spectra, Shape-DNA, pose
analysis, skeleton, joints, pictures, report) or on one file alone (spectrum, Shape-DNA,
skeleton) and writes a result folder. :func:`run_batch` walks a folder of meshes, groups the
files into items (the poses of one model, or single files), runs :func:`run_item` on each --
in this process, in worker processes, or on a Dask cluster -- and writes one result folder per
item, ``summary.jsonl``, ``batch.json``, a Shape-DNA retrieval table and ``index.html``.

Result folder (``spectralpose analyze -o OUT`` and ``OUT/items/<id>/`` of a batch)::

    result.json             the document below; written last: its presence marks a complete run
    index.html              the report (relative links only; opens from disk)
    analysis.npz            PoseAnalysis.save (models only)
    spectra/<pose>.npz      Spectrum.save of every pose (k = parameters.k)
    skeleton.npz .json .obj Skeleton.save / to_json / to_obj polyline, on the reference pose
    joints.npz .json .obj   Joints of the skeleton (bending peaks for models)
    bones.npy               (n_ref,) int64: the bone (row of Joints.bones) carrying each vertex
                            of the reference pose, -1 where none (Joints.bone_of_vertex)
    meshes/pose<p>_range.ply, pose<p>_parts.ply
                            every pose coloured by the curvature range (the rigidity map, carried
                            through the correspondence) and by rigid part (models only)
    figures/*.png           eigenfunctions.png (Fig. 2), curvature.png (Fig. 4),
                            rigidity_residual.png, parts.png (Fig. 8), skeleton.png (Figs. 7/9)

``result.json`` (schema ``RESULT_SCHEMA``) holds: ``schema``, ``kind`` ("model" or "single"),
``status`` ("ok"), ``created`` (UTC ISO time), ``versions`` (spectralpose, python, numpy, scipy,
igl), ``parameters`` (:class:`BatchParameters` as a dict), ``params_hash`` (SHA-256 over the
parameters, the spectralpose version and the inputs' content hashes; ``--resume`` compares it),
``inputs`` (path, name, size, blake2b, n_vertices, n_faces per pose), ``timings`` (seconds per
stage and ``total``), ``summary`` (see :func:`analyze_files`), ``shape_dna`` (``n``, ``names``,
``lambda1`` and ``area`` rows), ``files`` (relative paths of every output), ``warnings`` (strings)
and ``failed_inputs`` (files of a batch model that could not be read and were left out).

Batch layout: ``OUT/items/<id>/`` (written to a hidden temporary folder, then renamed into place,
so an item folder is either complete or absent), ``OUT/summary.jsonl`` (one JSON line per item:
``item``, ``status`` "ok" | "partial" (a model analysed without the files it could not read)
| "failed", ``computed`` (False when ``--resume`` found it complete), ``kind``, ``label``,
``inputs``, ``n_meshes``, ``folder``, ``seconds``, ``timings``, ``error`` (``{"type",
"message", "traceback"}`` or null), ``failed_inputs`` (``[{"path", "type", "message"}]``),
``params_hash``, ``worker``, ``finished``), ``OUT/batch.json``
(parameters, counts, wall time, throughput), ``OUT/shape_dna.csv``, ``OUT/retrieval.json`` and
``OUT/index.html``.
"""

from __future__ import annotations

import contextlib
import csv
import datetime
import hashlib
import json
import logging
import os
import platform
import re
import secrets
import shutil
import socket
import sys
import time
import traceback
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .errors import SpectralPoseError, check_choice

__all__ = [
    "RESULT_SCHEMA",
    "BatchError",
    "BatchItem",
    "BatchParameters",
    "BatchResult",
    "GroupBy",
    "analyze_files",
    "collect_items",
    "file_digest",
    "params_hash",
    "rand_index",
    "run_batch",
    "run_item",
    "versions",
]

log = logging.getLogger(__name__)

#: Version tag of ``result.json``.
RESULT_SCHEMA = "spectralpose.result/1"
#: Version tag of ``batch.json``.
BATCH_SCHEMA = "spectralpose.batch/1"
#: File suffixes a batch picks up (case-insensitive).
MESH_SUFFIXES = (".obj", ".off", ".ply")
#: SHREC 2007 watertight: 20 models per class, files ``N.off`` numbered from 1.
SHREC07_CLASS_SIZE = 20

GroupBy = str  # "folder", "pattern:REGEX", "tsv:FILE" or "shrec07" (None: each file alone)
Progress = Callable[[str], None]


#: Values of ``--up`` / ``BatchParameters.up``.
UP_CHOICES = ("auto", "x", "y", "z", "-x", "-y", "-z")


class BatchError(SpectralPoseError, ValueError):
    """A batch cannot start: bad folder, grouping or scheduler."""


@dataclass(frozen=True)
class BatchParameters:
    """Every parameter of an item's analysis (stored in ``result.json``, hashed for resume).

    Attributes
    ----------
    k : int
        Eigenpairs of each pose's own spectrum (Shape-DNA, eigenfunction figure, skeleton field).
    n_dna : int
        Shape-DNA length (λ_0 included).
    k_smooth : int or None
        Curvature low-pass of :func:`~spectralpose.analysis.analyze_poses` (paper: 130).
    curvature_smoothing : {"heat", "scalar"}
        How :func:`~spectralpose.analysis.analyze_poses` smooths the mean curvature.
    signal : {"curvature_range", "rigidity_residual"}
        The articulation signal that classifies the vertices.
    reference : int
        Reference pose within a model (index in the item's sorted file list).
    eigenfunctions : tuple of int
        Eigenvector indices drawn on every pose (paper Fig. 2); those ``>= k`` are skipped.
    figures : bool
        Draw PNGs and write coloured PLYs (the report then shows tables only without them).
    up : {"auto", "x", "y", "z", "-x", "-y", "-z"}
        The meshes' vertical axis, for the pictures; "auto": detected per mesh by
        :func:`spectralpose.orientation.detect_ups` (the choice and its rule go to
        ``summary.orientation``).
    """

    k: int = 40
    n_dna: int = 10
    k_smooth: int | None = 130
    curvature_smoothing: Literal["heat", "scalar"] = "heat"
    signal: Literal["curvature_range", "rigidity_residual"] = "curvature_range"
    reference: int = 0
    eigenfunctions: tuple[int, ...] = (3, 5, 10)
    figures: bool = True
    up: Literal["auto", "x", "y", "z", "-x", "-y", "-z"] = "auto"

    def __post_init__(self) -> None:
        if self.n_dna < 2:
            raise ValueError(f"n_dna: needs at least 2 values (got {self.n_dna})")
        if self.k < max(self.n_dna, 2):
            raise ValueError(f"k: must be at least n_dna = {self.n_dna} (got {self.k})")
        if self.k_smooth is not None and self.k_smooth < 1:
            raise ValueError(f"k_smooth: must be positive or None (got {self.k_smooth})")
        check_choice("curvature_smoothing", self.curvature_smoothing, ("heat", "scalar"))
        check_choice("signal", self.signal, ("curvature_range", "rigidity_residual"))
        if self.up not in UP_CHOICES:
            raise ValueError(
                f"up: unknown axis {self.up!r}; pass one of {', '.join(UP_CHOICES)} ('auto': "
                "detected per mesh, spectralpose.orientation)"
            )

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["eigenfunctions"] = list(self.eigenfunctions)
        return d


@dataclass(frozen=True)
class BatchItem:
    """One unit of a batch: the poses of one model (2+ files) or one file alone.

    Attributes
    ----------
    id : str
        Name of the item's result folder (``[A-Za-z0-9._-]``, unique in the batch).
    paths : tuple of str
        Mesh files, in pose order (the reference is ``parameters.reference``).
    label : str or None
        Class label (the group, a TSV label or a sub-folder) for the retrieval scores.
    segmentations : tuple of tuple of str
        Ground-truth face segmentation files per path (Princeton ``.seg``), possibly empty.
    """

    id: str
    paths: tuple[str, ...]
    label: str | None = None
    segmentations: tuple[tuple[str, ...], ...] = ()

    @property
    def kind(self) -> Literal["model", "single"]:
        return "model" if len(self.paths) >= 2 else "single"


@dataclass(frozen=True)
class BatchResult:
    """What :func:`run_batch` did.

    Attributes
    ----------
    records : tuple of dict
        The ``summary.jsonl`` lines, in item order (a documented JSON schema, module docstring).
    retrieval : RetrievalScores or None
        Leave-one-out Shape-DNA retrieval (area normalization) over every analysed file, when
        at least two labels are known.
    wall_seconds : float
    out : Path
    """

    records: tuple[dict[str, Any], ...]
    retrieval: Any
    wall_seconds: float
    out: Path

    @property
    def n_failed(self) -> int:
        """Items that failed or left files out (status "failed" or "partial")."""
        return sum(r["status"] != "ok" for r in self.records)

    @property
    def failures(self) -> list[tuple[str, str, str]]:
        """Every failed file or item: (path or item id, error type, message)."""
        out = []
        for r in self.records:
            if r["status"] == "failed":
                out.append((r["item"], r["error"]["type"], r["error"]["message"]))
            out += [(f["path"], f["type"], f["message"]) for f in r.get("failed_inputs", [])]
        return out

    @property
    def n_computed(self) -> int:
        return sum(bool(r["computed"]) for r in self.records)

    @property
    def ok(self) -> bool:
        return self.n_failed == 0

    @property
    def n_analysed(self) -> int:
        """Mesh files analysed in this run (not taken from an earlier one, not failed)."""
        return sum(
            r["n_meshes"] - len(r.get("failed_inputs", []))
            for r in self.records
            if r["computed"] and r["status"] != "failed"
        )

    @property
    def meshes_per_minute(self) -> float:
        """Mesh files analysed in this run per minute of wall time."""
        return 60.0 * self.n_analysed / self.wall_seconds if self.wall_seconds > 0 else 0.0


# --- small utilities ---------------------------------------------------------------------------
def versions() -> dict[str, str]:
    """Versions of spectralpose and the numerical libraries it runs on."""
    from importlib.metadata import PackageNotFoundError, version

    import scipy

    from . import __version__

    out = {
        "spectralpose": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
    }
    for dist in ("libigl", "cholespy"):
        try:
            out["igl" if dist == "libigl" else dist] = version(dist)
        except PackageNotFoundError:
            out["igl" if dist == "libigl" else dist] = "missing"
    return out


def file_digest(path: str | Path) -> str:
    """blake2b (128-bit) of a file's bytes, hex."""
    h = hashlib.blake2b(digest_size=16)
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def params_hash(parameters: BatchParameters, digests: Sequence[str], kind: str) -> str:
    """The identity of an item's results: parameters, version and input contents."""
    from . import __version__

    payload = json.dumps(
        {
            "parameters": parameters.to_json(),
            "spectralpose": __version__,
            "kind": kind,
            "inputs": list(digests),
        },
        sort_keys=True,
    )
    return hashlib.sha256(payload.encode()).hexdigest()


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to a temporary file beside ``path``, fsync it, then rename it over."""
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    return path


def _save_atomic(save: Callable[[Path], Path], path: Path) -> Path:
    """Run a non-atomic ``save(path)`` onto a temporary name (same suffix), then rename it."""
    tmp = path.with_name(f".{path.stem}.{secrets.token_hex(6)}.tmp{path.suffix}")
    try:
        written = save(tmp)
        os.replace(written, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    return path


def _json_default(o: object) -> object:
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def dumps(doc: object, *, indent: int | None = 2) -> str:
    return json.dumps(doc, indent=indent, default=_json_default, allow_nan=False)


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _safe_id(text: str) -> str:
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._") or "item"
    return s[:120]


def _natural_key(text: str) -> list[object]:
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", text)]


def _unique_names(paths: Sequence[str]) -> list[str]:
    stems = [Path(p).stem for p in paths]
    if len(set(stems)) == len(stems):
        return [_safe_id(s) for s in stems]
    return [f"{i}_{_safe_id(s)}" for i, s in enumerate(stems)]


# --- grouping ----------------------------------------------------------------------------------
def _mesh_files(folder: Path) -> list[Path]:
    files = [
        p
        for p in folder.rglob("*")
        if p.suffix.lower() in MESH_SUFFIXES
        and p.is_file()
        and not any(part.startswith(".") for part in p.relative_to(folder).parts)
    ]
    return sorted(files, key=lambda p: _natural_key(p.relative_to(folder).as_posix()))


def read_label_tsv(path: str | Path) -> dict[str, str]:
    """``path<TAB>label`` rows (``#`` comments and a ``path label`` header allowed)."""
    path = Path(path)
    labels: dict[str, str] = {}
    with path.open(newline="", encoding="utf-8") as fh:
        for n, row in enumerate(csv.reader(fh, delimiter="\t"), start=1):
            if not row or not row[0].strip() or row[0].startswith("#"):
                continue
            if len(row) < 2:
                raise BatchError(
                    f"{path}: line {n} has no label (got {row!r}); write 'path<TAB>label' rows"
                )
            if (
                n == 1
                and row[0].lower() in ("path", "file")
                and row[1].lower() in ("label", "class", "group")
            ):
                continue
            labels[row[0].strip()] = row[1].strip()
    return labels


def _tsv_lookup(labels: dict[str, str], rel: str, path: Path) -> str | None:
    for key in (rel, path.name, path.stem, str(path)):
        if key in labels:
            return labels[key]
    return None


def _shrec07_segmentations(folder: Path, number: int) -> tuple[str, ...]:
    """Princeton segmentation files ``N_k.seg`` of model N near a SHREC07/PSB ``off`` folder."""
    for base in (
        folder.parent / "seg" / str(number),
        folder.parent / "seg" / "Benchmark" / str(number),
        folder / "seg" / str(number),
        folder / "seg" / "Benchmark" / str(number),
    ):
        if base.is_dir():
            files = sorted(base.glob(f"{number}_*.seg"), key=lambda p: _natural_key(p.name))
            if files:
                return tuple(str(p) for p in files)
    return ()


def collect_items(
    folder: str | Path,
    *,
    group_by: GroupBy | None = None,
    labels: str | Path | None = None,
    on_ignored: Callable[[str], None] | None = None,
) -> list[BatchItem]:
    """The items of a batch over ``folder`` (walked recursively; hidden paths skipped).

    Parameters
    ----------
    folder : str or Path
    group_by : str, optional
        ``None``: every file is an item of its own. ``"folder"``: files in the same sub-folder are
        poses of one model (files directly in ``folder`` form a group named after it).
        ``"pattern:REGEX"``: the model is the first capture group (or the group named
        ``model``) of ``re.search(REGEX, relative_path)``; unmatched files are ignored.
        ``"tsv:FILE"``: ``path<TAB>model`` rows (path relative to ``folder``, or a file name);
        files not listed are ignored. ``"shrec07"``: files ``N.off`` with class
        ``(N - 1) // 20 + 1``; Princeton segmentation ground truth (``../seg/N/N_k.seg``) is
        attached when present; other files are ignored.
        A group of one file is analysed like a single file.
    labels : str or Path, optional
        TSV of ``path<TAB>label`` rows labelling single files for the retrieval scores (by
        default a file's label is its group, or its sub-folder when files lie in 2+ of them).
    on_ignored : callable, optional
        Called with one message per ignored file.

    Returns
    -------
    list of BatchItem
        In natural order of the group names (files in natural order inside a group).
    """
    root = Path(folder)
    if not root.is_dir():
        raise BatchError(f"DIR: not a folder ({str(root)!r}); pass a folder of mesh files")
    files = _mesh_files(root)
    if not files:
        raise BatchError(
            f"DIR: no mesh files ({', '.join(MESH_SUFFIXES)}) under {str(root)!r}; check the path"
        )
    ignore = on_ignored or (lambda msg: log.warning("%s", msg))
    rel = {p: p.relative_to(root).as_posix() for p in files}
    segs: dict[Path, tuple[str, ...]] = {}
    groups: dict[str, list[Path]] = {}
    if group_by is None or group_by == "none":
        groups = {}
    elif group_by == "folder":
        for p in files:
            parent = Path(rel[p]).parent.as_posix()
            groups.setdefault(root.resolve().name if parent == "." else parent, []).append(p)
    elif group_by.startswith("pattern:"):
        try:
            rx = re.compile(group_by[len("pattern:") :])
        except re.error as exc:
            raise BatchError(
                f"--group-by: bad regular expression ({exc}); fix the pattern"
            ) from None
        if rx.groups == 0:
            raise BatchError(
                "--group-by: the pattern needs a capture group naming the model, e.g. "
                "'pattern:^(\\w+)_pose'"
            )
        for p in files:
            m = rx.search(rel[p])
            key = m and (m.groupdict().get("model") or m.group(1))
            if not key:
                ignore(f"{rel[p]}: does not match the grouping pattern; ignored")
                continue
            groups.setdefault(key, []).append(p)
    elif group_by.startswith("tsv:"):
        table = read_label_tsv(group_by[len("tsv:") :])
        for p in files:
            key = _tsv_lookup(table, rel[p], p)
            if key is None:
                ignore(f"{rel[p]}: not listed in the grouping TSV; ignored")
                continue
            groups.setdefault(key, []).append(p)
    elif group_by == "shrec07":
        for p in files:
            m = re.fullmatch(r"(\d+)\.off", p.name, flags=re.I)
            if not m or int(m.group(1)) < 1:
                ignore(f"{rel[p]}: not a SHREC07 'N.off' file; ignored")
                continue
            number = int(m.group(1))
            groups.setdefault(f"class{(number - 1) // SHREC07_CLASS_SIZE + 1:02d}", []).append(p)
            segs[p] = _shrec07_segmentations(p.parent, number)
    else:
        raise BatchError(
            f"--group-by: unknown grouping {group_by!r}; use folder, pattern:REGEX, tsv:FILE "
            "or shrec07"
        )

    label_table = read_label_tsv(labels) if labels else {}
    folders = {Path(rel[p]).parent.as_posix() for p in files}
    items: list[BatchItem] = []
    if groups:
        for key in sorted(groups, key=_natural_key):
            ps = groups[key]
            if len(ps) == 1:
                p = ps[0]
                items.append(BatchItem(_safe_id(key), (str(p),), key, (segs.get(p, ()),)))
            else:
                items.append(
                    BatchItem(
                        _safe_id(key),
                        tuple(str(p) for p in ps),
                        key,
                        tuple(segs.get(p, ()) for p in ps),
                    )
                )
    else:
        for p in files:
            r = rel[p]
            label = _tsv_lookup(label_table, r, p) if label_table else None
            if label is None and len(folders) >= 2:
                label = Path(r).parent.as_posix()
            items.append(BatchItem(_safe_id(str(Path(r).with_suffix(""))), (str(p),), label))
    seen: dict[str, int] = {}
    out = []
    for it in items:  # unique ids (a.obj and a.off, or groups whose names sanitize alike)
        n = seen.get(it.id, 0)
        seen[it.id] = n + 1
        out.append(
            it if n == 0 else BatchItem(f"{it.id}-{n}", it.paths, it.label, it.segmentations)
        )
    return out


# --- the pipeline of one item -------------------------------------------------------------------
def rand_index(a: np.ndarray, b: np.ndarray) -> float:
    """Rand index of two labelings of the same items (1 = identical partitions)."""
    a = np.asarray(a)
    b = np.asarray(b)
    n = a.shape[0]
    if n < 2:
        return 1.0
    _, ia = np.unique(a, return_inverse=True)
    _, ib = np.unique(b, return_inverse=True)
    pair = ia.astype(np.int64) * (int(ib.max()) + 1) + ib
    _, nij = np.unique(pair, return_counts=True)

    def c2(x: np.ndarray) -> float:
        x = x.astype(np.float64)
        return float((x * (x - 1.0) / 2.0).sum())

    same_both = c2(nij)
    same_a, same_b = c2(np.bincount(ia)), c2(np.bincount(ib))
    total = n * (n - 1) / 2.0
    return 1.0 - (same_a + same_b - 2.0 * same_both) / total


def _face_labels(faces: np.ndarray, labels: np.ndarray) -> np.ndarray:
    a, b, c = labels[faces].T
    return np.where((a == b) | (a == c), a, np.where(b == c, b, a))


def _segmentation_scores(analysis: Any, segmentations: Sequence[Sequence[str]]) -> dict | None:
    """Rand index of the rigid parts (on faces) against every ground-truth segmentation."""
    per_pose = []
    for p, files in enumerate(segmentations):
        if not files:
            continue
        mesh = analysis.meshes[p]
        faces = _face_labels(mesh.faces, analysis.labels_on(p))
        scores = []
        for f in files:
            gt = np.loadtxt(f, dtype=np.int64, ndmin=1)
            if gt.shape[0] != mesh.n_faces:
                continue  # a face count that differs (largest component taken): not comparable
            scores.append(rand_index(faces, gt))
        if scores:
            per_pose.append(
                {
                    "pose": p,
                    "n_segmentations": len(scores),
                    "rand_index_mean": float(np.mean(scores)),
                }
            )
    if not per_pose:
        return None
    return {
        "metric": "Rand index of the rigid parts (articulated band as one more label) against "
        "each Princeton human segmentation, on faces; 1 = identical",
        "n_poses": len(per_pose),
        "rand_index_mean": float(np.mean([r["rand_index_mean"] for r in per_pose])),
        "per_pose": per_pose,
    }


class _Steps:
    def __init__(self, progress: Progress | None) -> None:
        self.progress = progress
        self.timings: dict[str, float] = {}
        self._t = time.perf_counter()
        self._name: str | None = None

    def __call__(self, name: str) -> None:
        self.done()
        self._name = name
        if self.progress is not None:
            self.progress(name)

    def done(self) -> None:
        now = time.perf_counter()
        if self._name is not None:
            self.timings[self._name] = self.timings.get(self._name, 0.0) + now - self._t
        self._t = now
        self._name = None


def analyze_steps(n_files: int, *, figures: bool = True) -> list[str]:
    """The stage names :func:`analyze_files` reports through ``progress``, in order."""
    steps = ["load"]
    if n_files >= 2:
        steps.append("pose analysis")  # its spectra are reused by the next stage
    steps += ["spectra", "skeleton", "joints"]
    if figures:
        steps.append("figures")
    steps.append("report")
    return steps


def analyze_files(
    paths: Sequence[str | Path],
    out: str | Path,
    *,
    parameters: BatchParameters | None = None,
    jobs: int | None = 1,
    progress: Progress | None = None,
    segmentations: Sequence[Sequence[str]] = (),
    label: str | None = None,
    digests: Sequence[str] | None = None,
    skip_bad: bool = False,
) -> dict[str, Any]:
    """Run the whole pipeline on the poses of one model (or on one file) and write ``out``.

    Two or more files: spectra and Shape-DNA of every pose, :func:`analyze_poses` (rigidity
    map, parts), the skeleton of the reference pose and its joints (peaks of the skeleton's
    bending across the poses, :func:`~spectralpose.joints.skeleton_bending`). One file: its
    spectrum, Shape-DNA and skeleton (joints from the skeleton alone). Pictures, coloured PLYs
    and ``index.html`` follow unless ``parameters.figures`` is False. ``result.json`` is
    written last.

    Parameters
    ----------
    paths : sequence of str or Path
        Mesh files (OBJ/OFF/PLY); the poses of one model, reference at ``parameters.reference``.
    out : str or Path
        Result folder (created; files of the same names are replaced).
    parameters : BatchParameters, optional
    jobs : int or None, default 1
        Worker processes inside :func:`analyze_poses` (None: its default).
    progress : callable, optional
        Called with each stage name of :func:`analyze_steps` as it starts.
    segmentations : sequence of sequence of str
        Ground-truth face segmentations per pose (Princeton ``.seg``), scored when given.
    label : str, optional
        Class label recorded in the document.
    digests : sequence of str, optional
        The inputs' :func:`file_digest` (computed when missing).
    skip_bad : bool, default False
        A file that cannot be read is left out (listed in ``failed_inputs`` with its error)
        and the others are analysed (one left: as a single file); by default it raises.

    Returns
    -------
    dict
        The ``result.json`` document (module docstring). ``summary`` holds ``n_poses``,
        ``reference``, ``n_vertices``, and for models ``signal``, ``threshold``, ``n_parts``,
        ``articulated_fraction`` (share of the reference's *area*; ``articulated_vertex_fraction``
        is the share of its vertices), ``part_area_fractions`` (area share of each rigid part,
        the parts legend's numbers), ``orientation`` (per pose: ``up``, ``rule``, ``detail``,
        with figures), ``shape_dna_distance`` (relative, per pose), ``segmentation``
        (or null); for both ``skeleton`` (``n_nodes``, ``n_ends``, ``n_branches``,
        ``n_cycles``) and ``joints`` (``n_joints``, ``n_bones``, ``method``, ``signal``) or
        null when no skeleton could be built (the reason is in ``warnings``).

    Raises
    ------
    MeshFileError, InvalidMeshError, OSError
        When a file cannot be read or fails the mesh gate.
    ValueError, SpectralPoseError
        When the analysis cannot run (too few vertices for the parameters, ...).
    """
    from . import __version__
    from .dna import shape_dna
    from .io import load_mesh
    from .joints import detect_joints
    from .skeleton import extract_skeleton
    from .spectrum import laplace_spectrum

    params = parameters or BatchParameters()
    sources: list[str] = [str(p) for p in paths]
    if not sources:
        raise ValueError("paths: no mesh file given")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    n = len(sources)
    if n >= 2 and not -n <= params.reference < n:
        raise ValueError(f"reference: index {params.reference} out of range for {n} poses")
    ref = params.reference % n if n >= 2 else 0
    names = _unique_names(sources)
    steps = _Steps(progress)
    t_start = time.perf_counter()
    caught: list[str] = []

    def note(w: warnings.WarningMessage) -> None:
        caught.append(f"{type(w.message).__name__}: {w.message}")

    from threadpoolctl import threadpool_limits

    # one BLAS thread: the dense work here is small blocks (k ≤ a few hundred), where threaded
    # BLAS only spins; measured 2.0 s → 0.05 s for laplace_spectrum(k=40) at 2.4k vertices on a
    # loaded 2-core machine. Parallelism comes from processes (jobs) instead.
    with warnings.catch_warnings(record=True) as record, threadpool_limits(1):
        warnings.simplefilter("always")
        steps("load")
        digests = list(digests) if digests is not None else [file_digest(p) for p in sources]
        hash_kind = "model" if n >= 2 else "single"
        all_digests = list(digests)
        failed_inputs: list[dict[str, str]] = []
        loaded: list[Any] = []
        for i, p in enumerate(sources):
            try:
                loaded.append(load_mesh(p, name=names[i]))
            except Exception as exc:
                if not skip_bad or n < 2:
                    raise
                failed_inputs.append({"path": p, **_error_info(exc)})
                loaded.append(None)
        if failed_inputs:
            good = [i for i, m in enumerate(loaded) if m is not None]
            if not good:
                raise ValueError(
                    f"paths: none of the {n} files could be read (first: "
                    f"{failed_inputs[0]['type']}: {failed_inputs[0]['message']})"
                )
            if ref not in good:
                warnings.warn(
                    f"reference: {names[ref]} could not be read; {names[good[0]]} is the "
                    "reference instead",
                    stacklevel=1,
                )
                ref = good[0]
            ref = good.index(ref)
            sources = [sources[i] for i in good]
            names = [names[i] for i in good]
            digests = [digests[i] for i in good]
            if segmentations:
                segmentations = [segmentations[i] for i in good]
            loaded = [loaded[i] for i in good]
            n = len(sources)
            if n < 2:
                ref = 0
        meshes = [m.main_component(what=m.name or f"meshes[{i}]") for i, m in enumerate(loaded)]
        inputs = [
            {
                "path": p,
                "name": names[i],
                "size": os.path.getsize(p),
                "blake2b": digests[i],
                "n_vertices": loaded[i].n_vertices,
                "n_faces": loaded[i].n_faces,
                "n_vertices_analysed": meshes[i].n_vertices,
            }
            for i, p in enumerate(sources)
        ]
        k_need = max(params.k, params.n_dna)
        small = min(m.n_vertices for m in meshes)
        if k_need >= small:
            raise ValueError(
                f"k: {k_need} eigenpairs need more vertices than the smallest mesh has "
                f"({small}); lower --k"
            )
        analysis = None
        if n >= 2:
            from .analysis import analyze_poses

            steps("pose analysis")
            analysis = analyze_poses(
                meshes,
                reference=ref,
                k_smooth=params.k_smooth,
                curvature_smoothing=params.curvature_smoothing,
                signal=params.signal,
                jobs=jobs,
            )
        steps("spectra")
        if (
            analysis is not None
            and analysis.spectra is not None
            and all(s.k >= k_need for s in analysis.spectra)
        ):
            # the analysis' spectra (same meshes, more pairs): truncated, not recomputed
            spectra = [s.truncated(k_need) for s in analysis.spectra]
        else:
            spectra = [laplace_spectrum(m, k_need) for m in meshes]
        (out / "spectra").mkdir(exist_ok=True)
        spectrum_files = []
        for name, s in zip(names, spectra, strict=True):
            spectrum_files.append(f"spectra/{name}.npz")
            s.save(out / "spectra" / f"{name}.npz")
        dna_l1 = np.stack([shape_dna(s, params.n_dna, normalization="lambda1") for s in spectra])
        dna_area = np.stack([shape_dna(s, params.n_dna, normalization="area") for s in spectra])

        files: dict[str, Any] = {"spectra": spectrum_files}
        summary: dict[str, Any] = {
            "n_poses": n,
            "reference": ref,
            "reference_name": names[ref],
            "n_vertices": [m.n_vertices for m in meshes],
        }
        if analysis is not None:
            analysis.save(out / "analysis.npz")
            files["analysis"] = "analysis.npz"
            summary.update(
                {
                    "signal": analysis.parameters.signal,
                    "threshold": _finite(analysis.threshold),
                    "n_parts": analysis.n_parts,
                    "articulated_fraction": float(
                        np.sum(spectra[ref].mass[analysis.articulated]) / spectra[ref].area
                    ),
                    "articulated_vertex_fraction": float(analysis.articulated.mean()),
                    "part_area_fractions": [float(x) for x in analysis.part_area_fractions],
                    "shape_dna_distance": [float(x) for x in analysis.shape_dna_distance],
                    "analysis_timings": analysis.timings,
                    "segmentation": _segmentation_scores(analysis, segmentations)
                    if any(segmentations)
                    else None,
                }
            )

        steps("skeleton")
        skel = joints = None
        ref_mesh = meshes[ref] if analysis is None else analysis.reference
        try:
            skel = extract_skeleton(ref_mesh, spectrum=spectra[ref])
        except (SpectralPoseError, ValueError) as exc:
            warnings.warn(f"skeleton: not built ({type(exc).__name__}: {exc})", stacklevel=1)
        if skel is not None:
            _save_atomic(skel.save, out / "skeleton.npz")
            write_text_atomic(out / "skeleton.json", skel.to_json())
            _save_atomic(skel.to_obj, out / "skeleton.obj")
            files["skeleton"] = {
                "npz": "skeleton.npz",
                "json": "skeleton.json",
                "obj": "skeleton.obj",
            }
            summary["skeleton"] = {
                "n_nodes": skel.n_nodes,
                "n_ends": len(skel.ends),
                "n_branches": len(skel.branches),
                "n_cycles": skel.n_cycles,
                "field": skel.info.get("field"),
            }
        else:
            summary["skeleton"] = None
        steps("joints")
        if skel is not None:
            try:
                joints = detect_joints(skel, analysis)
            except (SpectralPoseError, ValueError) as exc:
                warnings.warn(f"joints: not found ({type(exc).__name__}: {exc})", stacklevel=1)
        if joints is not None:
            _save_atomic(joints.save, out / "joints.npz")
            write_text_atomic(out / "joints.json", joints.to_json())
            _save_atomic(joints.to_obj, out / "joints.obj")
            assert skel is not None
            bones = joints.bone_of_vertex(skel)

            def save_bones(path: Path) -> Path:
                np.save(path, bones)
                return path

            _save_atomic(save_bones, out / "bones.npy")
            files["joints"] = {
                "npz": "joints.npz",
                "json": "joints.json",
                "obj": "joints.obj",
                "bones": "bones.npy",
            }
            summary["joints"] = {
                "n_joints": joints.n_joints,
                "n_bones": int(joints.bones.shape[0]),
                "method": joints.method,
                "signal": joints.signal,
                "kinds": {
                    str(k): int(c)
                    for k, c in zip(*np.unique(joints.kind, return_counts=True), strict=True)
                },
            }
        else:
            summary["joints"] = None

        if params.figures:
            from . import report

            steps("figures")
            drawn = meshes if analysis is None else analysis.meshes
            ups = report.orientations(drawn, sources, params.up)
            summary["orientation"] = [
                {"name": nm, **u.to_json()} for nm, u in zip(names, ups, strict=True)
            ]
            files["figures"], files["meshes"] = report.write_figures(
                out,
                meshes=drawn,
                names=names,
                spectra=spectra,
                analysis=analysis,
                skeleton=skel,
                joints=joints,
                eigenfunctions=params.eigenfunctions,
                up=[u.up for u in ups],
            )
        for w in record:
            note(w)

    steps("report")
    files["report"] = "index.html"
    files["result"] = "result.json"
    kind = "model" if n >= 2 else "single"
    doc: dict[str, Any] = {
        "schema": RESULT_SCHEMA,
        "kind": kind,
        "status": "ok",
        "label": label,
        "created": _now(),
        "versions": versions(),
        "spectralpose": __version__,
        "parameters": params.to_json(),
        "params_hash": params_hash(params, all_digests, hash_kind),
        "inputs": inputs,
        "timings": {},
        "summary": summary,
        "shape_dna": {
            "n": params.n_dna,
            "names": names,
            "lambda1": dna_l1.tolist(),
            "area": dna_area.tolist(),
        },
        "files": files,
        "warnings": caught,
        "failed_inputs": failed_inputs,
    }
    from . import report

    doc["timings"] = {**steps.timings, "total": time.perf_counter() - t_start}
    report.write_item_report(out, doc)
    steps.done()
    doc["timings"] = {**steps.timings, "total": time.perf_counter() - t_start}
    write_text_atomic(out / "result.json", dumps(doc))
    return doc


# --- one item of a batch ----------------------------------------------------------------------
def _existing(final: Path, expected_hash: str) -> dict[str, Any] | None:
    try:
        doc = json.loads((final / "result.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if doc.get("status") == "ok" and doc.get("params_hash") == expected_hash:
        return doc
    return None


def _install(tmp: Path, final: Path) -> None:
    """Rename the finished temporary folder into place (replacing an older result)."""
    old = None
    if final.exists():
        old = final.with_name(f".{final.name}.old-{secrets.token_hex(4)}")
        os.replace(final, old)
    os.replace(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _error_info(exc: BaseException) -> dict[str, str]:
    text = " ".join(str(exc).split())
    message = text or repr(exc)
    notes = getattr(exc, "__notes__", None)
    if notes:
        message += f" ({'; '.join(notes)})"
    return {"type": type(exc).__name__, "message": message}


def _status(doc: dict[str, Any]) -> dict[str, Any]:
    """``status`` and ``failed_inputs`` of a record from its result document."""
    failed = doc.get("failed_inputs") or []
    return {"status": "partial" if failed else "ok", "failed_inputs": failed}


def run_item(
    item: BatchItem,
    out: str | Path,
    parameters: BatchParameters,
    *,
    resume: bool = False,
) -> dict[str, Any]:
    """Analyse one batch item into ``out/items/<id>`` and return its ``summary.jsonl`` record.

    Never raises for a bad input: the error's type and message go into the record (status
    "failed"). BLAS runs on one thread. The result folder is built in a hidden temporary folder
    and renamed into place, so it is complete or absent. With ``resume``, an existing result
    with the same :func:`params_hash` is returned as is (``computed`` False).

    This is the task function of every executor (in process, worker processes, Dask).
    """
    from threadpoolctl import threadpool_limits

    t0 = time.perf_counter()
    items_dir = Path(out) / "items"
    final = items_dir / item.id
    record = _failed_record(item, worker=f"{socket.gethostname()}:{os.getpid()}")
    tmp: Path | None = None
    try:
        digests = [file_digest(p) for p in item.paths]
        record["params_hash"] = h = params_hash(parameters, digests, item.kind)
        if resume and (doc := _existing(final, h)) is not None:
            record.update(
                _status(doc),
                computed=False,
                seconds=doc["timings"].get("total", 0.0),
                timings=doc["timings"],
                finished=doc.get("created"),
            )
            return record
        items_dir.mkdir(parents=True, exist_ok=True)
        tmp = items_dir / f".{item.id}.tmp-{os.getpid()}-{secrets.token_hex(4)}"
        tmp.mkdir()
        with threadpool_limits(1):
            doc = analyze_files(
                item.paths,
                tmp,
                parameters=parameters,
                jobs=1,
                segmentations=item.segmentations,
                label=item.label,
                digests=digests,
                skip_bad=True,
            )
        _install(tmp, final)
        tmp = None
        record.update(_status(doc), timings=doc["timings"])
    except Exception as exc:  # a bad file fails alone: record it, never raise
        record["error"] = {**_error_info(exc), "traceback": traceback.format_exc(limit=8)}
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        record["seconds"] = (
            record["seconds"] if not record["computed"] else time.perf_counter() - t0
        )
        record["finished"] = record["finished"] or _now()
    return record


# --- executors ----------------------------------------------------------------------------------
def _worker_init() -> None:  # pragma: no cover - runs in the worker processes
    """One BLAS thread per worker; die with the parent (Linux) so kill -9 leaves no orphan."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:
        pass
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes
            import signal

            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def _failed_record(
    item: BatchItem,
    *,
    worker: str | None = None,
    error: dict[str, str] | None = None,
    finished: str | None = None,
) -> dict[str, Any]:
    """The summary record of an item before (or instead of) its computation: status "failed"."""
    return {
        "item": item.id,
        "status": "failed",
        "computed": True,
        "kind": item.kind,
        "label": item.label,
        "inputs": list(item.paths),
        "n_meshes": len(item.paths),
        "folder": f"items/{item.id}",
        "seconds": 0.0,
        "timings": {},
        "error": error,
        "failed_inputs": [],
        "params_hash": None,
        "worker": worker,
        "finished": finished,
    }


def _crashed(item: BatchItem, exc: BaseException) -> dict[str, Any]:
    error = {"type": type(exc).__name__, "message": str(exc) or "worker crashed"}
    return _failed_record(item, error=error, finished=_now())


def _largest_first(items: Sequence[BatchItem]) -> list[BatchItem]:
    """Items by decreasing input size (bytes): the longest tasks start first, so the last one
    to finish is short (a 10-pose model started last would idle the other workers)."""

    def size(it: BatchItem) -> int:
        total = 0
        for p in it.paths:
            with contextlib.suppress(OSError):
                total += os.path.getsize(p)
        return total

    return sorted(items, key=lambda it: -size(it))


def _run_local(
    items: Sequence[BatchItem], out: Path, params: BatchParameters, resume: bool, jobs: int
) -> Iterable[dict[str, Any]]:
    if jobs <= 1 or len(items) <= 1:
        for it in items:
            yield run_item(it, out, params, resume=resume)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("forkserver" if sys.platform.startswith("linux") else None)
    retry: list[BatchItem] = []
    with ProcessPoolExecutor(
        max_workers=min(jobs, len(items)), mp_context=ctx, initializer=_worker_init
    ) as pool:
        futures = {
            pool.submit(run_item, it, out, params, resume=resume): it
            for it in _largest_first(items)
        }
        for fut in as_completed(futures):
            try:
                yield fut.result()
            except BrokenProcessPool:
                retry.append(futures[fut])
    # a worker died (a crash in native code, out of memory): run the rest one per process so a
    # crash takes down only its own item
    for it in retry:
        with ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=_worker_init) as pool:
            try:
                yield pool.submit(run_item, it, out, params, resume=resume).result()
            except BrokenProcessPool as exc:
                yield _crashed(it, exc)


def _dask_client(scheduler: str, jobs: int) -> tuple[Any, Any]:
    """A connected Dask client (and the LocalCluster it owns, for ``"dask-local"``)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise BatchError(
            "--scheduler: needs dask.distributed, which is not installed; "
            "pip install 'spectralpose[dask]' (or 'dask[distributed]')"
        ) from None
    if scheduler == "dask-local":
        import dask

        # hand a worker its next task only when it is free (no tasks queued on busy workers):
        # items are few and long, so a queue behind a 10-pose model would idle the others
        with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}):
            cluster = LocalCluster(
                n_workers=max(1, jobs),
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=logging.WARNING,
            )
        return Client(cluster), cluster
    if not re.match(r"^[a-z]+://", scheduler):
        raise BatchError(f"--scheduler: expected tcp://HOST:PORT or dask-local (got {scheduler!r})")
    try:
        return Client(scheduler, timeout="20s"), None
    except (OSError, TimeoutError) as exc:
        raise BatchError(f"--scheduler: cannot reach {scheduler} ({exc})") from None


def _run_dask(
    items: Sequence[BatchItem],
    out: Path,
    params: BatchParameters,
    resume: bool,
    connection: tuple[Any, Any],
) -> Iterable[dict[str, Any]]:
    from distributed import as_completed

    client, cluster = connection
    try:
        client.run(_worker_init_dask)
        order = _largest_first(items)
        futures = {
            client.submit(
                run_item,
                it,
                str(out),
                params,
                resume=resume,
                pure=False,
                priority=len(order) - rank,  # higher runs sooner: largest first
            ): it
            for rank, it in enumerate(order)
        }
        for fut in as_completed(list(futures)):
            try:
                yield fut.result()
            except Exception as exc:  # KilledWorker, lost connection: that item fails alone
                yield _crashed(futures[fut], exc)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _worker_init_dask() -> None:  # pragma: no cover - runs on the Dask workers
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


# --- the batch --------------------------------------------------------------------------------
def _clean_stale(items_dir: Path) -> None:
    """Remove temporary folders a killed run left behind."""
    if not items_dir.is_dir():
        return
    for p in items_dir.iterdir():
        if p.name.startswith(".") and (".tmp-" in p.name or ".old-" in p.name) and p.is_dir():
            shutil.rmtree(p, ignore_errors=True)


def _retrieval(
    records: Sequence[dict[str, Any]], out: Path, items: dict[str, BatchItem], n_dna: int
) -> tuple[Any, dict[str, Any]]:
    """Shape-DNA of every analysed file, the distance matrix, nearest neighbours and scores."""
    from .dna import retrieval_scores, shape_dna_distances

    names: list[str] = []
    labels: list[str | None] = []
    items_of: list[str] = []
    rows_area: list[list[float]] = []
    rows_l1: list[list[float]] = []
    for r in records:
        if r["status"] == "failed":
            continue
        try:
            doc = json.loads((out / r["folder"] / "result.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        dna = doc["shape_dna"]
        if dna["n"] != n_dna:
            continue
        for i, inp in enumerate(doc["inputs"]):
            names.append(f"{r['item']}/{inp['name']}" if doc["kind"] == "model" else r["item"])
            labels.append(items[r["item"]].label)
            items_of.append(r["item"])
            rows_area.append(dna["area"][i])
            rows_l1.append(dna["lambda1"][i])
    result: dict[str, Any] = {
        "normalization": "area",
        "n": n_dna,
        "names": names,
        "labels": labels,
        "items": items_of,
        "scores": None,
        "nearest": [],
    }
    scores = None
    if len(names) >= 2:
        d = shape_dna_distances(np.asarray(rows_area))
        dd = d + np.diag(np.full(len(names), np.inf))
        nn = np.argmin(dd, axis=1)
        result["nearest"] = [
            {
                "name": names[i],
                "label": labels[i],
                "nearest": names[int(nn[i])],
                "nearest_label": labels[int(nn[i])],
                "distance": float(d[i, nn[i]]),
            }
            for i in range(len(names))
        ]
        known = [i for i, lab in enumerate(labels) if lab is not None]
        if len(known) >= 2 and len({labels[i] for i in known}) >= 2:
            sel = np.asarray(known)
            all_scores = {}
            for norm, rows in (("area", rows_area), ("lambda1", rows_l1)):
                dn = shape_dna_distances(np.asarray(rows)[sel])
                s = retrieval_scores(dn, [labels[i] for i in known])
                all_scores[norm] = asdict(s)
                if norm == "area":
                    scores = s
            result["scores"] = all_scores
        np.savez_compressed(
            out / "shape_dna_distances.npz",
            distances=d,
            names=np.asarray(names, dtype=str),
        )
    lines = ["name,item,label," + ",".join(f"lambda{i}" for i in range(n_dna))]
    for i, name in enumerate(names):
        lines.append(
            f"{name},{items_of[i]},{labels[i] or ''}," + ",".join(f"{v:.12g}" for v in rows_area[i])
        )
    write_text_atomic(out / "shape_dna.csv", "\n".join(lines) + "\n")
    write_text_atomic(out / "retrieval.json", dumps(result))
    return scores, result


def run_batch(
    folder: str | Path,
    out: str | Path,
    *,
    group_by: GroupBy | None = None,
    labels: str | Path | None = None,
    parameters: BatchParameters | None = None,
    jobs: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    on_ignored: Callable[[str], None] | None = None,
    on_items: Callable[[int], None] | None = None,
) -> BatchResult:
    """Analyse every item of ``folder`` (see :func:`collect_items`) into ``out``.

    Parameters
    ----------
    folder, group_by, labels
        As in :func:`collect_items`.
    out : str or Path
        The batch folder (created): ``items/<id>/`` per item, ``summary.jsonl``, ``batch.json``,
        ``shape_dna.csv``, ``retrieval.json``, ``index.html`` (module docstring).
    parameters : BatchParameters, optional
    jobs : int, default 1
        Worker processes (1: in this process); with a scheduler, the LocalCluster's workers.
    scheduler : str, optional
        ``"tcp://HOST:PORT"`` of a Dask scheduler, or ``"dask-local"`` for a LocalCluster on
        loopback (needs the ``dask`` extra). The workers must see ``folder`` and ``out`` at the
        same paths (a shared file system).
    resume : bool, default False
        Skip items whose result folder holds a complete result of the same parameters and
        inputs; temporary folders of a killed run are removed first.
    on_record : callable, optional
        Called with each ``summary.jsonl`` record as its item finishes (progress display).
    on_ignored : callable, optional
        Called with a message per file the grouping ignores.
    on_items : callable, optional
        Called with the number of items once they are known (before any runs).

    Returns
    -------
    BatchResult
        ``ok`` is False when any item failed; the others are complete all the same.
    """
    params = parameters or BatchParameters()
    if jobs < 1:
        raise BatchError(f"--jobs: must be at least 1 (got {jobs})")
    items = collect_items(folder, group_by=group_by, labels=labels, on_ignored=on_ignored)
    if on_items is not None:
        on_items(len(items))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    items_dir = out / "items"
    items_dir.mkdir(exist_ok=True)
    _clean_stale(items_dir)
    t0 = time.perf_counter()
    summary_path = out / "summary.jsonl"
    records: dict[str, dict[str, Any]] = {}
    runner = (
        _run_local(items, out, params, resume, jobs)
        if scheduler is None
        else _run_dask(items, out, params, resume, _dask_client(scheduler, jobs))
    )
    # summary.jsonl grows line by line (flushed, fsynced) so a killed batch keeps its record; it
    # is rewritten in item order at the end
    with open(summary_path, "w", encoding="utf-8") as fh:
        for rec in runner:
            records[rec["item"]] = rec
            fh.write(dumps(rec, indent=None) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
            if on_record is not None:
                on_record(rec)
    ordered = tuple(records[it.id] for it in items if it.id in records)
    write_text_atomic(summary_path, "".join(dumps(r, indent=None) + "\n" for r in ordered))
    wall = time.perf_counter() - t0
    scores, retrieval = _retrieval(ordered, out, {it.id: it for it in items}, params.n_dna)
    result = BatchResult(ordered, scores, wall, out)
    batch_doc = {
        "schema": BATCH_SCHEMA,
        "created": _now(),
        "folder": str(folder),
        "group_by": group_by,
        "parameters": params.to_json(),
        "versions": versions(),
        "jobs": jobs,
        "scheduler": scheduler,
        "resume": resume,
        "n_items": len(ordered),
        "n_ok": sum(r["status"] == "ok" for r in ordered),
        "n_partial": sum(r["status"] == "partial" for r in ordered),
        "n_failed": sum(r["status"] == "failed" for r in ordered),
        "n_failed_files": len(result.failures),
        "n_computed": result.n_computed,
        "n_meshes": sum(r["n_meshes"] for r in ordered),
        "n_analysed": result.n_analysed,
        "wall_seconds": wall,
        "meshes_per_minute": result.meshes_per_minute,
        "retrieval": retrieval["scores"],
    }
    write_text_atomic(out / "batch.json", dumps(batch_doc))
    from . import report

    report.write_batch_report(out, batch_doc, ordered, retrieval)
    return result
