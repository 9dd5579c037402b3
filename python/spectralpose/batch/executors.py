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

from .items import BatchError, BatchItem, crashed_record, largest_first

__all__ = ["dask_client", "run_dask", "run_local"]

log = logging.getLogger(__name__)


def _worker_init(batch_pid: int) -> None:  # pragma: no cover - runs in the worker processes
    """One BLAS thread per worker; die with the batch process so kill -9 leaves no orphan.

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
        max_workers=workers, mp_context=ctx, initializer=_worker_init, initargs=(os.getpid(),)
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
    closed at the end), largest items first; a lost worker fails its item alone."""
    from distributed import as_completed

    client, cluster = connection
    try:
        client.run(_worker_init_dask)
        order = largest_first(items)
        futures = {
            client.submit(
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


def _worker_init_dask() -> None:  # pragma: no cover - runs on the Dask workers
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
