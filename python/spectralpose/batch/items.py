"""The items of a batch: mesh files found under a folder, grouped into models (or single
files), with their labels and ground-truth segmentations; and an item's summary record.
"""

from __future__ import annotations

import contextlib
import csv
import logging
import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from ..errors import SpectralPoseError
from ..mesh.io import SUPPORTED_EXTENSIONS as MESH_SUFFIXES
from ..pipeline.stages import safe_id, utc_now

__all__ = ["MESH_SUFFIXES", "BatchError", "BatchItem", "GroupBy", "collect_items", "read_label_tsv"]

log = logging.getLogger(__name__)


#: SHREC 2007 watertight: 20 models per class, files ``N.off`` numbered from 1.
SHREC07_CLASS_SIZE = 20


GroupBy = str  # "folder", "pattern:REGEX", "tsv:FILE" or "shrec07" (None: each file alone)


class BatchError(SpectralPoseError, ValueError):
    """A batch cannot start: bad folder, grouping or scheduler."""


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


def _natural_key(text: str) -> list[object]:
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", text)]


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
                items.append(BatchItem(safe_id(key), (str(p),), key, (segs.get(p, ()),)))
            else:
                items.append(
                    BatchItem(
                        safe_id(key),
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
            items.append(BatchItem(safe_id(str(Path(r).with_suffix(""))), (str(p),), label))
    seen: dict[str, int] = {}
    out = []
    for it in items:  # unique ids (a.obj and a.off, or groups whose names sanitize alike)
        n = seen.get(it.id, 0)
        seen[it.id] = n + 1
        out.append(
            it if n == 0 else BatchItem(f"{it.id}-{n}", it.paths, it.label, it.segmentations)
        )
    return out


def largest_first(items: Sequence[BatchItem]) -> list[BatchItem]:
    """Items by decreasing input size (bytes): the longest tasks start first, so the last one
    to finish is short (a 10-pose model started last would idle the other workers)."""

    def size(it: BatchItem) -> int:
        total = 0
        for p in it.paths:
            with contextlib.suppress(OSError):
                total += os.path.getsize(p)
        return total

    return sorted(items, key=lambda it: -size(it))


def failed_record(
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


def crashed_record(item: BatchItem, exc: BaseException) -> dict[str, Any]:
    error = {"type": type(exc).__name__, "message": str(exc) or "worker crashed"}
    return failed_record(item, error=error, finished=utc_now())
