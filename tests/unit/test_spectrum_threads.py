"""One spectrum over several threads: the same eigenpairs as on one, and who picks the count."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from spectralpose import LaplaceOperator, Mesh
from spectralpose.samples import icosphere
from spectralpose.spectral import parallel
from spectralpose.spectral.parallel import (
    RowSplit,
    set_thread_budget,
    spectrum_threads,
    thread_budget,
)

#: Eigenvalues of one and of several threads agree to rounding: the threads change only the
#: order in which partial inner products are added (relative 1e-16 per term, ~1e-14 measured
#: at k = 130 on 25k vertices); 1e-11 relative is three orders above that.
EIGENVALUE_RTOL = 1e-11
#: Eigenvectors of simple eigenvalues (entries up to ~0.8 here) agree to 1.4e-13 (k = 12) and
#: 1.0e-12 (k = 40) measured: the same iterates up to rounding; 1e-9 leaves three orders.
EIGENVECTOR_ATOL = 1e-9


@pytest.fixture(scope="module")
def blob() -> Mesh:
    """An asymmetric star-shaped surface (simple eigenvalues), 2,562 vertices."""
    s = icosphere(4)
    v = s.vertices
    r = 1.0 + 0.25 * v[:, 0] + 0.15 * v[:, 1] ** 2 + 0.1 * v[:, 2] ** 3 + 0.05 * v[:, 0] * v[:, 1]
    return Mesh.from_arrays(v * r[:, None], s.faces)


@pytest.fixture
def small_parts(monkeypatch):
    """Let a 2.5k-vertex mesh be split (the default needs 8k rows per thread)."""
    monkeypatch.setattr(parallel, "MIN_ROWS_PER_THREAD", 256)


@pytest.fixture
def no_budget(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # records the original, restored afterwards
    monkeypatch.delenv("OMP_NUM_THREADS")
    set_thread_budget(None)
    yield
    set_thread_budget(None)


@pytest.mark.parametrize("k", [12, 40])
def test_several_threads_give_the_same_eigenpairs(blob, small_parts, k):
    op = LaplaceOperator(blob)
    one = op.spectrum(k, threads=1)
    assert one.info["threads"] == 1
    gaps = np.diff(one.eigenvalues)
    assert gaps.min() > 1e-4 * one.eigenvalues[-1]  # simple eigenvalues: vectors are unique
    for threads in (2, 3):
        many = op.spectrum(k, threads=threads)
        assert many.info["threads"] == threads
        assert many.info["solves"] == one.info["solves"]
        np.testing.assert_allclose(
            many.eigenvalues[1:], one.eigenvalues[1:], rtol=EIGENVALUE_RTOL, atol=0
        )
        np.testing.assert_allclose(many.eigenvectors, one.eigenvectors, atol=EIGENVECTOR_ATOL)


def test_threads_run_the_products_off_the_main_thread(blob, small_parts, monkeypatch):
    """With 2 threads the row products run in a second thread too (not only the caller's)."""
    seen: set[int] = set()
    run = RowSplit._run

    def spy(self, fn):
        def wrapped(s):
            seen.add(threading.get_ident())
            return fn(s)

        return run(self, wrapped)

    monkeypatch.setattr(RowSplit, "_run", spy)
    LaplaceOperator(blob).spectrum(20, threads=2)
    assert threading.get_ident() in seen
    assert len(seen) == 2


def test_a_thread_count_is_repeatable(blob, small_parts):
    a = LaplaceOperator(blob).spectrum(20, threads=2)
    b = LaplaceOperator(blob).spectrum(20, threads=2)
    assert np.array_equal(a.eigenvalues, b.eigenvalues)
    assert np.array_equal(a.eigenvectors, b.eigenvectors)


def test_row_split_products_match_numpy():
    rng = np.random.default_rng(3)
    a = np.asfortranarray(rng.standard_normal((1001, 37)))
    c = rng.standard_normal((37, 5))
    with RowSplit(1001, 3) as rows:
        # contiguous, starting at multiples of ROW_ALIGN (64), as even as that allows
        assert [s.stop - s.start for s in rows.parts] == [320, 320, 361]
        assert all(s.start % parallel.ROW_ALIGN == 0 for s in rows.parts)
        np.testing.assert_allclose(rows.mul(a, c), a @ c, rtol=1e-13)
        # a sum in another order: rounding relative to the entries' scale (a cancelled entry
        # carries the same absolute error)
        gram = a.T @ a
        np.testing.assert_allclose(
            rows.reduce(lambda s: a[s].T @ a[s]), gram, rtol=1e-12, atol=1e-13 * np.abs(gram).max()
        )
        # output sharing rows with the input (the thick restart writes q[:, :keep] from q)
        expect = a[:, :5] @ c[:5, :4]
        rows.mul(a[:, :5], c[:5, :4], out=a[:, :4])
        np.testing.assert_allclose(a[:, :4], expect, rtol=1e-13)


def test_budget_env_and_size_choose_the_count(no_budget, monkeypatch):
    monkeypatch.setattr(parallel.os, "getloadavg", lambda: (0.2, 0.2, 0.2))  # a free machine
    cores = parallel.available_cores()
    assert thread_budget() == min(cores, parallel.MAX_SPECTRUM_THREADS)
    big = 10**7
    assert spectrum_threads(big) == thread_budget()
    # small meshes stay on one thread (a hand-off costs more than it saves)
    assert spectrum_threads(parallel.MIN_ROWS_PER_THREAD * 2 - 1, 4) == 1
    assert spectrum_threads(parallel.MIN_ROWS_PER_THREAD * 2, 4) == 2
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert spectrum_threads(big) == 1
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert thread_budget() == 3
    # a pool's cap wins over the environment
    set_thread_budget(1)
    assert spectrum_threads(big) == 1
    assert spectrum_threads(big, 2) == 2  # an explicit request still wins
    with pytest.raises(ValueError, match="at least 1"):
        set_thread_budget(0)
    with pytest.raises(ValueError, match="at least 1"):
        spectrum_threads(big, 0)


def test_a_loaded_machine_gets_fewer_threads(no_budget, monkeypatch):
    monkeypatch.setattr(parallel, "available_cores", lambda: 2)
    big = 10**7
    for load, expect in [(0.0, 2), (1.0, 2), (1.4, 2), (1.6, 1), (2.0, 1), (9.0, 1)]:
        monkeypatch.setattr(parallel.os, "getloadavg", lambda load=load: (load, load, load))
        assert spectrum_threads(big) == expect, load
    assert spectrum_threads(big, 2) == 2  # an explicit count is used as is
    monkeypatch.setattr(parallel, "available_cores", lambda: 8)
    monkeypatch.setattr(parallel.os, "getloadavg", lambda: (4.0, 4.0, 4.0))
    assert spectrum_threads(big) == 5  # 8 cores, 3 busy with other work


def test_worker_pools_cap_each_worker(no_budget, monkeypatch):
    """N workers on N cores keep one thread each (analysis and batch pools alike)."""
    for name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.setenv(name, "1")  # restored afterwards (the Dask init sets them)
    from spectralpose.batch.executors import _worker_init_dask
    from spectralpose.pose.analysis import _pool_worker_init

    cores = parallel.available_cores()
    _pool_worker_init(cores)
    assert thread_budget() == 1
    set_thread_budget(None)
    _pool_worker_init(1)
    assert thread_budget() == min(cores, parallel.MAX_SPECTRUM_THREADS)
    set_thread_budget(None)
    _worker_init_dask()
    assert thread_budget() == 1
    from threadpoolctl import threadpool_info

    blas = [p for p in threadpool_info() if p["user_api"] == "blas"]
    assert blas and all(p["num_threads"] == 1 for p in blas), blas


@pytest.mark.parametrize("threads", [1, 2, 3, 5])
def test_row_split_products_have_numpys_bits(threads):
    """``mul`` gives ``a @ c``'s exact bits, into a Fortran-ordered output too. A Fortran ``out``
    handed to ``np.matmul`` makes BLAS compute the transposed product, whose rounding differs
    on a basis this size (8e-14 measured: enough to turn the CraGL cube's near-degenerate
    eigenspaces and move its pose-analysis figures); rows split over threads keep the bits."""
    rng = np.random.default_rng(4)
    a = np.asfortranarray(rng.standard_normal((1538, 330)))
    c = rng.standard_normal((330, 180))
    expect = a @ c
    with RowSplit(1538, threads) as rows:
        assert np.array_equal(rows.mul(a, c), expect)
        out = np.empty((1538, 180), order="F")
        assert rows.mul(a, c, out=out) is out
        assert np.array_equal(out, expect)
        # the thick restart: q[:, :keep] = q[:, :m] @ s, in place in a Fortran basis
        q = a.copy(order="F")
        rows.mul(q, c, out=q[:, :180])
        assert np.array_equal(q[:, :180], expect)
        assert np.array_equal(q[:, 180:], a[:, 180:])


def test_the_pose_analysis_pins_one_thread(blob, small_parts, no_budget, monkeypatch):
    """``analyze_poses``' spectra take one thread even where a spectrum alone would take more
    (a free machine, a mesh big enough to split): its figures must not follow the load."""
    from spectralpose.pose import analysis as an

    monkeypatch.setattr(parallel, "available_cores", lambda: 4)
    monkeypatch.setattr(parallel, "free_cores", lambda: 4.0)
    assert spectrum_threads(blob.n_vertices) == 4
    spec, _ = an._spectrum_and_curvature(blob, 20, 20, "heat")
    assert spec.info["threads"] == an.SPECTRUM_THREADS == 1
