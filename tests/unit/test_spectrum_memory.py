"""The up-front memory estimate of a spectrum and its typed refusal."""

from __future__ import annotations

import numpy as np
import pytest

from spectralpose import InsufficientMemoryError, LaplaceOperator, laplace_spectrum
from spectralpose.errors import SpectralPoseError
from spectralpose.samples import icosphere
from spectralpose.spectral import memory
from spectralpose.spectral.memory import (
    available_memory,
    check_spectrum_memory,
    format_bytes,
    spectrum_memory,
)

GIB = 1024**3


def test_estimate_grows_with_vertices_and_eigenpairs():
    small, big = spectrum_memory(100_000, 50), spectrum_memory(1_000_000, 50)
    assert 9.5 * small < big < 12 * small  # n log n factor: a bit more than linear
    assert spectrum_memory(100_000, 130) > 2 * spectrum_memory(100_000, 10)
    # the Krylov basis is its largest term at large k: 8 bytes · (m_max + b) per vertex
    assert spectrum_memory(100_000, 130) > 100_000 * 8 * 328
    # a factor that exists already is not counted again
    assert spectrum_memory(100_000, 50, factorized=True) < spectrum_memory(100_000, 50)
    # 1M vertices at k = 50 (the case) fits well inside a 24 GiB machine
    assert spectrum_memory(1_000_000, 50) < 8 * GIB


def test_tiny_limit_is_refused_up_front_with_the_figure_and_the_fix(monkeypatch):
    mesh = icosphere(4)  # 2,562 vertices
    op = LaplaceOperator(mesh)
    need = spectrum_memory(mesh.n_vertices, 40)
    limit = need // 2

    def no_factor(*a, **kw):  # the refusal comes before any allocation
        raise AssertionError("factorized despite the refusal")

    monkeypatch.setattr(LaplaceOperator, "_factorization", no_factor)
    with pytest.raises(InsufficientMemoryError) as info:
        op.spectrum(40, memory_limit=limit)
    err = info.value
    assert isinstance(err, SpectralPoseError) and isinstance(err, MemoryError)
    assert err.needed == need and err.available == limit
    msg = str(err)
    assert msg.startswith("k: a spectrum of 40 eigenpairs on 2,562 vertices needs about")
    assert f"{need / 1024**2:.0f} MiB" in msg and "memory_limit" in msg
    assert "k <= " in msg and "decimate the mesh to about" in msg
    # the k it proposes does fit, one more does not
    k_fit = int(msg.split("k <= ")[1].split(" ")[0])
    assert spectrum_memory(mesh.n_vertices, k_fit) <= limit
    assert spectrum_memory(mesh.n_vertices, k_fit + 1) > limit


def test_a_limit_that_fits_computes(monkeypatch):
    mesh = icosphere(3)
    s = laplace_spectrum(mesh, 12, memory_limit=spectrum_memory(mesh.n_vertices, 12))
    assert s.k == 12 and np.all(np.diff(s.eigenvalues) >= 0)


def test_available_memory_is_the_least_of_its_sources(monkeypatch):
    monkeypatch.setattr(memory, "_meminfo_available", lambda: 20 * GIB)
    monkeypatch.setattr(memory, "_cgroup_available", lambda: None)
    monkeypatch.setattr(memory, "_address_space_available", lambda: 3 * GIB)
    assert available_memory() == (3 * GIB, "the address-space limit (ulimit -v)")
    with pytest.raises(InsufficientMemoryError, match=r"ulimit -v"):
        check_spectrum_memory(10_000_000, 130)
    assert check_spectrum_memory(10_000, 10) == spectrum_memory(10_000, 10)
    with pytest.raises(ValueError, match="memory_limit: expected a positive"):
        check_spectrum_memory(10_000, 10, memory_limit=0)


def test_format_bytes():
    assert format_bytes(3 * GIB // 2) == "1.50 GiB"
    assert format_bytes(310 * 1024**2) == "310 MiB"


def test_real_address_space_limit_is_read():
    """The process's own limits are read without error (values depend on the machine)."""
    avail, source = available_memory()
    assert avail is None or avail > 0
    assert isinstance(source, str)
