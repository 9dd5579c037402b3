"""Tests of spectralpose.mesh.io: exact round trips, format variants and a zoo of broken files."""

from __future__ import annotations

import functools
import os
import re
import struct
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from spectralpose.errors import InvalidMeshError, MeshFileError, MeshQualityWarning
from spectralpose.mesh import Mesh
from spectralpose.mesh.io import SUPPORTED_EXTENSIONS, load_mesh, save_mesh

REPO = Path(__file__).resolve().parents[2]

# --- procedural meshes ---------------------------------------------------------------------------
#: octahedron, outward-oriented; coordinates with full 53-bit mantissas, -0.0 and a subnormal
OCTA_VERTICES = np.array(
    [
        [1.0, -0.0, 5e-324],
        [-1.0 / 3.0, 0.0, 0.0],
        [0.1, 0.1 + 0.2, np.pi / 10],
        [0.0, -np.e, 0.0],
        [np.sqrt(2.0) / 7, 0.0, 1.0 + 2.0**-52],
        [0.0, 1e-7, -123456.789],
    ]
)
OCTA_FACES = np.array(
    [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
)

CUBE_VERTICES = np.array(
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
    dtype=np.float64,
)
#: outward quads; the top one is split into two triangles in the "mixed" variant
CUBE_QUADS = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (0, 4, 7, 3), (1, 2, 6, 5)]
CUBE_MIXED = [(0, 3, 2, 1), (4, 5, 6), (4, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (0, 4, 7, 3)]
CUBE_MIXED.append((1, 2, 6, 5))


def fan(polygons: list[tuple[int, ...]]) -> np.ndarray:
    """Reference fan triangulation (c0, ci, ci+1), written the obvious way."""
    return np.array([(p[0], p[i], p[i + 1]) for p in polygons for i in range(1, len(p) - 1)])


def octahedron() -> Mesh:
    return Mesh.from_arrays(OCTA_VERTICES, OCTA_FACES, name="octa")


def assert_same_bits(actual: np.ndarray, expected: np.ndarray) -> None:
    """Strongest predicate for coordinates: identical float64 bit patterns (keeps -0.0)."""
    assert actual.dtype == np.float64
    assert actual.shape == expected.shape
    np.testing.assert_array_equal(
        actual.view(np.uint64), np.ascontiguousarray(expected, dtype=np.float64).view(np.uint64)
    )


def assert_same_faces(actual: np.ndarray, expected: np.ndarray) -> None:
    assert actual.dtype == np.int64
    np.testing.assert_array_equal(actual, np.asarray(expected, dtype=np.int64))


def file_error(path: Path, detail: str) -> pytest.RaisesExc[MeshFileError]:
    """``pytest.raises(MeshFileError)``: the message starts with the path, then has ``detail``."""
    return pytest.raises(MeshFileError, match=rf"^{re.escape(str(path))}: .*{detail}")


def write(path: Path, content: str | bytes) -> Path:
    path.write_bytes(content.encode() if isinstance(content, str) else content)
    return path


def ply_header(fmt: str, body: str) -> bytes:
    return f"ply\nformat {fmt} 1.0\ncomment hand-written\n{body}end_header\n".encode()


# --- round trips ---------------------------------------------------------------------------------
ROUND_TRIP_CASES = [
    ("m.obj", {}),
    ("m.off", {}),
    ("m.ply", {"binary": True}),
    ("m.ply", {"binary": False}),
    ("UPPER.OBJ", {}),
    ("Upper.Ply", {}),
]


@pytest.mark.parametrize(("filename", "options"), ROUND_TRIP_CASES)
def test_round_trip_is_exact(tmp_path: Path, filename: str, options: dict[str, bool]) -> None:
    path = tmp_path / filename
    save_mesh(path, octahedron(), **options)
    mesh = load_mesh(path)
    assert_same_bits(mesh.vertices, OCTA_VERTICES)
    assert_same_faces(mesh.faces, OCTA_FACES)
    assert mesh.name == path.stem
    assert load_mesh(path, name="custom").name == "custom"
    assert [p.name for p in tmp_path.iterdir()] == [filename]  # no temporary file left behind


@pytest.mark.parametrize(("filename", "options"), ROUND_TRIP_CASES[:4])
@pytest.mark.parametrize("channels", [3, 4])
def test_round_trip_with_colors_keeps_geometry(
    tmp_path: Path, filename: str, options: dict[str, bool], channels: int
) -> None:
    colors = np.arange(6 * channels, dtype=np.uint8).reshape(6, channels) * 7
    path = tmp_path / filename
    save_mesh(path, octahedron(), vertex_colors=colors, **options)
    mesh = load_mesh(path)
    assert_same_bits(mesh.vertices, OCTA_VERTICES)
    assert_same_faces(mesh.faces, OCTA_FACES)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(
    noise=st.lists(
        st.floats(min_value=-0.25, max_value=0.25, allow_nan=False, allow_subnormal=True),
        min_size=18,
        max_size=18,
    ),
    scale=st.sampled_from([1e-6, 1.0, 3.7e5]),
)
def test_round_trip_is_exact_for_arbitrary_coordinates(noise: list[float], scale: float) -> None:
    base = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    vertices = (base + np.reshape(noise, (6, 3))) * scale
    mesh = Mesh.from_arrays(vertices, OCTA_FACES)
    with tempfile.TemporaryDirectory() as folder:
        for filename, options in ROUND_TRIP_CASES[:4]:
            path = Path(folder) / filename
            save_mesh(path, mesh, **options)
            loaded = load_mesh(path)
            assert_same_bits(loaded.vertices, vertices)
            assert_same_faces(loaded.faces, OCTA_FACES)


def test_save_overwrites_atomically_and_cleans_up_on_failure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "m.off"
    write(path, "old content")

    def broken_replace(src: object, dst: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        save_mesh(path, octahedron())
    assert path.read_bytes() == b"old content"
    assert [p.name for p in tmp_path.iterdir()] == ["m.off"]
    monkeypatch.undo()
    save_mesh(path, octahedron())
    assert path.read_bytes().startswith(b"OFF\n6 8 0\n")


# --- colours -------------------------------------------------------------------------------------
def read_ply_independently(path: Path, vertex_dtype: np.dtype) -> tuple[list[str], np.ndarray]:
    """Header lines and vertex records of a binary PLY, parsed without spectralpose."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    n = int(next(line.split()[2] for line in header if line.startswith("element vertex")))
    return header, np.frombuffer(data, dtype=vertex_dtype, count=n, offset=end)


def test_ply_colors_are_uchar_properties(tmp_path: Path) -> None:
    rgba = np.array([[255, 0, 0, 255], [0, 255, 0, 128], [0, 0, 255, 0]] * 2, dtype=np.uint8)
    path = tmp_path / "c.ply"
    save_mesh(path, octahedron(), vertex_colors=rgba)
    dtype = np.dtype([("xyz", "<f8", (3,)), ("rgba", "u1", (4,))])
    header, records = read_ply_independently(path, dtype)
    assert header[1] == "format binary_little_endian 1.0"
    assert header[3:10] == [
        "element vertex 6",
        "property double x",
        "property double y",
        "property double z",
        "property uchar red",
        "property uchar green",
        "property uchar blue",
    ]
    assert header[10] == "property uchar alpha"
    assert header[-2] == "property list uchar int vertex_indices"
    np.testing.assert_array_equal(records["rgba"], rgba)
    assert_same_bits(records["xyz"], OCTA_VERTICES)


def test_float_colors_are_converted_to_uint8(tmp_path: Path) -> None:
    rgb = np.linspace(0.0, 1.0, 18).reshape(6, 3)
    path = tmp_path / "c.ply"
    save_mesh(path, octahedron(), vertex_colors=rgb)
    dtype = np.dtype([("xyz", "<f8", (3,)), ("rgb", "u1", (3,))])
    header, records = read_ply_independently(path, dtype)
    assert "property uchar alpha" not in header
    np.testing.assert_array_equal(records["rgb"], np.rint(rgb * 255).astype(np.uint8))


def test_ascii_ply_and_off_and_obj_color_lines(tmp_path: Path) -> None:
    rgb = (np.arange(18, dtype=np.uint8).reshape(6, 3) * 13).astype(np.uint8)
    mesh = octahedron()
    save_mesh(tmp_path / "c.ply", mesh, vertex_colors=rgb, binary=False)
    ply_lines = (tmp_path / "c.ply").read_text().splitlines()
    body = ply_lines[ply_lines.index("end_header") + 1 :]
    np.testing.assert_array_equal([[int(x) for x in row.split()[3:]] for row in body[:6]], rgb)

    save_mesh(tmp_path / "c.off", mesh, vertex_colors=rgb)
    off_lines = (tmp_path / "c.off").read_text().splitlines()
    assert off_lines[:2] == ["COFF", "6 8 0"]
    off_colors = np.array([[int(x) for x in row.split()[3:]] for row in off_lines[2:8]])
    np.testing.assert_array_equal(off_colors, np.column_stack([rgb, np.full(6, 255)]))

    save_mesh(tmp_path / "c.obj", mesh, vertex_colors=rgb)
    v_rows = [row.split() for row in (tmp_path / "c.obj").read_text().splitlines()]
    obj_colors = np.array([[float(x) for x in row[4:]] for row in v_rows if row[0] == "v"])
    assert ((obj_colors >= 0) & (obj_colors <= 1)).all()
    np.testing.assert_array_equal(np.rint(obj_colors * 255).astype(np.uint8), rgb)


@pytest.mark.parametrize(
    ("colors", "message"),
    [
        (np.zeros((5, 3), np.uint8), r"vertex_colors: expected shape \(6, 3\) or \(6, 4\)"),
        (np.zeros((6, 2), np.uint8), r"got \(6, 2\)"),
        (np.zeros(6, np.uint8), r"got \(6,\)"),
        (np.zeros((6, 3), np.int64), r"vertex_colors: expected uint8 or float .*int64"),
        (np.zeros((6, 3), bool), r"vertex_colors: expected uint8 or float .*bool"),
        (np.full((6, 3), 2.0), r"vertex_colors: float colours must lie in \[0, 1\] .*\[2, 2\]"),
        (np.full((6, 4), np.nan), r"vertex_colors: float colours contain NaN"),
    ],
)
def test_invalid_vertex_colors(tmp_path: Path, colors: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        save_mesh(tmp_path / "c.ply", octahedron(), vertex_colors=colors)
    assert list(tmp_path.iterdir()) == []


def test_save_rejects_unknown_extension_and_non_mesh(tmp_path: Path) -> None:
    path = tmp_path / "m.stl"
    pattern = rf"^{re.escape(str(path))}: unknown mesh file extension \('\.stl'\); use one of "
    with pytest.raises(ValueError, match=pattern + r"\.obj, \.off, \.ply") as exc:
        save_mesh(path, octahedron())
    assert not isinstance(exc.value, MeshFileError)  # nothing was read
    with pytest.raises(TypeError, match=r"mesh: expected a Mesh \(got ndarray\)"):
        save_mesh(tmp_path / "m.obj", OCTA_VERTICES)  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []
    assert SUPPORTED_EXTENSIONS == (".obj", ".off", ".ply")


# --- OBJ variants --------------------------------------------------------------------------------
def test_obj_statements_corner_forms_and_negative_indices(tmp_path: Path) -> None:
    text = (
        "# exported by hand \u00e9\n"  # non-ASCII comment
        "mtllib cube.mtl\n"
        "o octa\n"
        "v 1 0 0 1.0\n"  # w ignored
        "v -1 0 0 0.5 0.5 0.5\n"  # colour ignored
        "v 0 1 0\n"
        "vt 0 0\nvt 1 0\nvt 0 1\n"
        "vn 0 0 1\n"
        "v 0 -1 0 # trailing comment\n"
        "\tv  0  0  1  \n"
        "g top K\u00f6rper\n"
        "usemtl red\n"
        "s 1\n"
        "f 1/1/1 3/2/1 5/3/1\n"
        "f 3//1 2//1 -1//1\n"  # -1 = vertex 5
        "f 2/1 4/2 \\\n 5/3\n"  # continued line
        "f -2 -5 -1\n"  # vertices 4, 1, 5 (5 defined so far)
        "l 1 2\n"
        "p 1\n"
        "v 0 0 -1\n"
        "f 3 1 -1\n"  # -1 = vertex 6 now
        "s off\n"
        "f -5/1/1 -4/2/1 -1/3/1\n"  # vertices 2, 3, 6
        "# a comment ending in a backslash continues nothing \\\n"
        "f -3 -5 -1\n"  # vertices 4, 2, 6
        "f 1 -3 6\r\n"
    )
    path = write(tmp_path / "variants.obj", text.encode("utf-8"))
    mesh = load_mesh(path)
    assert_same_faces(mesh.faces, OCTA_FACES)  # vertices 0:+x 1:-x 2:+y 3:-y 4:+z 5:-z
    assert_same_bits(
        mesh.vertices,
        np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float),
    )


def test_obj_full_octahedron_with_texture_and_normals(tmp_path: Path) -> None:
    rows = [f"v {x!r} {y!r} {z!r}" for x, y, z in OCTA_VERTICES.tolist()]
    rows += ["vt 0.5 0.5", "vn 0 0 1"]
    rows += [f"f {a + 1}/1/1 {b + 1}//1 {c - 6}/1" for a, b, c in OCTA_FACES.tolist()]
    path = write(tmp_path / "octa.obj", "\r\n".join(rows) + "\r\n")  # CRLF line ends
    mesh = load_mesh(path)
    assert_same_bits(mesh.vertices, OCTA_VERTICES)
    assert_same_faces(mesh.faces, OCTA_FACES)


def test_obj_utf8_bom_is_ignored(tmp_path: Path) -> None:
    save_mesh(tmp_path / "a.obj", octahedron())
    path = write(tmp_path / "bom.obj", b"\xef\xbb\xbf" + (tmp_path / "a.obj").read_bytes())
    assert_same_bits(load_mesh(path).vertices, OCTA_VERTICES)


def obj_text(polygons: list[tuple[int, ...]]) -> str:
    rows = [f"v {x} {y} {z}" for x, y, z in CUBE_VERTICES.tolist()]
    return "\n".join(rows + ["f " + " ".join(str(i + 1) for i in p) for p in polygons]) + "\n"


def off_text(polygons: list[tuple[int, ...]]) -> str:
    rows = [f"{x} {y} {z}" for x, y, z in CUBE_VERTICES.tolist()]
    faces = [f"{len(p)} " + " ".join(map(str, p)) for p in polygons]
    return "\n".join(["OFF", f"8 {len(polygons)} 0", *rows, *faces]) + "\n"


def ply_binary_polygons(endian: str, polygons: list[tuple[int, ...]]) -> bytes:
    fmt = "binary_little_endian" if endian == "<" else "binary_big_endian"
    header = ply_header(
        fmt,
        "element vertex 8\nproperty double x\nproperty double y\nproperty double z\n"
        f"element face {len(polygons)}\nproperty list uchar int vertex_indices\n",
    )
    data = CUBE_VERTICES.astype(endian + "f8").tobytes()
    data += b"".join(struct.pack(f"{endian}B{len(p)}i", len(p), *p) for p in polygons)
    return header + data


@pytest.mark.parametrize(
    ("filename", "make"),
    [
        ("q.obj", lambda p: obj_text(p).encode()),
        ("q.off", lambda p: off_text(p).encode()),
        ("le.ply", lambda p: ply_binary_polygons("<", p)),
        ("be.ply", lambda p: ply_binary_polygons(">", p)),
    ],
)
@pytest.mark.parametrize(("polygons", "n_split"), [(CUBE_QUADS, 6), (CUBE_MIXED, 5)])
def test_polygons_are_fan_triangulated_with_one_warning(
    tmp_path: Path, filename: str, make, polygons: list[tuple[int, ...]], n_split: int
) -> None:
    path = write(tmp_path / filename, make(polygons))
    with pytest.warns(MeshQualityWarning, match="fan-triangulated") as record:
        mesh = load_mesh(path)
    messages = [str(w.message) for w in record]
    assert len(messages) == 1
    assert messages[0].startswith(
        f"{path}: {n_split} polygons with more than 3 corners were fan-triangulated "
        f"({n_split} of {len(polygons)} faces, up to 4 corners, 12 triangles)"
    )
    assert_same_faces(mesh.faces, fan(polygons))
    assert_same_bits(mesh.vertices, CUBE_VERTICES)
    assert mesh.report.topology is not None and mesh.report.topology.closed


# --- OFF variants --------------------------------------------------------------------------------
def test_off_comments_blank_lines_and_counts_on_header_line(tmp_path: Path) -> None:
    rows = [
        f"{x!r}\t{y!r} {z!r}   # vertex {i}" for i, (x, y, z) in enumerate(OCTA_VERTICES.tolist())
    ]
    faces = [f"3 {a} {b} {c}" for a, b, c in OCTA_FACES.tolist()]
    text = "\n".join(
        ["# leading comment", "", "OFF 6 8 12 # counts here", "", *rows[:3], "# middle", "",
         *rows[3:], *faces, "", "# trailing comment", ""]
    )  # fmt: skip
    mesh = load_mesh(write(tmp_path / "c.off", text))
    assert_same_bits(mesh.vertices, OCTA_VERTICES)
    assert_same_faces(mesh.faces, OCTA_FACES)


@pytest.mark.parametrize("header", ["COFF", "NOFF", "CNOFF", "STOFF"])
def test_off_header_variants_and_face_colors(tmp_path: Path, header: str) -> None:
    extra = {"COFF": " 0.5 0.5 0.5 1", "NOFF": " 0 0 1", "CNOFF": " 0 0 1 255 0 0 255"}.get(
        header, " 0.5 0.5"
    )
    rows = [f"{x!r} {y!r} {z!r}{extra}" for x, y, z in OCTA_VERTICES.tolist()]
    faces = [f"3 {a} {b} {c} 255 0 {i}" for i, (a, b, c) in enumerate(OCTA_FACES.tolist())]
    text = "\n".join([header, "6 8 0", *rows, *faces]) + "\n"
    mesh = load_mesh(write(tmp_path / "h.off", text))
    assert_same_bits(mesh.vertices, OCTA_VERTICES)
    assert_same_faces(mesh.faces, OCTA_FACES)


# --- PLY variants --------------------------------------------------------------------------------
PLY_ENDIAN = {"binary_little_endian": "<", "binary_big_endian": ">"}


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian"])
@pytest.mark.parametrize(
    ("count_type", "index_type", "count_code", "index_code"),
    [("uchar", "int", "u1", "i4"), ("int", "int", "i4", "i4"), ("ushort", "uint", "u2", "u4")],
)
def test_binary_ply_skips_extra_properties_and_elements(
    tmp_path: Path, fmt: str, count_type: str, index_type: str, count_code: str, index_code: str
) -> None:
    e = PLY_ENDIAN[fmt]
    header = ply_header(
        fmt,
        "obj_info made in a test\n"
        "element camera 1\nproperty float view_x\nproperty list uchar float tags\n"
        "element vertex 6\nproperty short quality\nproperty double x\nproperty double y\n"
        "property double z\nproperty float nx\nproperty list uchar int neighbours\n"
        "property uchar red\n"
        f"element face 8\nproperty uchar flags\nproperty list {count_type} {index_type} "
        "vertex_indices\nproperty float face_quality\n"
        "element edge 2\nproperty int vertex1\nproperty int vertex2\n"
        "element tristrips 1\nproperty list int int vertex_indices\n",
    )
    data = struct.pack(f"{e}fB2f", 1.5, 2, 0.25, 0.75)
    for i, (x, y, z) in enumerate(OCTA_VERTICES.tolist()):  # varying neighbour list lengths
        data += struct.pack(f"{e}h3dfB{i % 3}iB", i, x, y, z, 0.5, i % 3, *range(i % 3), 200)
    fdt = np.dtype(
        [("flags", "u1"), ("n", e + count_code), ("idx", e + index_code, (3,)), ("q", e + "f4")]
    )
    faces = np.zeros(8, dtype=fdt)
    faces["n"], faces["idx"], faces["q"] = 3, OCTA_FACES, 0.5
    data += faces.tobytes()
    data += struct.pack(f"{e}4i", 0, 1, 2, 3)
    data += struct.pack(f"{e}i5i", 5, 0, 1, 2, 3, -1)
    mesh = load_mesh(write(tmp_path / "extra.ply", header + data))
    assert_same_bits(mesh.vertices, OCTA_VERTICES)
    assert_same_faces(mesh.faces, OCTA_FACES)


@pytest.mark.parametrize("vertex_type", ["float", "double", "int", "short", "uchar"])
@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian"])
def test_binary_ply_vertex_types(tmp_path: Path, fmt: str, vertex_type: str) -> None:
    code = {"float": "f4", "double": "f8", "int": "i4", "short": "i2", "uchar": "u1"}[vertex_type]
    e = PLY_ENDIAN[fmt]
    header = ply_header(
        fmt,
        f"element vertex 8\nproperty {vertex_type} x\nproperty {vertex_type} y\n"
        f"property {vertex_type} z\nelement face 12\nproperty list uchar uint vertex_index\n",
    )
    triangles = fan(CUBE_QUADS)
    fdt = np.dtype([("n", "u1"), ("idx", e + "u4", (3,))])
    frec = np.zeros(12, dtype=fdt)
    frec["n"], frec["idx"] = 3, triangles
    data = (CUBE_VERTICES * 3).astype(e + code).tobytes() + frec.tobytes()
    mesh = load_mesh(write(tmp_path / "t.ply", header + data))
    assert_same_bits(mesh.vertices, CUBE_VERTICES * 3)
    assert_same_faces(mesh.faces, triangles)


def test_ascii_ply_handwritten_with_extras(tmp_path: Path) -> None:
    header = ply_header(
        "ascii",
        "element vertex 6\nproperty float nx\nproperty double x\nproperty double y\n"
        "property double z\nproperty list uchar int extra\nproperty uchar red\n"
        "element face 8\nproperty list int int vertex_indices\nproperty uchar flag\n"
        "element edge 1\nproperty int vertex1\nproperty int vertex2\n",
    ).replace(b"\n", b"\r\n")
    rows = [
        f"0.5 {x!r} {y!r} {z!r} {i % 3}{''.join(f' {k}' for k in range(i % 3))} 7"
        for i, (x, y, z) in enumerate(OCTA_VERTICES.tolist())
    ]
    rows += [f"3  {a} {b} {c}\t1" for a, b, c in OCTA_FACES.tolist()]
    rows += ["0 1"]
    mesh = load_mesh(write(tmp_path / "a.ply", header + "\r\n".join(rows).encode() + b"\r\n"))
    assert_same_bits(mesh.vertices, OCTA_VERTICES)
    assert_same_faces(mesh.faces, OCTA_FACES)


def test_ply_face_element_first_and_no_trailing_newline(tmp_path: Path) -> None:
    header = ply_header(
        "ascii",
        "element face 8\nproperty list uchar int vertex_indices\n"
        "element vertex 6\nproperty double x\nproperty double y\nproperty double z\n",
    )
    rows = [f"3 {a} {b} {c}" for a, b, c in OCTA_FACES.tolist()]
    rows += [f"{x!r} {y!r} {z!r}" for x, y, z in OCTA_VERTICES.tolist()]
    mesh = load_mesh(write(tmp_path / "f.ply", header + "\n".join(rows).encode()))
    assert_same_bits(mesh.vertices, OCTA_VERTICES)
    assert_same_faces(mesh.faces, OCTA_FACES)


# --- the bad-file zoo ----------------------------------------------------------------------------
@pytest.mark.parametrize("ext", [".obj", ".off", ".ply", ".OFF"])
@pytest.mark.parametrize("content", [b"", b"  \n\n \t\n"])
def test_empty_file(tmp_path: Path, ext: str, content: bytes) -> None:
    path = write(tmp_path / f"empty{ext}", content)
    with file_error(path, r"file is empty \(\d+ bytes(, all whitespace)?, byte 0\)"):
        load_mesh(path)


@pytest.mark.parametrize("ext", [".obj", ".off"])
def test_comments_only_text_file(tmp_path: Path, ext: str) -> None:
    path = write(tmp_path / f"c{ext}", "# nothing here\n\n# still nothing\n")
    with file_error(path, r"no (statements|data) \(only blank lines or comments, line 3\)"):
        load_mesh(path)


def test_missing_file_is_file_not_found(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"nothing\.obj"):
        load_mesh(tmp_path / "nothing.obj")


@pytest.mark.parametrize("name", ["m.stl", "m", "m.obj.gz", "m.ply2"])
def test_unknown_extension(tmp_path: Path, name: str) -> None:
    path = write(tmp_path / name, "v 0 0 0\n")
    with file_error(path, r"unknown mesh file extension .*; use one of \.obj, \.off, \.ply"):
        load_mesh(path)


@pytest.mark.parametrize("ext", [".obj", ".off", ".ply"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_bytes(tmp_path: Path, ext: str, seed: int) -> None:
    noise = np.random.default_rng(seed).integers(0, 256, 4096, dtype=np.uint8).tobytes()
    path = write(tmp_path / f"noise{ext}", noise)
    with file_error(path, r"(line \d+|byte \d+)"):
        load_mesh(path)


@pytest.mark.parametrize("ext", [".obj", ".off"])
def test_binary_ply_renamed_to_text_format(tmp_path: Path, ext: str) -> None:
    save_mesh(tmp_path / "m.ply", octahedron())
    path = write(tmp_path / f"m{ext}", (tmp_path / "m.ply").read_bytes())
    with file_error(path, r"(unknown OBJ statement \('ply', line 1\)|line \d+, byte \d+)"):
        load_mesh(path)


def test_text_renamed_to_ply(tmp_path: Path) -> None:
    save_mesh(tmp_path / "m.off", octahedron())
    path = write(tmp_path / "m.ply", (tmp_path / "m.off").read_bytes())
    with file_error(path, r"not a PLY file \(starts with 'OFF\\n6 8 ', byte 0\)"):
        load_mesh(path)


# OBJ ----------------------------------------------------------------------------------------------
OBJ_OK = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"


@pytest.mark.parametrize(
    ("text", "detail"),
    [
        (OBJ_OK + "f 1 2\n", r"face has fewer than 3 corners \(2 given, line 4\)"),  # cut short
        (OBJ_OK + "f 1 2 3\nv 0 0", r"vertex has fewer than 3 coordinates \(2 given, line 5\)"),
        (OBJ_OK + "f 1 2.5 3\n", r"face vertex index is not an integer \('2\.5', line 4\)"),
        (OBJ_OK + "f 1 2 x/1\n", r"face vertex index is not an integer \('x', line 4\)"),
        (OBJ_OK + "f 1 2 /1/1\n", r"face corner has no vertex index \('/1/1', line 4\)"),
        (OBJ_OK + "f 1 2 99999999999999999999\n", r"not an integer|too large"),
        (OBJ_OK + "f 0 1 2\n", r"face vertex index 0 is invalid \('0', line 4\)"),
        (
            OBJ_OK + "f -1 -2 -4\n",
            r"relative face index reaches before the first vertex \(-4 with 3 vertices "
            r"defined so far, line 4\)",
        ),
        ("v 1,5 0 0\n" + OBJ_OK, r"vertex coordinate is not a number \('1,5', line 1\)"),
        ("v 1 0 0\nv 1 0x1 0\n", r"vertex coordinate is not a number \('0x1', line 2\)"),
        ("v 1 0 0\nv 1 1_0 0\n", r"vertex coordinate is not a number \('1_0', line 2\)"),
        ("v 1 0 0\nv 1 0 \xff\n", r"vertex coordinate is not a number \('\xff', line 2\)"),
        ("v 1 0 0\nv 1 0 3.4.5\n", r"vertex coordinate is not a number \('3\.4\.5', line 2\)"),
        ("v 1 0 0\nv 1 e 0\n", r"vertex coordinate is not a number \('e', line 2\)"),
        (OBJ_OK + "f 1 2 3-\n", r"face vertex index is not an integer \('3-', line 4\)"),
        (
            "v 1 0 0\nv 0 " + "1" * 80 + "x 0\n",
            r"vertex coordinate is not a number \('1{24}\.\.\.', line 2\)",
        ),
        (OBJ_OK + "f 1 2 " + "9" * 70 + "\n", r"face vertex index is too large \('9{24}\.\.\.'"),
        ("# c\nsolid cube\n" + OBJ_OK, r"unknown OBJ statement \('solid', line 2\)"),
        (OBJ_OK + "f 1 2 3\n\x00\x00", r"binary data in a text OBJ file \(byte 0x00, line 5, byte"),
        ("v 1 2 3 \\\n4\nf 1 1 1 x\n", r"face vertex index is not an integer \('x', line 3\)"),
    ],
)
def test_bad_obj(tmp_path: Path, text: str, detail: str) -> None:
    path = write(tmp_path / "bad.obj", text.encode("latin-1"))
    with file_error(path, detail):
        load_mesh(path)


def test_obj_very_long_numbers_are_parsed_exactly(tmp_path: Path) -> None:
    tiny = "0." + "0" * 80 + "123456789"
    text = f"v 1 0 {tiny}\nv 0 1 0\nv 0 0 1\nf 1 2 {'0' * 70}3\n"
    mesh = load_mesh(write(tmp_path / "long.obj", text))
    assert_same_bits(mesh.vertices, np.array([[1, 0, float(tiny)], [0, 1, 0], [0, 0, 1]]))
    assert_same_faces(mesh.faces, [[0, 1, 2]])


def test_file_without_faces_fails_the_gate(tmp_path: Path) -> None:
    for name, text in [("v.obj", OBJ_OK), ("v.off", "OFF\n3 0 0\n" + OBJ_OK.replace("v ", ""))]:
        path = write(tmp_path / name, text)
        with pytest.raises(InvalidMeshError, match=r"faces: no faces \(m = 0\)") as exc:
            load_mesh(path)
        assert exc.value.__notes__ == [f"while loading {path}"]


def test_truncated_obj(tmp_path: Path) -> None:
    save_mesh(tmp_path / "m.obj", octahedron())
    data = (tmp_path / "m.obj").read_bytes()
    path = write(tmp_path / "cut.obj", data[: data.rindex(b" ")])  # last face loses a corner
    n_lines = data.count(b"\n")
    with file_error(path, rf"face has fewer than 3 corners \(2 given, line {n_lines}\)"):
        load_mesh(path)


def test_gate_errors_keep_their_type_and_name_the_file(tmp_path: Path) -> None:
    path = write(tmp_path / "range.obj", OBJ_OK + "f 1 2 4\n")
    with pytest.raises(InvalidMeshError, match=r"faces: 1 faces use vertex indices outside") as exc:
        load_mesh(path)
    assert not isinstance(exc.value, MeshFileError)
    assert exc.value.__notes__ == [f"while loading {path}"]


# OFF ----------------------------------------------------------------------------------------------
def off_octa(n_v: int = 6, n_f: int = 8, header: str = "OFF") -> str:
    rows = [f"{x!r} {y!r} {z!r}" for x, y, z in OCTA_VERTICES.tolist()]
    faces = [f"3 {a} {b} {c}" for a, b, c in OCTA_FACES.tolist()]
    return "\n".join([header, f"{n_v} {n_f} 0", *rows, *faces]) + "\n"


@pytest.mark.parametrize(
    ("text", "detail"),
    [
        (off_octa(n_v=5), r"face size is not an integer \('0\.0', line 8\).*header vertex count"),
        (
            off_octa(n_v=7),
            r"file ends before all faces \(7 of the 8 faces declared in the header, line 16\)",
        ),
        (
            off_octa(n_v=20),
            r"file ends before all vertices \(14 of the 20 vertices declared in the header, "
            r"line 16\)",
        ),
        (
            off_octa(n_f=9),
            r"file ends before all faces \(8 of the 9 faces declared in the header, line 16\)",
        ),
        (off_octa(n_f=7), r"unexpected data after the last face \('3' after the 7 faces .*line 16"),
        (off_octa(header="PLY"), r"missing OFF header \(first token 'PLY', line 1\)"),
        (off_octa(header="4OFF"), r"only 3-D OFF files are supported \(header '4OFF', line 1\)"),
        (off_octa(header="OFF BINARY"), r"binary OFF is not supported .*line 1\)"),
        (off_octa().replace("6 8 0", "6 eight 0"), r"OFF header count is not an integer .*line 2"),
        (off_octa().replace("6 8 0", "6 8 0 1"), r"must hold 2 or 3 numbers \(4 values, line 2\)"),
        (off_octa().replace("6 8 0", "6 -8 0"), r"negative OFF header count \(6 -8, line 2\)"),
        ("OFF\n", r"file ends after the OFF header \(no vertex/face counts, line 1\)"),
        (
            off_octa().replace("3 0 2 4", "3 0 2.0 4"),
            r"face vertex index is not an integer .*line 9",
        ),
        (
            off_octa().replace("3 0 2 4", "2 0 2"),
            r"face has fewer than 3 vertices \(size 2, line 9",
        ),
        (off_octa().replace("3 0 2 4", "3 0 2"), r"fewer indices than its size \(2 of 3, line 9"),
        (off_octa().replace("0.0 -2.718", "0.0 -2,718"), r"not a number \('-2,718\d*', line 6\)"),
        (off_octa().replace("0.0 -2.718", "0.0"), r"fewer than 3 coordinates \(2 values, line 6\)"),
    ],
)
def test_bad_off(tmp_path: Path, text: str, detail: str) -> None:
    path = write(tmp_path / "bad.off", text)
    with file_error(path, detail):
        load_mesh(path)


def test_truncated_off(tmp_path: Path) -> None:
    save_mesh(tmp_path / "m.off", octahedron())
    data = (tmp_path / "m.off").read_bytes()
    path = write(tmp_path / "cut.off", data[: len(data) // 2])
    with file_error(path, r"file ends before all (vertices|faces) \(\d+ of the \d+ .*line \d+\)"):
        load_mesh(path)


# PLY ----------------------------------------------------------------------------------------------
VERTEX_XYZ = "element vertex 6\nproperty double x\nproperty double y\nproperty double z\n"
FACE_LIST = "element face 8\nproperty list uchar int vertex_indices\n"


def octa_binary(endian: str) -> bytes:
    fdt = np.dtype([("n", "u1"), ("idx", endian + "i4", (3,))])
    frec = np.zeros(8, dtype=fdt)
    frec["n"], frec["idx"] = 3, OCTA_FACES
    return OCTA_VERTICES.astype(endian + "f8").tobytes() + frec.tobytes()


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian"])
def test_binary_ply_shorter_than_header_says(tmp_path: Path, fmt: str) -> None:
    header = ply_header(fmt, VERTEX_XYZ + FACE_LIST)
    data = octa_binary(PLY_ENDIAN[fmt])
    full = len(header) + len(data)
    path = write(tmp_path / "cut.ply", header + data[:-5])  # face list cut
    with file_error(
        path, rf"binary PLY data ends early \(file has {full - 5} bytes, element 'face' .*byte"
    ):
        load_mesh(path)
    path = write(tmp_path / "cut.ply", header + data[:100])  # vertex block cut
    with file_error(
        path,
        rf"ends early \(file has {len(header) + 100} bytes, element 'vertex' needs at least "
        rf"{len(header) + 144}, byte {len(header) + 100}\)",
    ):
        load_mesh(path)


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian"])
def test_binary_ply_truncated_inside_varying_lists(tmp_path: Path, fmt: str) -> None:
    data = ply_binary_polygons(PLY_ENDIAN[fmt], CUBE_MIXED)
    path = write(tmp_path / "cut.ply", data[:-3])
    with file_error(path, rf"ends early \(file has {len(data) - 3} bytes, element 'face'"):
        load_mesh(path)


def test_binary_ply_truncated_at_record_boundaries(tmp_path: Path) -> None:
    header = ply_header("binary_little_endian", VERTEX_XYZ + FACE_LIST)
    h = len(header)
    path = write(tmp_path / "cut.ply", header + octa_binary("<")[:144])  # no face data at all
    with file_error(path, rf"element 'face' needs at least {h + 144 + 8}, byte {h + 144}\)"):
        load_mesh(path)
    data = ply_binary_polygons("<", CUBE_MIXED)
    start = data.index(b"end_header\n") + 11 + 8 * 24
    cut = start + 17 + 13 + 13  # a quad and two triangles, then nothing
    path = write(tmp_path / "cut.ply", data[:cut])
    with file_error(path, rf"needs at least {cut + 1}, byte {cut}\)"):
        load_mesh(path)


@pytest.mark.parametrize("fmt", ["ascii", "binary_big_endian"])
def test_ply_empty_elements_and_point_clouds(tmp_path: Path, fmt: str) -> None:
    header = ply_header(fmt, "element material 0\nproperty list uchar int ids\n" + VERTEX_XYZ)
    if fmt == "ascii":
        body = ASCII_BODY.split("\n3 ")[0].encode() + b"\n"
    else:
        body = OCTA_VERTICES.astype(">f8").tobytes()
    path = write(tmp_path / "points.ply", header + body)
    with pytest.raises(InvalidMeshError, match=r"faces: no faces \(m = 0\)"):
        load_mesh(path)


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian"])
def test_ply_with_zero_vertices_or_faces_fails_the_gate(tmp_path: Path, fmt: str) -> None:
    no_faces = FACE_LIST.replace("face 8", "face 0")
    header = ply_header(fmt, VERTEX_XYZ.replace("vertex 6", "vertex 0") + no_faces)
    path = write(tmp_path / "zero.ply", header)
    with pytest.raises(InvalidMeshError, match=r"vertices: no vertices \(n = 0\)") as exc:
        load_mesh(path)
    assert not isinstance(exc.value, MeshFileError)
    body = ASCII_BODY.split("\n3 ")[0].encode() + b"\n"
    if fmt != "ascii":
        body = OCTA_VERTICES.astype("<f8").tobytes()
    path = write(tmp_path / "zero.ply", ply_header(fmt, VERTEX_XYZ + no_faces) + body)
    with pytest.raises(InvalidMeshError, match=r"faces: no faces \(m = 0\)") as exc:
        load_mesh(path)
    assert not isinstance(exc.value, MeshFileError)


def test_binary_ply_wrong_counts(tmp_path: Path) -> None:
    header = ply_header("binary_little_endian", VERTEX_XYZ + FACE_LIST.replace("8", "7"))
    path = write(tmp_path / "counts.ply", header + octa_binary("<"))
    with file_error(path, r"13 bytes after the last element of the binary PLY \(byte "):
        load_mesh(path)
    header = ply_header("binary_little_endian", VERTEX_XYZ.replace("6", "9") + FACE_LIST)
    path = write(tmp_path / "counts.ply", header + octa_binary("<"))
    with file_error(path, r"ends early .*element 'face'.*byte"):
        load_mesh(path)


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian"])
def test_binary_ply_face_with_two_vertices(tmp_path: Path, fmt: str) -> None:
    polygons = [(0, 3, 2, 1), (4, 5), *CUBE_QUADS[2:]]  # face 1 is an edge (varying lengths)
    data = ply_binary_polygons(PLY_ENDIAN[fmt], polygons)
    path = write(tmp_path / "two.ply", data)
    face1 = data.index(b"end_header\n") + 11 + 8 * 24 + 1 + 4 * 4
    with file_error(path, rf"PLY face has fewer than 3 vertices \(face 1 has 2, byte {face1}\)"):
        load_mesh(path)
    data = ply_binary_polygons(PLY_ENDIAN[fmt], [(0, 1)] * 3)  # constant length 2
    path = write(tmp_path / "two.ply", data)
    face0 = data.index(b"end_header\n") + 11 + 8 * 24
    with file_error(path, rf"PLY face has fewer than 3 vertices \(face 0 has 2, byte {face0}\)"):
        load_mesh(path)


def test_binary_ply_negative_list_count(tmp_path: Path) -> None:
    header = ply_header(
        "binary_little_endian",
        VERTEX_XYZ + "element face 1\nproperty list int int vertex_indices\n",
    )
    data = OCTA_VERTICES.astype("<f8").tobytes() + struct.pack("<i", -3)
    path = write(tmp_path / "neg.ply", header + data)
    offset = len(header) + 144
    with file_error(path, rf"negative list length .*= -3, byte {offset}\)"):
        load_mesh(path)


ASCII_BODY = (
    "\n".join(f"{x!r} {y!r} {z!r}" for x, y, z in OCTA_VERTICES.tolist())
    + "\n"
    + "\n".join(f"3 {a} {b} {c}" for a, b, c in OCTA_FACES.tolist())
    + "\n"
)
ASCII_HEADER = ply_header("ascii", VERTEX_XYZ + FACE_LIST).decode()  # 10 lines


@pytest.mark.parametrize(
    ("text", "detail"),
    [
        (
            ASCII_HEADER + ASCII_BODY.rsplit("\n", 2)[0] + "\n",
            r"file ends before all 'face' records \(7 of the 8 declared in the header, line 23\)",
        ),
        (ASCII_HEADER + ASCII_BODY.replace("3 0 2 4", "3 0 2.5 4"), r"not an integer .*line 17"),
        (ASCII_HEADER + ASCII_BODY.replace("3 0 2 4", "3 0 2"), r"list length .*line 17\)"),
        (ASCII_HEADER + ASCII_BODY.replace("3 0 2 4", "3 0 2 4 5"), r"more values .*line 17\)"),
        (ASCII_HEADER + ASCII_BODY.replace("3 0 2 4", "2 0 2"), r"fewer than 3 .*line 17\)"),
        (ASCII_HEADER + ASCII_BODY + "0 1 2\n", r"unexpected data .*\('0', line 25\)"),
        (ASCII_HEADER + ASCII_BODY.replace("0.0 0.0", "0.0"), r"too few values .*line 12\)"),
        (ASCII_HEADER + ASCII_BODY.replace("0.0 0.0", "0.0 zero"), r"'zero', line 12\)"),
        (ASCII_HEADER.replace("double x", "double w"), r"no x property \(line 4\)"),
        (ASCII_HEADER.replace("vertex 6", "point 6"), r"declares no 'vertex' element"),
        (ASCII_HEADER.replace("double y", "real y"), r"bad PLY property line .*line 6\)"),
        (ASCII_HEADER.replace("list uchar", "list float"), r"bad PLY list property .*line 9"),
        (ASCII_HEADER.replace("uchar int", "uchar float"), r"floating-point item type \(line 8"),
        (ASCII_HEADER.replace("vertex_indices", "corners"), r"no vertex_indices list \(line 8"),
        (ASCII_HEADER.replace("face 8", "face eight"), r"bad PLY element line .*line 8\)"),
        (ASCII_HEADER.replace("format ascii", "format text"), r"bad PLY format line .*line 2\)"),
        (ASCII_HEADER.replace("format ascii 1.0\n", ""), r"has no format line \(missing, line"),
        (ASCII_HEADER.replace("comment", "remark"), r"unknown PLY header line .*line 3\)"),
        ("ply\nformat ascii 1.0\nproperty float x\nend_header\n", r"property before any element"),
        (ASCII_HEADER.replace("end_header", "end"), r"no 'end_header' line .*byte \d+\)"),
        (ASCII_HEADER.replace("hand-written", "hand-\x01"), r"not ASCII text \(byte 0x01, line 3"),
        (ASCII_HEADER + ASCII_BODY.replace("3 0 2 4", "3 0 2 \x00"), r"binary data .*line 17"),
    ],
)
def test_bad_ply(tmp_path: Path, text: str, detail: str) -> None:
    path = write(tmp_path / "bad.ply", text.encode("latin-1"))
    with file_error(path, detail):
        load_mesh(path)


def test_truncated_ascii_ply_written_by_save(tmp_path: Path) -> None:
    save_mesh(tmp_path / "m.ply", octahedron(), binary=False)
    data = (tmp_path / "m.ply").read_bytes()
    path = write(tmp_path / "cut.ply", data[: len(data) - 30])
    with file_error(path, r"(file ends before all 'face' records|list length).*line \d+\)"):
        load_mesh(path)


# --- real data -----------------------------------------------------------------------------------
REAL_FILES = [
    "tosca/cat/cat0.off",
    "psb_shrec07/off/1.off",
    "sumner_deftransfer/horse-poses/horse-08.obj",
    "cragl_skinning/cube/cube.obj",  # v/vt/vn corners
]


def real_file(relative: str) -> Path:
    default = REPO.parent / "shared" / "data"
    root = Path(os.environ.get("SPECTRALPOSE_DATA", default)).expanduser()
    path = root / relative
    if not path.is_file():
        message = f"SPECTRALPOSE_DATA: {path} not found; set SPECTRALPOSE_DATA to the data folder"
        if os.environ.get("CI") == "true":
            pytest.fail(message)
        pytest.skip(message)
    return path


@pytest.mark.realdata
@pytest.mark.parametrize("relative", REAL_FILES)
def test_real_files_match_libigl(tmp_path: Path, relative: str) -> None:
    import igl

    path = real_file(relative)
    mesh = load_mesh(path)
    vertices, faces = igl.read_triangle_mesh(str(path))
    assert_same_bits(mesh.vertices, vertices)
    assert_same_faces(mesh.faces, faces)
    for filename, options in ROUND_TRIP_CASES[:4]:
        save_mesh(tmp_path / filename, mesh, **options)
        again = load_mesh(tmp_path / filename)
        assert_same_bits(again.vertices, vertices)
        assert_same_faces(again.faces, faces)


# --- robustness: mutated files fail cleanly -------------------------------------------------------
@functools.cache
def seed_files() -> dict[str, bytes]:
    """Valid files of every flavour, to be mutated."""
    colors = np.arange(18, dtype=np.uint8).reshape(6, 3)
    out = {"mixed-le.ply": ply_binary_polygons("<", CUBE_MIXED)}
    out["mixed-be.ply"] = ply_binary_polygons(">", CUBE_MIXED)
    with tempfile.TemporaryDirectory() as folder:
        for name, options in [
            ("a.obj", {}),
            ("a.off", {}),
            ("a.ply", {}),
            ("ascii.ply", {"binary": False}),
            ("c.off", {"vertex_colors": colors}),
            ("c.ply", {"vertex_colors": colors}),
        ]:
            path = Path(folder) / name
            save_mesh(path, octahedron(), **options)
            out[name] = path.read_bytes()
    return out


MUTATION_BYTES = [*b"0123456789 -+.eE/\n\t#\\vfOFply", 0, 13, 255]


@settings(
    max_examples=400,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    name=st.sampled_from(sorted(seed_files())),
    edits=st.lists(
        st.tuples(
            st.sampled_from(["replace", "insert", "delete", "truncate"]),
            st.floats(0.0, 1.0),
            st.one_of(st.sampled_from(MUTATION_BYTES), st.integers(0, 255)),
        ),
        min_size=1,
        max_size=3,
    ),
)
def test_mutated_files_load_or_fail_cleanly(name: str, edits: list[tuple[str, float, int]]) -> None:
    data = bytearray(seed_files()[name])
    for op, where, byte in edits:
        i = min(int(where * len(data)), max(len(data) - 1, 0))
        if op == "replace" and data:
            data[i] = byte
        elif op == "insert":
            data[i:i] = bytes([byte])
        elif op == "delete":
            del data[i : i + 1 + byte % 8]
        else:
            del data[i:]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / name
        path.write_bytes(bytes(data))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MeshQualityWarning)
            try:
                mesh = load_mesh(path)
            except MeshFileError as exc:
                assert str(exc).startswith(f"{path}: ")
                assert re.search(r"\((.*, )?(line|byte) \d+\)", str(exc))
            except InvalidMeshError as exc:  # parsed, rejected by the gate
                assert exc.__notes__ == [f"while loading {path}"]
            else:
                assert mesh.vertices.dtype == np.float64
                assert mesh.faces.dtype == np.int64


def test_huge_coordinates_do_not_leak_numpy_warnings(tmp_path: Path) -> None:
    path = write(tmp_path / "huge.off", off_octa().replace("1.0 -0.0", "1e200 -0.0"))
    with pytest.raises(InvalidMeshError, match="coordinates too large"):
        load_mesh(path)
