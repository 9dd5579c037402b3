"""The file layer (a leaf: imports nothing from spectralpose): atomic writes, digests, JSON.

Every file spectralpose writes goes through :func:`write_bytes_atomic` or :func:`save_atomic`:
the bytes go to a temporary file in the target's own folder whose name is unique to the call
(``.<name>.<16 hex digits>.tmp<suffix>``, created with ``O_EXCL``), are flushed to disk, and the
temporary file is renamed over the target (:func:`os.replace`, atomic on POSIX). Two writers of the
same path therefore never share a temporary file: the last rename wins and the target always
holds one writer's complete bytes, never a mix or a truncated file. On any failure the temporary
file is removed and the target is left as it was.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import secrets
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "dumps",
    "file_digest",
    "json_default",
    "save_atomic",
    "savez_atomic",
    "temporary_path",
    "write_bytes_atomic",
    "write_text_atomic",
]

#: Random bytes in a temporary name (16 hex digits): a collision between two concurrent writers
#: of one file has probability 2**-64, and ``O_EXCL`` turns even that into an error.
TOKEN_BYTES = 8


def temporary_path(path: Path, suffix: str = ".tmp") -> Path:
    """A fresh name beside ``path``: ``.<name>.<random hex>`` + ``suffix`` (hidden, same folder,
    hence the same file system, so the final rename is atomic)."""
    return path.with_name(f".{path.name}.{secrets.token_hex(TOKEN_BYTES)}{suffix}")


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_BINARY", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_bytes_atomic(path: str | Path, payload: bytes) -> Path:
    """Write ``payload`` to ``path`` atomically (see the module docstring); returns ``path``."""
    path = Path(path)
    tmp = temporary_path(path)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    fd = os.open(tmp, flags, 0o666)  # mode filtered by the umask, like open()
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(payload)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """:func:`write_bytes_atomic` of ``text`` as UTF-8 (newlines written as given)."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def save_atomic(save: Callable[[Path], object], path: str | Path) -> Path:
    """Run a writer that takes a file name (``np.savez``, ``Figure.savefig``, a ``save`` method)
    onto a fresh temporary name with the target's suffix, flush it, then rename it over ``path``.

    A writer that returns a :class:`~pathlib.Path` may have written there instead (a ``save``
    that appends a suffix); that file is the one renamed.
    """
    path = Path(path)
    tmp = temporary_path(path, ".tmp" + path.suffix)
    written = tmp
    try:
        out = save(tmp)
        if isinstance(out, Path):
            written = out
        _fsync(written)
        os.replace(written, path)
    except BaseException:
        for p in {tmp, written}:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(p)
        raise
    return path


def savez_atomic(path: str | Path, *, compressed: bool = False, **arrays: ArrayLike) -> Path:
    """``np.savez`` (or ``np.savez_compressed``) of ``arrays`` to ``path``, atomically.

    A ``path`` whose suffix is not ``.npz`` gets it (as ``np.savez`` would name the file); the
    path written is returned.
    """
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(".npz")
    savez = np.savez_compressed if compressed else np.savez
    # numpy's stub lets **kwds match allow_pickle: bool
    return save_atomic(lambda tmp: savez(tmp, **arrays), path)  # type: ignore[arg-type]


def file_digest(path: str | Path) -> str:
    """blake2b (128-bit) of a file's bytes, hex."""
    h = hashlib.blake2b(digest_size=16)
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def json_default(o: object) -> object:
    """``json.dumps(default=...)`` for NumPy scalars and arrays and paths."""
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def dumps(doc: object, *, indent: int | None = 2) -> str:
    """Strict JSON (NaN and infinities refused) with :func:`json_default`."""
    return json.dumps(doc, indent=indent, default=json_default, allow_nan=False)
