"""The file layer: atomic writes under concurrent writers, clean failure, digests, strict JSON."""

import hashlib
import json
import threading
from pathlib import Path

import numpy as np
import pytest

from spectralpose import _files
from spectralpose.samples import icosphere
from spectralpose.spectral.spectrum import Spectrum, laplace_spectrum

#: Writers and rounds of the race: 4 writers x 25 rounds of 2 MB each keep the window between
#: the temporary file's creation and its rename open long enough for writes to overlap.
WRITERS, ROUNDS, PAYLOAD_BYTES = 4, 25, 2 << 20


def _race(write, check, path: Path) -> list[BaseException]:
    """Run WRITERS threads that each write ROUNDS times while a reader checks every read."""
    errors: list[BaseException] = []
    stop = threading.Event()

    def writer(w: int) -> None:
        try:
            for r in range(ROUNDS):
                write(w, r)
        except BaseException as exc:
            errors.append(exc)

    def reader() -> None:
        try:
            while not stop.is_set():
                if path.exists():
                    check()
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(w,)) for w in range(WRITERS)]
    watch = threading.Thread(target=reader)
    watch.start()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    stop.set()
    watch.join()
    return errors


def test_concurrent_writers_of_one_file_never_collide_or_tear(tmp_path: Path) -> None:
    path = tmp_path / "result.json"
    payloads = {
        (w, r): bytes([w * ROUNDS + r]) * PAYLOAD_BYTES
        for w in range(WRITERS)
        for r in range(ROUNDS)
    }

    def check() -> None:
        data = path.read_bytes()
        assert len(data) == PAYLOAD_BYTES and data == data[:1] * PAYLOAD_BYTES  # one writer's

    errors = _race(lambda w, r: _files.write_bytes_atomic(path, payloads[w, r]), check, path)
    assert errors == []
    assert path.read_bytes() in payloads.values()
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]  # no temporary file left


def test_concurrent_npz_saves_of_one_spectrum_file(tmp_path: Path) -> None:
    """Spectrum.save used a fixed ``*.tmp.npz`` name: two writers of one file broke each
    other's archive (a torn zip, or FileNotFoundError on the rename)."""
    base = laplace_spectrum(icosphere(2), 12)
    spectra = [
        Spectrum(base.eigenvalues * (w + 1), base.eigenvectors, base.mass, base.area, 1, {})
        for w in range(WRITERS)
    ]
    path = tmp_path / "pose.npz"

    def check() -> None:
        s = Spectrum.load(path)
        scale = s.eigenvalues[1] / base.eigenvalues[1]
        np.testing.assert_array_equal(s.eigenvalues, base.eigenvalues * round(scale))

    errors = _race(lambda w, r: spectra[w].save(path), check, path)
    assert errors == []
    assert [p.name for p in tmp_path.iterdir()] == ["pose.npz"]


def test_failed_writer_leaves_the_target_and_no_temporary_file(tmp_path: Path) -> None:
    path = tmp_path / "figure.png"
    path.write_bytes(b"old")

    def broken(tmp: Path) -> None:
        tmp.write_bytes(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        _files.save_atomic(broken, path)
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["figure.png"]


def test_save_atomic_keeps_the_suffix_and_renames_what_the_writer_wrote(tmp_path: Path) -> None:
    seen: list[Path] = []

    def writer(tmp: Path) -> Path:
        seen.append(tmp)
        out = tmp.with_suffix(".npz")  # a save() that normalizes its suffix
        np.savez(out, x=np.arange(3))
        return out

    path = _files.save_atomic(writer, tmp_path / "a.npz")
    assert seen[0].suffix == ".npz" and seen[0].name.startswith(".a.npz.")
    np.testing.assert_array_equal(np.load(path)["x"], np.arange(3))
    assert [p.name for p in tmp_path.iterdir()] == ["a.npz"]


def test_temporary_names_are_unique_and_beside_the_target(tmp_path: Path) -> None:
    names = {_files.temporary_path(tmp_path / "x.json") for _ in range(1000)}
    assert len(names) == 1000
    assert all(p.parent == tmp_path and p.name.startswith(".x.json.") for p in names)


def test_digest_and_strict_json(tmp_path: Path) -> None:
    path = _files.write_text_atomic(tmp_path / "t.txt", "héllo\n")
    assert path.read_bytes() == "héllo\n".encode()
    assert (
        _files.file_digest(path) == hashlib.blake2b("héllo\n".encode(), digest_size=16).hexdigest()
    )
    doc = {"a": np.int64(3), "b": np.float32(0.5), "c": np.arange(2), "d": tmp_path}
    assert json.loads(_files.dumps(doc)) == {"a": 3, "b": 0.5, "c": [0, 1], "d": str(tmp_path)}
    with pytest.raises(ValueError, match="Out of range float"):
        _files.dumps({"x": float("nan")})
    with pytest.raises(TypeError, match="not JSON serializable: object"):
        _files.dumps({"x": object()})
