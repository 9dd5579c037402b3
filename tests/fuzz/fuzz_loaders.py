"""Coverage-guided fuzzing of the mesh loaders (OBJ, OFF, PLY) with atheris (libFuzzer).

An input is one selector byte (``data[0] % 3`` picks .obj / .off / .ply) and the file's bytes.
Every input must load, or raise MeshFileError / InvalidMeshError (a ValueError of ours); any
other exception is a crash, and so is a load slower than the -timeout (5 s: a hang).

    pip install atheris            # the `fuzz` extra
    python tests/fuzz/fuzz_loaders.py --seeds tests/fuzz/corpus      # write the seed files
    python tests/fuzz/fuzz_loaders.py WORK tests/fuzz/corpus -max_total_time=600 \
        -timeout=5 -max_len=4096 -rss_limit_mb=2048
    python tests/fuzz/fuzz_loaders.py -merge=1 MIN WORK tests/fuzz/corpus   # minimise

tests/unit/test_fuzz_corpus.py replays tests/fuzz/corpus through load_mesh on every test run.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

EXTENSIONS = (".obj", ".off", ".ply")


def split(data: bytes) -> tuple[str, bytes]:
    """The extension an input selects and the file bytes."""
    return (EXTENSIONS[data[0] % 3], data[1:]) if data else (".obj", b"")


def write_seeds(folder: Path) -> None:
    """Valid files of every flavour (the octahedron, plain, coloured, ascii and binary PLY)."""
    import tempfile

    import numpy as np

    from spectralpose.mesh.io import save_mesh
    from spectralpose.samples import icosphere

    folder.mkdir(parents=True, exist_ok=True)
    mesh = icosphere(0)
    colors = np.arange(mesh.n_vertices * 3, dtype=np.uint8).reshape(-1, 3)
    with tempfile.TemporaryDirectory() as tmp:
        for stem, ext, options in [
            ("plain", ".obj", {}),
            ("plain", ".off", {}),
            ("binary", ".ply", {}),
            ("ascii", ".ply", {"binary": False}),
            ("colour", ".off", {"vertex_colors": colors}),
            ("colour", ".ply", {"vertex_colors": colors}),
        ]:
            path = Path(tmp) / f"{stem}{ext}"
            save_mesh(path, mesh, **options)
            (folder / f"seed-{stem}{ext}").write_bytes(
                bytes([EXTENSIONS.index(ext)]) + path.read_bytes()
            )


def main() -> None:
    if len(sys.argv) == 3 and sys.argv[1] == "--seeds":
        write_seeds(Path(sys.argv[2]))
        return
    import atheris

    from spectralpose.errors import InvalidMeshError, MeshFileError
    from spectralpose.mesh import gate, io

    # instrument_imports() misses modules of the editable install's redirecting loader (its
    # coverage stayed flat); instrumenting the loaded functions works for every install
    for module in (io, gate):
        for value in vars(module).values():
            if callable(value) and getattr(value, "__module__", None) == module.__name__:
                if isinstance(value, type):
                    for member in vars(value).values():
                        if hasattr(member, "__code__"):
                            atheris.instrument_func(member)
                elif hasattr(value, "__code__"):
                    atheris.instrument_func(value)

    def one_input(data: bytes) -> None:
        ext, body = split(data)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # MeshQualityWarning and numpy's are fine here
            try:
                io._mesh_from_bytes(body, ext, f"fuzz{ext}", "fuzz")
            except (MeshFileError, InvalidMeshError):
                pass

    atheris.Setup(sys.argv, one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
