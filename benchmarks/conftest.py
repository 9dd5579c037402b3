"""Benchmark session setup: one BLAS thread for every peer, the ``large`` marker, machine info.

Set ``OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1`` in the environment as well (RESULTS.md has the
command): threadpoolctl limits the BLAS pools it can see, the variables also cover libraries
that read them only at load time.
"""

from __future__ import annotations

import os
import platform

import pytest
from threadpoolctl import threadpool_info, threadpool_limits


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "large: ~100k-vertex meshes (minutes per case); deselect with -m 'not large'"
    )


@pytest.fixture(scope="session", autouse=True)
def _one_blas_thread():
    with threadpool_limits(limits=1):
        yield


def pytest_benchmark_update_machine_info(config: pytest.Config, machine_info: dict) -> None:
    import numpy as np

    machine_info["nproc"] = os.cpu_count()
    machine_info["loadavg_at_start"] = os.getloadavg()
    machine_info["platform"] = platform.platform()
    machine_info["numpy"] = np.__version__
    machine_info["blas"] = sorted(
        {f"{p['internal_api']} {p['version']} ({p['prefix']})" for p in threadpool_info()}
    )
    machine_info["env_threads"] = {
        name: os.environ.get(name) for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")
    }


_ACCURACY: list[tuple] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.when == "call":
        _ACCURACY.extend(value for name, value in report.user_properties if name == "accuracy")


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    if not _ACCURACY:
        return
    tr = terminalreporter
    tr.section("spectralpose vs scipy eigsh (same L, M, σ)")
    tr.write_line(
        f"{'mesh':<12} {'k':>4} {'max rel |Δλ_i|, i≥1':>22} {'|λ0|·area/4π':>14} {'(eigsh)':>9}"
    )
    for mesh, k, rel, zero, zero_ref in sorted(_ACCURACY, key=lambda r: (r[0], r[1])):
        tr.write_line(f"{mesh:<12} {k:>4} {rel:>22.2e} {zero:>14.1e} {zero_ref:>9.1e}")
    tr.write_line(f"overall max rel: {max(r[2] for r in _ACCURACY):.2e}")
