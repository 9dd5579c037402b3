"""Threads for one spectrum: how many a process may use, and row-split dense products.

The eigensolver's dense work is tall-skinny products of the Krylov basis (``n × m``, n up to
millions, m a few hundred) with narrow blocks: memory-bound, and OpenBLAS threads do not help
it (measured on the 2-core development machine: two BLAS threads were never faster than one,
and under load up to 40× slower). Splitting the *rows* over threads instead keeps every BLAS
call on one thread, streams each thread's share of the basis once, and gives the same work
split on every machine. NumPy releases the GIL inside its BLAS calls and ufunc loops, so
Python threads run these products in parallel.

How many threads (:func:`spectrum_threads`): the free cores — those this process may run on
(``os.sched_getaffinity``) less the load of other work (:func:`free_cores`) — unless a cap
is set: by a worker pool for its workers (:func:`set_thread_budget`: N workers on N cores
keep one thread each), or by the user's ``OMP_NUM_THREADS`` (the usual "this many threads
per process" knob, honoured here too). A count given explicitly (``threads=``) is used as
is. The eigenpairs agree to rounding (~1e-14 relative) whatever the count; a batch pins one
thread per item so that its results are bit-identical on every executor.
"""

from __future__ import annotations

import contextlib
import itertools
import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Literal

import numpy as np

__all__ = [
    "RowSplit",
    "limited_threads",
    "set_thread_budget",
    "spectrum_threads",
    "thread_budget",
    "workspace",
]

#: Process-wide cap set by a worker pool's initializer (None: not inside a pool).
_BUDGET: int | None = None

#: At most this many threads for one spectrum: the products are memory-bound, and a few
#: threads saturate one socket's memory bandwidth; more only add scheduling overhead.
MAX_SPECTRUM_THREADS = 8

#: Fewer rows than this per thread and the split costs more than it saves (a thread hand-off
#: is ~20–50 µs; a product of 16k rows × 300 columns × 8 is ~1 ms on one core).
MIN_ROWS_PER_THREAD = 8_192


def set_thread_budget(threads: int | None) -> None:
    """Cap the threads of every spectrum this process computes (None: lift the cap).

    Worker pools call it in their initializer with ``cores // workers`` (at least 1), so that
    N workers on N cores keep one thread each instead of oversubscribing the machine.
    """
    global _BUDGET
    if threads is not None:
        threads = int(threads)
        if threads < 1:
            raise ValueError(f"threads: expected at least 1 (got {threads})")
    _BUDGET = threads


@contextlib.contextmanager
def limited_threads(threads: int | None) -> Iterator[None]:
    """:func:`set_thread_budget` for the duration of a ``with`` block (then the old cap)."""
    old = _BUDGET
    set_thread_budget(threads)
    try:
        yield
    finally:
        set_thread_budget(old)


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def thread_budget() -> int:
    """Threads one spectrum may use in this process: the pool's cap, else ``OMP_NUM_THREADS``
    when it is a positive integer, else the available cores; at most
    :data:`MAX_SPECTRUM_THREADS`."""
    if _BUDGET is not None:
        return _BUDGET
    env = os.environ.get("OMP_NUM_THREADS", "").strip()
    if env.isdigit() and int(env) >= 1:
        return min(int(env), MAX_SPECTRUM_THREADS)
    return min(available_cores(), MAX_SPECTRUM_THREADS)


def free_cores() -> float:
    """Cores not busy with other work: the available cores less the 1-minute load average
    beyond this process' own one (``os.getloadavg``; all of them when it cannot be read)."""
    cores = available_cores()
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        return float(cores)
    return max(1.0, cores - max(0.0, load - 1.0))


def spectrum_threads(n_rows: int, requested: int | None = None) -> int:
    """Threads for products of ``n_rows`` rows: ``requested``, else :func:`thread_budget`
    capped by the :func:`free_cores` (rounded), reduced so that each thread gets at least
    :data:`MIN_ROWS_PER_THREAD` rows.

    Why the load: every pass over the rows waits for all its threads, so a thread that the
    scheduler starves holds the others up. On the 2-core development machine at a load of 9
    (other users' jobs), a 100k-vertex, k = 130 spectrum took 124 s wall for 9 s of CPU on two
    threads, against 20–32 s on one; on a free machine the second thread is pure gain.
    """
    if requested is None:
        want = min(thread_budget(), max(1, int(free_cores() + 0.5)))
    else:
        want = int(requested)
    if want < 1:
        raise ValueError(f"threads: expected at least 1 (got {want})")
    return max(1, min(want, n_rows // MIN_ROWS_PER_THREAD))


#: Arrays of at least this many bytes are mapped by :func:`workspace` directly.
WORKSPACE_MMAP_BYTES = 32 << 20


def workspace(shape: tuple[int, int], order: Literal["C", "F"] = "C") -> np.ndarray:
    """An uninitialized float64 array; a large one is an anonymous memory map.

    NumPy asks the kernel for transparent huge pages on every large array
    (``madvise(MADV_HUGEPAGE)``). Where the kernel cannot supply them, each first touch
    stalls on a failed compaction: on the 2-core development VM (THP "madvise", defrag
    "madvise", no huge page ever granted) the first write to a 276 MB basis took 1.09 s
    against 0.12 s with ordinary pages. A plain anonymous map gets ordinary pages unless
    the system forces huge pages on everything (THP "always"), and is unmapped with the array.
    """
    import mmap

    nbytes = int(np.prod(shape)) * 8
    if nbytes < WORKSPACE_MMAP_BYTES or not hasattr(mmap, "MAP_ANONYMOUS"):  # Windows: no flags
        return np.empty(shape, order=order)
    try:
        buf = mmap.mmap(-1, nbytes, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    except OSError as exc:  # ENOMEM under ulimit -v: the same error as np.empty's
        raise MemoryError(f"cannot map {nbytes} bytes: {exc}") from exc
    return np.frombuffer(buf, dtype=np.float64).reshape(shape, order=order)


#: Row parts of :class:`RowSplit` start at multiples of this (a multiple of every BLAS
#: micro-kernel's row unrolling: 4, 8, 16 or 32).
ROW_ALIGN = 64


class RowSplit:
    """Dense products over the rows of tall matrices, split in ``threads`` contiguous parts.

    The split depends only on the row count and the thread count, so a given thread count
    gives bit-identical results on every run; different counts differ by rounding only (the
    reductions ``aᵀb`` add the parts' partial products in a fixed order).
    Use as a context manager (the worker threads end with it).
    """

    def __init__(self, n_rows: int, threads: int) -> None:
        self.threads = max(1, int(threads))
        # parts start at multiples of ROW_ALIGN rows: BLAS's micro-kernels then see the same
        # row groups in a part as in the whole product (a part starting at row 513 of a
        # 1538-row product took other rounding on a Haswell OpenBLAS: 3.6e-14)
        edges = (np.linspace(0, n_rows, self.threads + 1) / ROW_ALIGN).round().astype(int)
        edges = np.minimum(edges * ROW_ALIGN, n_rows)
        edges[-1] = n_rows
        edges = np.unique(edges)
        self.threads = max(1, edges.size - 1)
        self.parts = [slice(int(a), int(b)) for a, b in itertools.pairwise(edges)]
        self._pool = (
            ThreadPoolExecutor(self.threads - 1, thread_name_prefix="spectralpose-rows")
            if self.threads > 1
            else None
        )

    def __enter__(self) -> RowSplit:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def _run(self, fn) -> list:
        """``fn(part)`` for every part: the first in this thread, the rest in the pool."""
        if self._pool is None:
            return [fn(self.parts[0])] if len(self.parts) == 1 else [fn(p) for p in self.parts]
        futures = [self._pool.submit(fn, p) for p in self.parts[1:]]
        first = fn(self.parts[0])
        return [first, *(f.result() for f in futures)]

    def reduce(self, fn) -> np.ndarray:
        """``Σ fn(part)`` over the parts, added in part order (``fn`` may update its rows of
        other arrays in place first: one hand-off for a whole pass over the rows)."""
        out = self._run(fn)
        total = out[0]
        for x in out[1:]:
            total += x
        return total

    def mul(self, a: np.ndarray, c: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``a @ c`` with the bits of NumPy's own ``a @ c`` (copied into ``out`` when given;
        ``out`` may share memory with ``a``).

        The product is always computed into a C-ordered array, as ``a @ c`` returns, and only
        then copied: a Fortran-ordered ``out`` makes NumPy hand BLAS the transposed problem
        (``cᵀ aᵀ``), whose rounding differs (measured on a 1538-row, 330-column basis: 8e-14,
        enough to turn a near-degenerate eigenspace of a symmetric mesh). Each part writes
        its own rows of the C-ordered result, the same bits as the whole product.
        """
        res = workspace((a.shape[0], c.shape[1]))
        if self._pool is None:
            np.matmul(a, c, out=res)
        else:

            def part(s: slice) -> None:
                np.matmul(a[s], c, out=res[s])

            self._run(part)
        if out is None:
            return res
        out[...] = res
        return out
