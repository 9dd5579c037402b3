"""How much memory a spectrum needs, how much this process may take, and the up-front refusal.

The estimate (:func:`spectrum_memory`) is a measured model, per vertex, of everything a
spectrum allocates on top of the mesh (``benchmarks/RESULTS.md``, "Scaling"):

* the sparse matrices: stiffness, mass, the shifted copy and the solver's input copies,
  :data:`ASSEMBLY_BYTES` per vertex;
* the Cholesky factor: its fill grows like ``n log n`` on surface meshes (nested-dissection
  orderings of planar-like graphs), :data:`FACTOR_BYTES_PER_LOG2` · log₂ n per vertex;
* the Krylov basis ``n × (m_max + b)`` float64 and a few blocks of ``b`` columns;
* the result: the Ritz vectors, the eigenvectors and their reordered copy, ``3 · 8 · k`` bytes
  per vertex.

The terms are added as if all were alive at once (they are not quite: the basis is freed
before the last copies), so the figure is an upper bound: it was 1.04–1.32× the measured
whole-process peak from 100k to 1M vertices (torus and TOSCA cat, k = 10–130).
"""

from __future__ import annotations

import math
import resource
from pathlib import Path

from ..errors import InsufficientMemoryError

__all__ = ["available_memory", "check_spectrum_memory", "spectrum_memory"]

GIB = 1024**3

#: Stiffness, mass, ``L − σM`` and the factorization's input copies (CSR, ~7 entries a row,
#: 12 bytes an entry, four copies ≈ 340 B) and the mass vectors: measured 168–521 bytes per
#: vertex from 25k to 111k vertices (the smaller meshes carry fixed costs).
ASSEMBLY_BYTES = 400

#: CHOLMOD's factor of ``L − σM``: measured 543–792 bytes per vertex from 25k to 111k
#: vertices (47–53 · log₂ n on the tori, less on the TOSCA cat), so 55 · log₂ n bounds it.
FACTOR_BYTES_PER_LOG2 = 55

#: Blocks of ``b`` columns alive during one Krylov step (the solve's input and output, the
#: block being orthogonalized and its two Cholesky-QR passes, the scaled copies).
BLOCK_COPIES = 6


def spectrum_memory(
    n_vertices: int,
    k: int,
    *,
    method: str = "krylov-schur",
    block_size: int | None = None,
    factorized: bool = False,
) -> int:
    """Estimated bytes (an upper bound) a spectrum of ``k`` eigenpairs on ``n_vertices``
    vertices allocates beyond the mesh; ``factorized``: the factor exists already."""
    from .spectrum import DENSE_MAX_VERTICES, _default_block, _fits_krylov, _krylov_sizes

    n, k = int(n_vertices), int(k)
    per_vertex = float(ASSEMBLY_BYTES + 8 * 3 * k)
    if not factorized:
        per_vertex += FACTOR_BYTES_PER_LOG2 * math.log2(max(n, 2))
    b = block_size or _default_block(k)
    if method == "arpack":
        per_vertex += 8 * (min(n, max(2 * k + 1, 20)) + 4)
    elif n <= DENSE_MAX_VERTICES or not _fits_krylov(n, k, b):
        return int(n * per_vertex + 5 * 8 * n * n)  # dense L, M and LAPACK's work arrays
    else:
        m_max, _ = _krylov_sizes(n, k, b)
        per_vertex += 8 * (m_max + b + BLOCK_COPIES * b)
    return int(n * per_vertex)


def _meminfo_available() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _cgroup_available() -> int | None:
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit == "max":
            return None
        used = int(Path("/sys/fs/cgroup/memory.current").read_text().strip())
        return max(0, int(limit) - used)
    except (OSError, ValueError):
        return None


def _address_space_available() -> int | None:
    """What ``RLIMIT_AS`` (``ulimit -v``, ``prlimit --as``) leaves above the current size."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmSize:"):
                return max(0, soft - int(line.split()[1]) * 1024)
    except OSError:
        pass
    return soft


def available_memory() -> tuple[int | None, str]:
    """Bytes this process may still allocate, and where the figure comes from: the least of
    the machine's ``MemAvailable``, the cgroup's ``memory.max`` headroom and the address-space
    limit's headroom. ``(None, ...)`` when none of them can be read (not Linux)."""
    found = [
        (value, source)
        for value, source in (
            (_meminfo_available(), "MemAvailable in /proc/meminfo"),
            (_cgroup_available(), "the cgroup's memory.max"),
            (_address_space_available(), "the address-space limit (ulimit -v)"),
        )
        if value is not None
    ]
    if not found:
        return None, "unknown"
    return min(found)


def check_spectrum_memory(
    n_vertices: int,
    k: int,
    *,
    memory_limit: int | None = None,
    method: str = "krylov-schur",
    block_size: int | None = None,
    factorized: bool = False,
) -> int:
    """The estimate of :func:`spectrum_memory`; raises :class:`InsufficientMemoryError` up
    front when it exceeds ``memory_limit`` bytes (None: :func:`available_memory`)."""
    kw = {"method": method, "block_size": block_size, "factorized": factorized}
    need = spectrum_memory(n_vertices, k, **kw)  # type: ignore[arg-type]
    if memory_limit is None:
        limit, source = available_memory()
        if limit is None:
            return need
    else:
        limit, source = int(memory_limit), "memory_limit"
        if limit < 1:
            raise ValueError(f"memory_limit: expected a positive number of bytes (got {limit})")
    if need <= limit:
        return need

    def fits(n: int, kk: int) -> bool:
        return spectrum_memory(n, kk, **kw) <= limit  # type: ignore[arg-type]

    k_fit = _largest(lambda kk: fits(n_vertices, kk), 1, k)
    n_fit = _largest(lambda n: fits(n, min(k, n - 1)), k + 1, n_vertices)
    hints = []
    if k_fit:
        hints.append(f"ask for fewer eigenpairs (k <= {k_fit} fits)")
    if n_fit:
        hints.append(f"decimate the mesh to about {n_fit:,} vertices")
    hints.append("or free memory / raise the limit (memory_limit=, ulimit -v)")
    raise InsufficientMemoryError(
        f"k: a spectrum of {k} eigenpairs on {n_vertices:,} vertices needs about "
        f"{format_bytes(need)}, but only {format_bytes(limit)} is available ({source}); "
        + ", ".join(hints),
        needed=need,
        available=limit,
    )


def format_bytes(n: int) -> str:
    """``"2.31 GiB"`` from 1 GiB up, else ``"310 MiB"``."""
    return f"{n / GIB:.2f} GiB" if n >= GIB else f"{n / 1024**2:.0f} MiB"


def _largest(ok, lo: int, hi: int) -> int:
    """The largest ``x`` in ``[lo, hi]`` with ``ok(x)`` (``ok`` monotone decreasing), 0 if
    none."""
    if hi < lo or not ok(lo):
        return 0
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if ok(mid):
            lo = mid
        else:
            hi = mid - 1
    return lo
