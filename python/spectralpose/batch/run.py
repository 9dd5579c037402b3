"""Resumable batches: :func:`run_batch` walks a folder of meshes, groups the files into items
(the poses of one model, or single files), runs :func:`run_item` on each -- in this process,
in worker processes, or on a Dask cluster -- and writes one result folder per item (the
pipeline's, :mod:`spectralpose.pipeline`), ``summary.jsonl``, ``batch.json``, a Shape-DNA
retrieval table and ``index.html``.

Batch layout: ``OUT/items/<id>/`` (written to a hidden temporary folder, then renamed into place,
so an item folder is either complete or absent), ``OUT/summary.jsonl`` (one JSON line per item:
``item``, ``status`` "ok" | "partial" (a model analysed without the files it could not read)
| "failed", ``computed`` (False when ``--resume`` found it complete), ``kind``, ``label``,
``inputs``, ``n_meshes``, ``folder``, ``seconds``, ``timings``, ``error`` (``{"type",
"message", "traceback"}`` or null), ``failed_inputs`` (``[{"path", "type", "message"}]``),
``params_hash``, ``worker`` (host:pid of the process that ran it), ``finished``, and on Dask
``dask_worker``, the address of the worker), ``OUT/batch.json``
(parameters, counts, wall time, throughput; items: ``n_items`` = ``n_ok`` + ``n_partial`` +
``n_failed``; files: ``n_meshes`` = ``n_analysed`` + ``n_reused_files`` (``--resume``) +
``n_failed_files``, the last = ``n_files_in_failed_items`` + ``n_files_left_out``),
``OUT/shape_dna.csv``, ``OUT/retrieval.json`` and ``OUT/index.html``.
"""

from __future__ import annotations

import functools
import json
import logging
import os
import secrets
import shutil
import signal
import socket
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._files import dumps, file_digest, write_text_atomic
from ..pipeline.parameters import BatchParameters
from ..pipeline.stages import analyze_files, error_info, params_hash, utc_now, versions
from ..spectral.parallel import limited_threads
from .evaluation import retrieval as shape_dna_retrieval
from .executors import dask_client, run_dask, run_local
from .items import BatchError, BatchItem, GroupBy, collect_items, failed_record

__all__ = ["BATCH_SCHEMA", "BatchResult", "run_batch", "run_item"]

log = logging.getLogger(__name__)


#: Version tag of ``batch.json``.
BATCH_SCHEMA = "spectralpose.batch/1"

#: Test hook (the integration tests' kill-and-resume test only): with this environment variable
#: set to k, :func:`run_batch` sends itself SIGKILL right after the k-th ``summary.jsonl`` line
#: is on disk, so a test kills a batch at a known point instead of racing a poll.
KILL_AFTER_ENV = "SPECTRALPOSE_TEST_KILL_AFTER"


def _kill_after() -> int | None:
    value = os.environ.get(KILL_AFTER_ENV)
    if not value:
        return None
    try:
        return int(value)
    except ValueError:
        raise BatchError(
            f"{KILL_AFTER_ENV}: must be an integer ({value!r}); unset it outside the tests"
        ) from None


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
    def n_files_in_failed_items(self) -> int:
        """Mesh files of the items that failed (none of them analysed)."""
        return sum(r["n_meshes"] for r in self.records if r["status"] == "failed")

    @property
    def n_files_left_out(self) -> int:
        """Files left out of the models they belong to (status "partial")."""
        return sum(len(r.get("failed_inputs", [])) for r in self.records if r["status"] != "failed")

    @property
    def n_reused_files(self) -> int:
        """Mesh files analysed by an earlier run (``--resume``), not counted in ``n_analysed``."""
        return sum(
            r["n_meshes"] - len(r.get("failed_inputs", []))
            for r in self.records
            if not r["computed"] and r["status"] != "failed"
        )

    @property
    def meshes_per_minute(self) -> float:
        """Mesh files analysed in this run per minute of wall time."""
        return 60.0 * self.n_analysed / self.wall_seconds if self.wall_seconds > 0 else 0.0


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


def _status(doc: dict[str, Any]) -> dict[str, Any]:
    """``status`` and ``failed_inputs`` of a record from its result document."""
    failed = doc.get("failed_inputs") or []
    rig = (doc.get("summary") or {}).get("rig") or {}
    out: dict[str, Any] = {"status": "partial" if failed else "ok", "failed_inputs": failed}
    if rig.get("failure"):  # the rig stage failed: the item keeps its other outputs
        out.update(status="partial", error={**rig["failure"], "stage": "rig"})
    return out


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
    record = failed_record(item, worker=f"{socket.gethostname()}:{os.getpid()}")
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
        # one BLAS and one spectrum thread whatever the executor: the same bits from --jobs 1,
        # --jobs N and Dask (a batch's parallelism is its items)
        with threadpool_limits(1), limited_threads(1):
            doc = analyze_files(
                item.paths,
                tmp,
                parameters=parameters,
                jobs=1,
                segmentations=item.segmentations,
                label=item.label,
                digests=digests,
                skip_bad=True,
                same_model=item.same_model,
            )
        _install(tmp, final)
        tmp = None
        record.update(_status(doc), timings=doc["timings"])
    except Exception as exc:  # a bad file fails alone: record it, never raise
        record["error"] = {**error_info(exc), "traceback": traceback.format_exc(limit=8)}
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        record["seconds"] = (
            record["seconds"] if not record["computed"] else time.perf_counter() - t0
        )
        record["finished"] = record["finished"] or utc_now()
    return record


def _clean_stale(items_dir: Path) -> None:
    """Remove temporary folders a killed run left behind."""
    if not items_dir.is_dir():
        return
    for p in items_dir.iterdir():
        if p.name.startswith(".") and (".tmp-" in p.name or ".old-" in p.name) and p.is_dir():
            shutil.rmtree(p, ignore_errors=True)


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
    kill_after = _kill_after()
    t0 = time.perf_counter()
    summary_path = out / "summary.jsonl"
    records: dict[str, dict[str, Any]] = {}
    task = functools.partial(run_item, out=str(out), parameters=params, resume=resume)
    runner = (
        run_local(task, items, jobs)
        if scheduler is None
        else run_dask(task, items, dask_client(scheduler, jobs))
    )
    # summary.jsonl grows line by line (flushed, fsynced) so a killed batch keeps its record; it
    # is rewritten in item order at the end
    with open(summary_path, "w", encoding="utf-8") as fh:
        for rec in runner:
            records[rec["item"]] = rec
            fh.write(dumps(rec, indent=None) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
            if kill_after is not None and len(records) >= kill_after:
                os.kill(os.getpid(), signal.SIGKILL)  # the test hook: die like a killed job
            if on_record is not None:
                on_record(rec)
    # a worker killed mid-item left its hidden temporary folder (the item ran again elsewhere):
    # every task is over now, so whatever temporary folder remains is such a leftover
    _clean_stale(items_dir)
    ordered = tuple(records[it.id] for it in items if it.id in records)
    write_text_atomic(summary_path, "".join(dumps(r, indent=None) + "\n" for r in ordered))
    wall = time.perf_counter() - t0
    scores, retrieval = shape_dna_retrieval(ordered, out, {it.id: it for it in items}, params.n_dna)
    result = BatchResult(ordered, scores, wall, out)
    batch_doc = {
        "schema": BATCH_SCHEMA,
        "created": utc_now(),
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
        # the files: n_meshes = n_analysed + n_reused_files + n_failed_files, where
        # n_failed_files = n_files_in_failed_items + n_files_left_out (of partial items)
        "n_failed_files": result.n_files_in_failed_items + result.n_files_left_out,
        "n_files_in_failed_items": result.n_files_in_failed_items,
        "n_files_left_out": result.n_files_left_out,
        "n_computed": result.n_computed,
        "n_meshes": sum(r["n_meshes"] for r in ordered),
        "n_analysed": result.n_analysed,
        "n_reused_files": result.n_reused_files,
        "wall_seconds": wall,
        "meshes_per_minute": result.meshes_per_minute,
        "retrieval": retrieval["scores"],
    }
    write_text_atomic(out / "batch.json", dumps(batch_doc))
    from ..viz import report

    report.write_batch_report(out, batch_doc, ordered, retrieval)
    return result
