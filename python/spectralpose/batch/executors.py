"""Where a batch's tasks run: in this process, in worker processes (one pool
implementation, forkserver on Linux) or on a Dask cluster. A task is a picklable callable
``task(item) -> record``; an item whose worker dies gets a "failed" record.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import select
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from ..spectral.parallel import available_cores, set_thread_budget
from .items import BatchError, BatchItem, crashed_record, largest_first

__all__ = ["dask_client", "run_dask", "run_local"]

log = logging.getLogger(__name__)


def _worker_init(batch_pid: int, workers: int = 1) -> None:  # pragma: no cover - in workers
    """One BLAS thread per worker, cores // workers spectrum threads (one each when there are
    as many workers as cores); die with the batch process so kill -9 leaves no orphan.

    Under forkserver a worker's parent is the fork server, not the batch process, so
    PR_SET_PDEATHSIG alone does not fire when the batch is killed (measured: the workers and
    the fork server lived on, idle); a daemon thread waits on the batch process (a pidfd,
    else a 1 s poll) and ends the worker when it is gone.
    """
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:
        pass
    set_thread_budget(max(1, available_cores() // max(1, workers)))
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes
            import signal

            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    threading.Thread(
        target=_exit_when_gone, args=(batch_pid,), daemon=True, name="spectralpose-watch"
    ).start()


def _exit_when_gone(pid: int) -> None:  # pragma: no cover - runs in the worker processes
    try:
        fd = os.pidfd_open(pid)
    except (AttributeError, OSError):  # not Linux >= 5.3: poll
        while True:
            time.sleep(1.0)
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            except PermissionError:
                continue
    else:
        select.select([fd], [], [])  # readable once the process has exited
    os._exit(1)


#: A batch's task: analyse one item, return its summary record (picklable: a module-level
#: function or a functools.partial of one, so it can travel to worker processes and Dask).
Task = Callable[[BatchItem], dict[str, Any]]


def _process_pool(workers: int) -> Any:
    """The one worker pool: forkserver on Linux (no fork of a threaded parent), one BLAS thread
    per worker, workers that die with the parent."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("forkserver" if sys.platform.startswith("linux") else None)
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=ctx,
        initializer=_worker_init,
        initargs=(os.getpid(), workers),
    )


def run_local(task: Task, items: Sequence[BatchItem], jobs: int) -> Iterable[dict[str, Any]]:
    """Records of ``task`` over ``items`` as they finish: in this process (``jobs`` 1 or one
    item) or in ``jobs`` worker processes, largest items first."""
    if jobs <= 1 or len(items) <= 1:
        for it in items:
            yield task(it)
        return
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    retry: list[BatchItem] = []
    with _process_pool(min(jobs, len(items))) as pool:
        futures = {pool.submit(task, it): it for it in largest_first(items)}
        for fut in as_completed(futures):
            try:
                yield fut.result()
            except BrokenProcessPool:
                retry.append(futures[fut])
    # a worker died (a crash in native code, out of memory): run the rest one per process so a
    # crash takes down only its own item
    for it in retry:
        with _process_pool(1) as pool:
            try:
                yield pool.submit(task, it).result()
            except BrokenProcessPool as exc:
                yield crashed_record(it, exc)


def dask_client(scheduler: str, jobs: int) -> tuple[Any, Any]:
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


def run_dask(
    task: Task, items: Sequence[BatchItem], connection: tuple[Any, Any]
) -> Iterable[dict[str, Any]]:
    """Records of ``task`` over ``items`` on a Dask cluster (a :func:`dask_client` connection,
    closed at the end), largest items first.

    A worker that dies (killed, out of memory) costs only the items it held: the scheduler
    hands them to another worker (up to ``distributed.scheduler.allowed-failures`` times,
    3 by default; then the item alone gets a "failed" record). Its half-written result folder
    is a hidden temporary one, removed at the end of the batch. Each record names the Dask
    worker that produced it (``dask_worker``: its address)."""
    from distributed import as_completed

    client, cluster = connection
    try:
        order = largest_first(items)
        futures = {
            client.submit(
                _on_dask_worker,
                task,
                it,
                pure=False,
                priority=len(order) - rank,  # higher runs sooner: largest first
            ): it
            for rank, it in enumerate(order)
        }
        for fut in as_completed(list(futures)):
            try:
                yield fut.result()
            except Exception as exc:  # KilledWorker, lost connection: that item fails alone
                yield crashed_record(futures[fut], exc)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _on_dask_worker(task: Task, item: BatchItem) -> dict[str, Any]:
    """``task(item)`` on a Dask worker, with the worker's address in the record. The thread
    caps are set here, per task, so that a worker the nanny restarted has them too."""
    _worker_init_dask()
    record = task(item)
    try:
        from distributed import get_worker

        record["dask_worker"] = get_worker().address
    except (ImportError, ValueError):  # not on a worker (a test calling it directly)
        record["dask_worker"] = None
    return record


def _worker_init_dask() -> None:
    """On a Dask worker (before every task): one BLAS thread and one spectrum thread — a
    worker's threads are the cluster's unit of parallelism.

    The variables cover BLAS libraries loaded later (OpenBLAS reads them when it loads), and
    scipy's own OpenBLAS is loaded here first so that ``threadpool_limits`` reaches it: a
    library loaded after the limit runs its default pool (measured: with the limit set first,
    scipy's OpenBLAS then reported 2 threads). ``run_item`` limits the BLAS again around each
    item; this covers what runs outside it."""
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")
    import scipy.linalg  # noqa: F401  (loads scipy's BLAS before the limit)
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    set_thread_budget(1)
