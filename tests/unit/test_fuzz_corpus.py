"""Replays the fuzz corpus (tests/fuzz/corpus, kept by tests/fuzz/fuzz_loaders.py) through
load_mesh: every file loads or raises MeshFileError / InvalidMeshError, within the fuzzer's
hang limit."""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from spectralpose.errors import InvalidMeshError, MeshFileError
from spectralpose.mesh.io import load_mesh
from tests.fuzz.fuzz_loaders import split

CORPUS = sorted((Path(__file__).resolve().parents[1] / "fuzz" / "corpus").iterdir())
#: The fuzzer's -timeout: a load slower than this is a hang.
HANG_SECONDS = 5.0


def test_corpus_is_there_and_small() -> None:
    assert len(CORPUS) >= 6  # the seeds at least
    assert len(CORPUS) <= 500 and sum(p.stat().st_size for p in CORPUS) < 1_000_000


def test_every_corpus_file_loads_or_fails_cleanly(tmp_path: Path) -> None:
    outcomes = {"loaded": 0, "MeshFileError": 0, "InvalidMeshError": 0}
    for i, entry in enumerate(CORPUS):
        ext, body = split(entry.read_bytes())
        path = tmp_path / f"{i}{ext}"
        path.write_bytes(body)
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                mesh = load_mesh(path)
            except (MeshFileError, InvalidMeshError) as exc:
                outcomes[type(exc).__name__] += 1
                assert str(exc).startswith(f"{path}") or exc.__notes__ == [
                    f"while loading {path}"
                ], (entry.name, str(exc))
            else:
                outcomes["loaded"] += 1
                assert mesh.vertices.dtype == np.float64 and mesh.faces.dtype == np.int64
        assert time.perf_counter() - t0 < HANG_SECONDS, entry.name
    assert outcomes["loaded"] >= 6 and outcomes["MeshFileError"] >= 1, outcomes


@pytest.mark.parametrize("data", [b"", b"\x00", b"\x01OFF\n", b"\x02ply\n"])
def test_split_selects_the_format(data: bytes) -> None:
    ext, body = split(data)
    assert ext in (".obj", ".off", ".ply") and body == data[1:]
