"""Reading and writing triangle meshes: Wavefront OBJ, OFF and PLY.

:func:`load_mesh` parses a file into raw arrays and hands them to :meth:`Mesh.from_arrays`, the
single validation gate; this module only checks what the *file format* can get wrong (syntax,
counts, truncation). Conventions:

* the format is chosen by the file extension, case-insensitively (``.obj``, ``.off``, ``.ply``);
* input vertex order is preserved and vertices are never merged;
* polygons with more than three corners are fan-triangulated (corner 0 joined to every other
  edge), with one :class:`~spectralpose.errors.MeshQualityWarning` per file;
* a file that cannot be parsed raises :class:`~spectralpose.errors.MeshFileError`, whose message
  names the file and the line (text formats) or byte offset (binary PLY) of the problem; a missing
  file raises the usual :class:`FileNotFoundError` (like every other :class:`OSError`).

Parsing is vectorized with NumPy over the whole file: token boundaries, line numbers and numbers
are computed with array operations, binary PLY elements are read with structured dtypes. The only
Python loop over records is the fallback for binary PLY lists whose lengths vary from record to
record (e.g. a mix of triangles and quads).

:func:`save_mesh` writes the same three formats atomically (temporary file + :func:`os.replace`),
text coordinates in shortest round-trip form (``repr``) and binary PLY coordinates as ``double``,
so that ``load_mesh(save_mesh(...))`` reproduces the arrays bit for bit.
"""

from __future__ import annotations

import os
import re
import struct
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from .._files import write_bytes_atomic
from ..errors import InvalidMeshError, MeshFileError, MeshQualityWarning
from .gate import Mesh

__all__ = ["SUPPORTED_EXTENSIONS", "load_mesh", "save_mesh", "save_polyline"]

#: File extensions understood by :func:`load_mesh` and :func:`save_mesh` (case-insensitive).
SUPPORTED_EXTENSIONS: tuple[str, ...] = (".obj", ".off", ".ply")

PathLike = str | os.PathLike[str]
_Kind = Literal["float", "int"]

# --- byte classes --------------------------------------------------------------------------------
_WHITESPACE = np.zeros(256, dtype=bool)
_WHITESPACE[[9, 10, 11, 12, 13, 32]] = True
#: control characters never found in a text mesh file (tab, newlines, \v and \f are whitespace)
_CONTROL = np.zeros(256, dtype=bool)
_CONTROL[[*range(9), *range(14, 32), 127]] = True
_FLOAT_CHARS = np.zeros(256, dtype=bool)
_FLOAT_CHARS[list(b"0123456789+-.eEnNaAiIfFtTyY")] = True  # digits, exponent, nan, inf(inity)
_FLOAT_CHARS[0] = True  # padding of the fixed-width gather
_INT_CHARS = np.zeros(256, dtype=bool)
_INT_CHARS[list(b"0123456789+-")] = True
_INT_CHARS[0] = True
#: tokens longer than this are converted one by one in Python instead of in a fixed-width array
_MAX_VECTOR_TOKEN = 64

_NEWLINE, _HASH, _SLASH, _BACKSLASH, _CR = 10, 35, 47, 92, 13


def _show(token: bytes, limit: int = 24) -> str:
    """A token as it appears in messages: decoded leniently and shortened."""
    text = token.decode("latin-1")
    return repr(text if len(text) <= limit else text[:limit] + "...")


@dataclass(frozen=True)
class _Tokens:
    """Whitespace-separated tokens of a text file and the lines ("records") they form.

    A record is a non-empty logical line (a line after comment removal and, for OBJ, joining of
    ``\\``-continued lines). Arrays are int64; positions are byte offsets into ``buf``.
    """

    path: str
    fmt: str
    buf: np.ndarray  # (b,) uint8
    start: np.ndarray  # (k,) first byte of each token
    end: np.ndarray  # (k,) one past the last byte of each token
    line: np.ndarray  # (k,) physical 1-based line number of each token
    rec_first: np.ndarray  # (r,) index of the first token of each record
    rec_ntok: np.ndarray  # (r,) number of tokens of each record
    last_line: int  # physical number of the last line of the file

    @property
    def n_records(self) -> int:
        return int(self.rec_first.size)

    def rec_line(self, rec: int | np.integer) -> int:
        return int(self.line[self.rec_first[rec]])

    def token(self, i: int | np.integer) -> bytes:
        return self.buf[int(self.start[i]) : int(self.end[i])].tobytes()

    def fail(self, what: str, observed: str, line: int, fix: str) -> MeshFileError:
        return MeshFileError(f"{self.path}: {what} ({observed}, line {line}); {fix}")

    def strings(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """Fixed-width gather of byte ranges: an ``(k, w)`` uint8 array, zero-padded."""
        length = end - start
        width = max(int(length.max()), 1)
        cols = np.arange(width)
        chars = np.take(self.buf, start[:, None] + cols, mode="clip")
        chars[cols >= length[:, None]] = 0
        return chars

    def numbers(
        self,
        start: np.ndarray,
        end: np.ndarray,
        line: np.ndarray,
        *,
        kind: _Kind,
        what: str,
        fix: str,
    ) -> np.ndarray:
        """Convert byte ranges to float64 or int64, naming the line of the first bad one."""
        dtype = np.float64 if kind == "float" else np.int64
        if start.size == 0:
            return np.zeros(0, dtype=dtype)
        noun = "a number" if kind == "float" else "an integer"
        convert: Callable[[bytes], float | int] = float if kind == "float" else int
        allowed = _FLOAT_CHARS if kind == "float" else _INT_CHARS
        if int((end - start).max()) > _MAX_VECTOR_TOKEN:  # absurdly long tokens: one by one
            values = []
            for s, e, ln in zip(start.tolist(), end.tolist(), line.tolist(), strict=True):
                token = self.buf[s:e].tobytes()
                try:
                    if not allowed[self.buf[s:e]].all():
                        raise ValueError(token)
                    value = convert(token)
                except (ValueError, OverflowError):
                    raise self.fail(f"{what} is not {noun}", _show(token), ln, fix) from None
                if kind == "int" and abs(int(value)) > np.iinfo(np.int64).max:
                    raise self.fail(f"{what} is too large", _show(token), ln, fix)
                values.append(value)
            return np.asarray(values, dtype=dtype)
        chars = self.strings(start, end)
        bad_rows = np.flatnonzero(~allowed[chars].all(axis=1))
        if bad_rows.size:
            i = int(bad_rows[0])
            token = self.buf[int(start[i]) : int(end[i])].tobytes()
            raise self.fail(f"{what} is not {noun}", _show(token), int(line[i]), fix)
        text = chars.view(f"S{chars.shape[1]}").ravel()
        try:
            return text.astype(dtype)
        except (ValueError, OverflowError):
            for i, token in enumerate(text.tolist()):
                try:
                    value = convert(token)
                except ValueError:
                    raise self.fail(
                        f"{what} is not {noun}", _show(token), int(line[i]), fix
                    ) from None
                if kind == "int" and abs(int(value)) > np.iinfo(np.int64).max:
                    raise self.fail(
                        f"{what} is too large", _show(token), int(line[i]), fix
                    ) from None
            raise  # pragma: no cover - numpy rejected a token Python accepts

    def numbers_at(self, tok: np.ndarray, *, kind: _Kind, what: str, fix: str) -> np.ndarray:
        """:meth:`numbers` of whole tokens given by index."""
        return self.numbers(
            self.start[tok], self.end[tok], self.line[tok], kind=kind, what=what, fix=fix
        )


def _tokenize(
    path: str,
    data: bytes,
    fmt: str,
    *,
    offset: int = 0,
    first_line: int = 1,
    comments: bool,
    continuation: bool,
) -> _Tokens:
    """Split ``data[offset:]`` into tokens and records, fully vectorized.

    ``comments``: ``#`` starts a comment that runs to the end of the line. ``continuation``: a
    backslash right before a line break joins the next line (OBJ).
    """
    buf = np.frombuffer(data, dtype=np.uint8, offset=offset)
    if offset == 0 and data.startswith(b"\xef\xbb\xbf"):  # UTF-8 byte-order mark
        buf = buf.copy()
        buf[:3] = 32
    control = np.flatnonzero(_CONTROL[buf])
    if control.size:
        b = int(control[0])
        bad_line = first_line + int(np.count_nonzero(buf[:b] == _NEWLINE))
        raise MeshFileError(
            f"{path}: binary data in a text {fmt} file (byte 0x{int(buf[b]):02x}, line {bad_line}, "
            f"byte {offset + b}); check that the file really is {fmt} text and is not corrupted"
        )
    newline = np.flatnonzero(buf == _NEWLINE)
    space = _WHITESPACE[buf]  # a fresh array: safe to modify
    comment = None
    if comments:
        hashes = np.flatnonzero(buf == _HASH)
        if hashes.size:  # blank from the first '#' of a line up to its line break
            stop = np.append(newline, buf.size)[np.searchsorted(newline, hashes)]
            stop, first = np.unique(stop, return_index=True)
            delta = np.zeros(buf.size + 1, dtype=np.int8)
            delta[hashes[first]] = 1
            delta[stop] = -1
            comment = np.cumsum(delta[:-1], dtype=np.int8).view(bool)
            space |= comment
    logical = newline
    if continuation and newline.size:
        before = np.where(newline >= 1, buf[np.maximum(newline - 1, 0)], 0)
        before2 = np.where(newline >= 2, buf[np.maximum(newline - 2, 0)], 0)
        slash_at = np.where(
            before == _BACKSLASH,
            newline - 1,
            np.where((before == _CR) & (before2 == _BACKSLASH), newline - 2, -1),
        )
        joined = slash_at >= 0
        if comment is not None:  # a backslash inside a comment continues nothing
            joined &= ~comment[np.maximum(slash_at, 0)]
        if joined.any():
            space[slash_at[joined]] = True
            logical = newline[~joined]
    solid = (~space).view(np.int8)
    edge = np.diff(solid, prepend=np.int8(0), append=np.int8(0))
    start = np.flatnonzero(edge == 1)
    end = np.flatnonzero(edge == -1)
    line = first_line + np.searchsorted(newline, start)
    logical_line = line if logical is newline else np.searchsorted(logical, start)
    if start.size:
        rec_first = np.flatnonzero(np.diff(logical_line, prepend=logical_line[0] - 1) != 0)
    else:
        rec_first = np.zeros(0, dtype=np.int64)
    rec_ntok = np.diff(np.append(rec_first, start.size))
    return _Tokens(
        path=path,
        fmt=fmt,
        buf=buf,
        start=start,
        end=end,
        line=line,
        rec_first=rec_first,
        rec_ntok=rec_ntok,
        last_line=first_line + int(newline.size) - int(buf.size > 0 and buf[-1] == _NEWLINE),
    )


def _ranges(starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(s, s + n)`` for each pair, vectorized."""
    lengths = np.asarray(lengths, dtype=np.int64)
    offsets = np.cumsum(lengths) - lengths
    return np.repeat(np.asarray(starts, dtype=np.int64) - offsets, lengths) + np.arange(
        int(lengths.sum())
    )


@dataclass(frozen=True)
class _Polygons:
    """What a parser returns: vertices and polygons as a flat corner list."""

    vertices: np.ndarray  # (n, 3) float64
    corners: np.ndarray  # (K,) int64, 0-based
    counts: np.ndarray  # (m,) int64, every count >= 3, sum == K


def _fan_triangulate(corners: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Triangles ``(c0, c_i, c_i+1)`` of every polygon, in polygon order, as (T, 3) int64."""
    if counts.size == 0:
        return np.zeros((0, 3), dtype=np.int64)
    if bool((counts == 3).all()):
        return corners.reshape(-1, 3)
    n_tri = counts - 2
    first_corner = np.cumsum(counts) - counts
    base = np.repeat(first_corner, n_tri)
    step = np.arange(int(n_tri.sum())) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    return np.stack([corners[base], corners[base + step + 1], corners[base + step + 2]], axis=1)


# --- OBJ -----------------------------------------------------------------------------------------
#: every statement of the OBJ specification (Wavefront, Appendix B1); all but v and f are ignored
_OBJ_KEYWORDS = np.array(
    [
        *(b"vt", b"vn", b"vp", b"l", b"p", b"g", b"o", b"s", b"mg", b"usemtl", b"mtllib"),
        *(b"usemap", b"maplib", b"lod", b"shadow_obj", b"trace_obj", b"ctech", b"stech"),
        *(b"bevel", b"c_interp", b"d_interp", b"cstype", b"deg", b"bmat", b"step", b"curv"),
        *(b"curv2", b"surf", b"parm", b"trim", b"hole", b"scrv", b"sp", b"end", b"con"),
        *(b"call", b"csh", b"res"),
    ],
    dtype="S16",
)
_KEYWORD_WIDTH = 16


def _parse_obj(path: str, data: bytes) -> _Polygons:
    t = _tokenize(path, data, "OBJ", comments=True, continuation=True)
    if t.n_records == 0:
        raise MeshFileError(
            f"{path}: OBJ file has no statements (only blank lines or comments, line "
            f"{t.last_line}); write 'v x y z' and 'f i j k' lines"
        )
    head_start = t.start[t.rec_first]
    head_end = t.end[t.rec_first]
    head = t.strings(head_start, np.minimum(head_end, head_start + _KEYWORD_WIDTH))
    keyword = head.view(f"S{head.shape[1]}").ravel()
    short = (head_end - head_start) <= _KEYWORD_WIDTH
    is_v = (keyword == b"v") & short
    is_f = (keyword == b"f") & short
    unknown = np.flatnonzero(~(is_v | is_f) & ~(np.isin(keyword, _OBJ_KEYWORDS) & short))
    if unknown.size:
        r = int(unknown[0])
        raise t.fail(
            "unknown OBJ statement",
            _show(t.token(t.rec_first[r])),
            t.rec_line(r),
            "OBJ lines start with a keyword such as v, vt, vn, f, g, o, s, usemtl or # "
            "(is this really an OBJ file?)",
        )

    v_rec = np.flatnonzero(is_v)
    v_ntok = t.rec_ntok[v_rec]
    few = np.flatnonzero(v_ntok < 4)
    if few.size:
        r = int(v_rec[few[0]])
        raise t.fail(
            "vertex has fewer than 3 coordinates",
            f"{int(v_ntok[few[0]]) - 1} given",
            t.rec_line(r),
            "write vertices as 'v x y z'",
        )
    coord_tok = (t.rec_first[v_rec][:, None] + np.arange(1, 4)).ravel()
    vertices = t.numbers_at(
        coord_tok,
        kind="float",
        what="vertex coordinate",
        fix="write coordinates as decimal numbers such as -1.25e-3",
    ).reshape(-1, 3)

    f_rec = np.flatnonzero(is_f)
    counts = t.rec_ntok[f_rec] - 1
    few = np.flatnonzero(counts < 3)
    if few.size:
        raise t.fail(
            "face has fewer than 3 corners",
            f"{int(counts[few[0]])} given",
            t.rec_line(f_rec[few[0]]),
            "a face lists at least 3 vertex indices: 'f i j k'",
        )
    corner_tok = _ranges(t.rec_first[f_rec] + 1, counts)
    c_start = t.start[corner_tok]
    c_end = t.end[corner_tok]
    c_line = t.line[corner_tok]
    slashes = np.flatnonzero(t.buf == _SLASH)
    if slashes.size:  # "v/vt/vn": the vertex index is the part before the first slash
        next_slash = np.append(slashes, t.buf.size)[np.searchsorted(slashes, c_start)]
        c_end = np.minimum(c_end, next_slash)
        empty = np.flatnonzero(c_end == c_start)
        if empty.size:
            i = int(empty[0])
            raise t.fail(
                "face corner has no vertex index",
                _show(t.token(corner_tok[i])),
                int(c_line[i]),
                "write corners as v, v/vt, v//vn or v/vt/vn",
            )
    index = t.numbers(
        c_start,
        c_end,
        c_line,
        kind="int",
        what="face vertex index",
        fix="OBJ face indices are whole numbers (1-based, or negative to count back from the "
        "latest vertex)",
    )
    zero = np.flatnonzero(index == 0)
    if zero.size:
        raise t.fail(
            "face vertex index 0 is invalid",
            _show(t.token(corner_tok[zero[0]])),
            int(c_line[zero[0]]),
            "OBJ indices start at 1 (negative indices count back from the latest vertex)",
        )
    defined = np.repeat(np.cumsum(is_v)[f_rec], counts)  # vertices defined before each face
    corners = np.where(index > 0, index - 1, defined + index)
    before_first = np.flatnonzero(corners < 0)
    if before_first.size:
        i = int(before_first[0])
        raise t.fail(
            "relative face index reaches before the first vertex",
            f"{int(index[i])} with {int(defined[i])} vertices defined so far",
            int(c_line[i]),
            "negative OBJ indices count back from the latest 'v' line: fix the index",
        )
    return _Polygons(vertices, corners, counts)


# --- OFF -----------------------------------------------------------------------------------------
_OFF_HEADER = re.compile(rb"(ST)?(C)?(N)?(4)?(n)?OFF")


def _parse_off(path: str, data: bytes) -> _Polygons:
    t = _tokenize(path, data, "OFF", comments=True, continuation=False)
    if t.n_records == 0:
        raise MeshFileError(
            f"{path}: OFF file has no data (only blank lines or comments, line {t.last_line}); "
            "the file must start with an OFF header"
        )
    header = t.token(t.rec_first[0])
    header_line = t.rec_line(0)
    match = _OFF_HEADER.fullmatch(header)
    if match is None:
        raise t.fail(
            "missing OFF header",
            f"first token {_show(header)}",
            header_line,
            "the first line must be OFF, COFF, NOFF or CNOFF (is this really an OFF file?)",
        )
    if match.group(4) or match.group(5):
        raise t.fail(
            "only 3-D OFF files are supported",
            f"header {_show(header)}",
            header_line,
            "convert the file to a plain 3-D OFF",
        )
    header_ntok = int(t.rec_ntok[0])
    if header_ntok >= 2 and t.token(t.rec_first[0] + 1) == b"BINARY":
        raise t.fail(
            "binary OFF is not supported",
            "header 'OFF BINARY'",
            header_line,
            "convert the file to ascii OFF or to PLY",
        )
    if header_ntok == 1:  # counts on the next record
        if t.n_records < 2:
            raise t.fail(
                "file ends after the OFF header",
                "no vertex/face counts",
                t.last_line,
                "the header must be followed by 'n_vertices n_faces n_edges'",
            )
        count_tok = t.rec_first[1] + np.arange(int(t.rec_ntok[1]))
        first_data = 2
    else:  # counts on the header line: "OFF 8 12 0"
        count_tok = t.rec_first[0] + np.arange(1, header_ntok)
        first_data = 1
    count_line = int(t.line[count_tok[0]])
    if count_tok.size not in (2, 3):
        raise t.fail(
            "OFF counts line must hold 2 or 3 numbers",
            f"{count_tok.size} values",
            count_line,
            "write 'n_vertices n_faces n_edges' after the header",
        )
    counts_fix = "write 'n_vertices n_faces n_edges' as non-negative integers after the header"
    n_v, n_f = (
        int(c)
        for c in t.numbers_at(count_tok[:2], kind="int", what="OFF header count", fix=counts_fix)
    )
    if n_v < 0 or n_f < 0:
        raise t.fail("negative OFF header count", f"{n_v} {n_f}", count_line, counts_fix)

    available = t.n_records - first_data
    if available < n_v:
        raise t.fail(
            "file ends before all vertices",
            f"{available} of the {n_v} vertices declared in the header",
            t.last_line,
            "the file is truncated or the header vertex count is wrong",
        )
    v_rec = np.arange(first_data, first_data + n_v)
    v_ntok = t.rec_ntok[v_rec]
    few = np.flatnonzero(v_ntok < 3)
    if few.size:
        raise t.fail(
            "vertex line has fewer than 3 coordinates",
            f"{int(v_ntok[few[0]])} values",
            t.rec_line(v_rec[few[0]]),
            "write 'x y z' per vertex; check the header vertex count",
        )
    vertices = t.numbers_at(
        (t.rec_first[v_rec][:, None] + np.arange(3)).ravel(),
        kind="float",
        what="vertex coordinate",
        fix="write coordinates as decimal numbers; check the header vertex count",
    ).reshape(-1, 3)

    first_face = first_data + n_v
    available = t.n_records - first_face
    if available < n_f:
        raise t.fail(
            "file ends before all faces",
            f"{available} of the {n_f} faces declared in the header",
            t.last_line,
            "the file is truncated or the header face count is wrong",
        )
    f_rec = np.arange(first_face, first_face + n_f)
    f_first = t.rec_first[f_rec]
    face_fix = (
        "a face line is 'k i1 ... ik' with k >= 3 (if vertex lines are read as faces, the header "
        "vertex count is too small)"
    )
    counts = t.numbers_at(f_first, kind="int", what="face size", fix=face_fix)
    few = np.flatnonzero(counts < 3)
    if few.size:
        raise t.fail(
            "face has fewer than 3 vertices",
            f"size {int(counts[few[0]])}",
            t.rec_line(f_rec[few[0]]),
            face_fix,
        )
    short = np.flatnonzero(t.rec_ntok[f_rec] - 1 < counts)
    if short.size:
        i = int(short[0])
        raise t.fail(
            "face line lists fewer indices than its size",
            f"{int(t.rec_ntok[f_rec[i]]) - 1} of {int(counts[i])}",
            t.rec_line(f_rec[i]),
            face_fix,
        )
    corners = t.numbers_at(
        _ranges(f_first + 1, counts),
        kind="int",
        what="face vertex index",
        fix="OFF face indices are whole 0-based numbers",
    )
    if t.n_records > first_face + n_f:
        r = first_face + n_f
        raise t.fail(
            "unexpected data after the last face",
            f"{_show(t.token(t.rec_first[r]))} after the {n_f} faces declared in the header",
            t.rec_line(r),
            "fix the header counts or remove the trailing lines",
        )
    return _Polygons(vertices, corners, counts)


# --- PLY -----------------------------------------------------------------------------------------
_PLY_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_STRUCT_CODES = {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I"}
_PLY_FORMATS = {"ascii": "", "binary_little_endian": "<", "binary_big_endian": ">"}
_PLY_END_HEADER = re.compile(rb"(?:^|\n)end_header[ \t]*(?:\r?\n|\Z)")
_FACE_LISTS = ("vertex_indices", "vertex_index")


@dataclass(frozen=True)
class _PlyProperty:
    name: str
    dtype: str  # value type code ("f4"); the item type for a list
    count_dtype: str | None = None  # the count type code of a list property, None for scalars

    @property
    def is_list(self) -> bool:
        return self.count_dtype is not None


@dataclass
class _PlyElement:
    name: str
    count: int
    line: int
    properties: list[_PlyProperty] = field(default_factory=list)

    def find(self, *names: str, is_list: bool) -> int | None:
        for i, p in enumerate(self.properties):
            if p.name in names and p.is_list == is_list:
                return i
        return None


@dataclass
class _ElementData:
    """The values of the properties asked for, and where each record is (line or byte)."""

    scalars: dict[int, np.ndarray] = field(default_factory=dict)
    lists: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)  # counts, items
    #: (count,) line number (ascii) or byte offset (binary) of each record
    where: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def _parse_ply_header(path: str, data: bytes) -> tuple[str, list[_PlyElement], int, int]:
    """Return ``(format, elements, data offset, number of header lines)``."""
    if not (data.startswith((b"ply\n", b"ply\r\n")) or data.rstrip(b"\r\n") == b"ply"):
        raise MeshFileError(
            f"{path}: not a PLY file (starts with {_show(data[:8])}, byte 0); a PLY file starts "
            "with the line 'ply'"
        )
    match = _PLY_END_HEADER.search(data)
    if match is None:
        raise MeshFileError(
            f"{path}: PLY header has no 'end_header' line (file of {len(data)} bytes, byte "
            f"{len(data)}); the file is truncated or not a PLY file"
        )
    header = data[: match.end()]
    header_bytes = np.frombuffer(header, dtype=np.uint8)
    bad = np.flatnonzero((header_bytes >= 128) | _CONTROL[header_bytes])
    if bad.size:
        b = int(bad[0])
        line = header.count(b"\n", 0, b) + 1
        raise MeshFileError(
            f"{path}: PLY header is not ASCII text (byte 0x{header[b]:02x}, line {line}, byte "
            f"{b}); the header must be plain ASCII"
        )
    lines = header.decode("ascii").splitlines()
    fmt: str | None = None
    elements: list[_PlyElement] = []

    def fail(what: str, observed: str, number: int, fix: str) -> MeshFileError:
        return MeshFileError(f"{path}: {what} ({observed}, line {number}); {fix}")

    for number, text in enumerate(lines[1:-1], start=2):
        words = text.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        key = words[0]
        if key == "format":
            if len(words) != 3 or words[1] not in _PLY_FORMATS:
                raise fail(
                    "bad PLY format line",
                    repr(text),
                    number,
                    "use 'format ascii 1.0', 'format binary_little_endian 1.0' or "
                    "'format binary_big_endian 1.0'",
                )
            fmt = words[1]
        elif key == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise fail(
                    "bad PLY element line",
                    repr(text),
                    number,
                    "write 'element <name> <count>' with a non-negative integer count",
                )
            elements.append(_PlyElement(words[1], int(words[2]), number))
        elif key == "property":
            if not elements:
                raise fail(
                    "PLY property before any element",
                    repr(text),
                    number,
                    "declare 'element <name> <count>' first",
                )
            if len(words) == 5 and words[1] == "list":
                ctype, itype = _PLY_TYPES.get(words[2]), _PLY_TYPES.get(words[3])
                if ctype is None or itype is None or ctype[0] == "f":
                    raise fail(
                        "bad PLY list property",
                        repr(text),
                        number,
                        "write 'property list <integer count type> <item type> <name>' with "
                        f"types from {', '.join(_PLY_TYPES)}",
                    )
                elements[-1].properties.append(_PlyProperty(words[4], itype, ctype))
            elif len(words) == 3 and words[1] in _PLY_TYPES:
                elements[-1].properties.append(_PlyProperty(words[2], _PLY_TYPES[words[1]]))
            else:
                raise fail(
                    "bad PLY property line",
                    repr(text),
                    number,
                    f"write 'property <type> <name>' with a type from {', '.join(_PLY_TYPES)}",
                )
        else:
            raise fail(
                "unknown PLY header line",
                repr(text),
                number,
                "header lines start with format, element, property, comment or obj_info",
            )
    if fmt is None:
        raise fail(
            "PLY header has no format line",
            "missing",
            len(lines),
            "add 'format binary_little_endian 1.0' (or ascii / binary_big_endian) after 'ply'",
        )
    return fmt, elements, match.end(), len(lines)


def _ply_binary_truncated(
    path: str, data: bytes, el: _PlyElement, needed: int, at: int
) -> MeshFileError:
    return MeshFileError(
        f"{path}: binary PLY data ends early (file has {len(data)} bytes, element '{el.name}' "
        f"needs at least {needed}, byte {at}); the file is truncated or the header counts are "
        "wrong"
    )


def _take_values(arr: np.ndarray, offsets: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """Values of ``dtype`` stored at byte ``offsets`` of ``arr`` (uint8), vectorized."""
    if offsets.size == 0:
        return np.zeros(0, dtype=dtype)
    chars = arr[offsets[:, None] + np.arange(dtype.itemsize)]
    return chars.view(dtype).ravel()


def _read_ply_binary_element(
    path: str, data: bytes, offset: int, el: _PlyElement, endian: str, want: set[int]
) -> tuple[_ElementData, int]:
    """Read one element starting at byte ``offset``; return its data and the end offset."""
    out = _ElementData()
    props = el.properties
    dtypes = [np.dtype(endian + p.dtype) for p in props]
    cdtypes = [np.dtype(endian + p.count_dtype) if p.count_dtype else None for p in props]
    if el.count == 0:  # nothing stored
        for i in want:
            if props[i].is_list:
                out.lists[i] = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=dtypes[i]))
            else:
                out.scalars[i] = np.zeros(0, dtype=dtypes[i])
        return out, offset
    smallest = sum((c or d).itemsize for c, d in zip(cdtypes, dtypes, strict=True))
    if offset + smallest * el.count > len(data):  # even with empty lists it cannot fit
        raise _ply_binary_truncated(path, data, el, offset + smallest * el.count, len(data))

    # fast path: every list has the length it has in the first record -> one structured dtype
    fields: list[tuple[str, np.dtype] | tuple[str, np.dtype, tuple[int]]] = []
    first_counts: dict[int, int] = {}
    pos = offset
    constant = True
    for i in range(len(props)):
        cdt = cdtypes[i]
        if cdt is None:
            fields.append((f"p{i}", dtypes[i]))
            pos += dtypes[i].itemsize
            continue
        if pos + cdt.itemsize > len(data):
            raise _ply_binary_truncated(path, data, el, pos + cdt.itemsize, len(data))
        c = int(np.frombuffer(data, dtype=cdt, count=1, offset=pos)[0])
        if c <= 0:
            constant = False
            break
        first_counts[i] = c
        fields.append((f"c{i}", cdt))
        fields.append((f"p{i}", dtypes[i], (c,)))
        pos += cdt.itemsize + c * dtypes[i].itemsize
    record_size = pos - offset
    if constant and offset + record_size * el.count <= len(data):
        rec = np.frombuffer(data, dtype=np.dtype(fields), count=el.count, offset=offset)
        if all(bool((rec[f"c{i}"] == c).all()) for i, c in first_counts.items()):
            for i in want:
                values = rec[f"p{i}"]
                if props[i].is_list:
                    counts = np.full(el.count, first_counts[i], dtype=np.int64)
                    out.lists[i] = (counts, values.reshape(-1))
                else:
                    out.scalars[i] = values
            out.where = offset + record_size * np.arange(el.count, dtype=np.int64)
            return out, offset + record_size * el.count

    # fallback: lists of varying length -> walk the records (Python loop over list counts only)
    segments: list[tuple[int, int | None]] = []  # (bytes of scalars before, list index or None)
    run = 0
    for i, p in enumerate(props):
        if p.is_list:
            segments.append((run, i))
            run = 0
        else:
            run += dtypes[i].itemsize
    segments.append((run, None))
    readers = {
        i: (struct.Struct(endian + _STRUCT_CODES[p.count_dtype]), c_dt.itemsize)
        for i, (p, c_dt) in enumerate(zip(props, cdtypes, strict=True))
        if p.count_dtype is not None and c_dt is not None
    }
    n = len(data)
    seg_start = [np.empty(el.count, dtype=np.int64) for _ in segments]
    counts_of = {i: np.empty(el.count, dtype=np.int64) for i in readers}
    pos = offset
    for r in range(el.count):
        for s, (skip, li) in enumerate(segments):
            seg_start[s][r] = pos
            pos += skip
            if li is None:
                continue
            reader, csize = readers[li]
            if pos + csize > n:
                raise _ply_binary_truncated(path, data, el, pos + csize, n)
            c = reader.unpack_from(data, pos)[0]
            if c < 0:
                raise MeshFileError(
                    f"{path}: negative list length in element '{el.name}' (property "
                    f"'{props[li].name}' = {c}, byte {pos}); the file is corrupted"
                )
            counts_of[li][r] = c
            pos += csize + c * dtypes[li].itemsize
        if pos > n:
            raise _ply_binary_truncated(path, data, el, pos, n)
    arr = np.frombuffer(data, dtype=np.uint8)
    seg_of: dict[int, tuple[int, int]] = {}  # property -> (segment, byte offset inside it)
    s, inner = 0, 0
    for i, p in enumerate(props):
        seg_of[i] = (s, inner)
        if p.is_list:
            s, inner = s + 1, 0
        else:
            inner += dtypes[i].itemsize
    for i in want:
        s, inner = seg_of[i]
        if props[i].is_list:
            counts = counts_of[i]
            first_item = seg_start[s] + inner + readers[i][1]
            item_offsets = np.repeat(first_item, counts) + dtypes[i].itemsize * (
                np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
            )
            out.lists[i] = (counts, _take_values(arr, item_offsets, dtypes[i]))
        else:
            out.scalars[i] = _take_values(arr, seg_start[s] + inner, dtypes[i])
    out.where = seg_start[0]
    return out, pos


def _read_ply_ascii_element(
    t: _Tokens, first_rec: int, el: _PlyElement, want: set[int]
) -> tuple[_ElementData, int]:
    """Read ``el.count`` records (one per line) from record ``first_rec``; vectorized."""
    out = _ElementData()
    available = t.n_records - first_rec
    if available < el.count:
        raise t.fail(
            f"file ends before all '{el.name}' records",
            f"{max(available, 0)} of the {el.count} declared in the header",
            t.last_line,
            "the file is truncated or the header counts are wrong",
        )
    recs = np.arange(first_rec, first_rec + el.count)
    pos = t.rec_first[recs].copy()
    stop = pos + t.rec_ntok[recs]
    out.where = t.line[pos]
    fix = "each line holds one record with a value for every property in the header"
    for i, p in enumerate(el.properties):
        short = np.flatnonzero(pos >= stop)
        if short.size:
            raise t.fail(
                f"'{el.name}' record has too few values",
                f"property '{p.name}' missing",
                int(out.where[short[0]]),
                fix,
            )
        kind: _Kind = "float" if p.dtype[0] == "f" else "int"
        if not p.is_list:
            if i in want:
                out.scalars[i] = t.numbers_at(
                    pos, kind="float", what=f"'{el.name}' property '{p.name}'", fix=fix
                )
            pos = pos + 1
            continue
        counts = t.numbers_at(
            pos, kind="int", what=f"list length of '{el.name}' property '{p.name}'", fix=fix
        )
        bad = np.flatnonzero((counts < 0) | (pos + counts >= stop))
        if bad.size:
            j = int(bad[0])
            raise t.fail(
                f"'{el.name}' list length does not match the values on its line",
                f"length {int(counts[j])} with {int(stop[j] - pos[j]) - 1} values left",
                int(out.where[j]),
                fix,
            )
        if i in want:
            items = t.numbers_at(
                _ranges(pos + 1, counts),
                kind=kind,
                what=f"'{el.name}' property '{p.name}' value",
                fix=fix,
            )
            out.lists[i] = (counts, items)
        pos = pos + 1 + counts
    extra = np.flatnonzero(pos != stop)
    if extra.size:
        j = int(extra[0])
        raise t.fail(
            f"'{el.name}' record has more values than its properties",
            f"{int(stop[j] - pos[j])} extra",
            int(out.where[j]),
            fix,
        )
    return out, first_rec + el.count


def _parse_ply(path: str, data: bytes) -> _Polygons:
    fmt, elements, data_start, n_header_lines = _parse_ply_header(path, data)
    vertex = next((el for el in elements if el.name == "vertex"), None)
    if vertex is None:
        raise MeshFileError(
            f"{path}: PLY header declares no 'vertex' element (elements "
            f"{[el.name for el in elements]}, line {n_header_lines}); a mesh needs "
            "'element vertex <n>' with x, y, z properties"
        )
    xyz = [vertex.find(c, is_list=False) for c in "xyz"]
    if any(i is None for i in xyz):
        missing = [c for c, i in zip("xyz", xyz, strict=True) if i is None]
        raise MeshFileError(
            f"{path}: PLY vertex element has no {', '.join(missing)} property (line "
            f"{vertex.line}); vertices need scalar x, y and z properties"
        )
    face = next((el for el in elements if el.name == "face"), None)
    face_list = None
    if face is not None:
        face_list = face.find(*_FACE_LISTS, is_list=True)
        if face_list is None:
            raise MeshFileError(
                f"{path}: PLY face element has no vertex_indices list (line {face.line}); "
                "declare 'property list uchar int vertex_indices'"
            )
        if face.properties[face_list].dtype[0] == "f":
            raise MeshFileError(
                f"{path}: PLY vertex_indices has a floating-point item type (line {face.line}); "
                "face indices must be an integer type such as int"
            )

    read: dict[str, _ElementData] = {}
    endian = _PLY_FORMATS[fmt]
    if endian:
        pos = data_start
        for el in elements:
            want = set()
            if el is vertex:
                want = {i for i in xyz if i is not None}
            elif el is face and face_list is not None:
                want = {face_list}
            got, pos = _read_ply_binary_element(path, data, pos, el, endian, want)
            if want:
                read[el.name] = got
        trailing = data[pos:]
        if trailing.strip():
            raise MeshFileError(
                f"{path}: {len(trailing)} bytes after the last element of the binary PLY "
                f"(byte {pos}); the header counts are wrong or the file is corrupted"
            )
        where = "byte"
    else:
        t = _tokenize(
            path,
            data,
            "PLY",
            offset=data_start,
            first_line=n_header_lines + 1,
            comments=False,
            continuation=False,
        )
        rec = 0
        for el in elements:
            want = set()
            if el is vertex:
                want = {i for i in xyz if i is not None}
            elif el is face and face_list is not None:
                want = {face_list}
            got, rec = _read_ply_ascii_element(t, rec, el, want)
            if want:
                read[el.name] = got
        if rec < t.n_records:
            raise t.fail(
                "unexpected data after the last element",
                _show(t.token(t.rec_first[rec])),
                t.rec_line(rec),
                "fix the element counts in the header or remove the trailing lines",
            )
        where = "line"

    vdata = read["vertex"]
    vertices = np.stack(
        [np.asarray(vdata.scalars[i], dtype=np.float64) for i in xyz if i is not None], axis=1
    )
    if face is None or face_list is None:
        return _Polygons(vertices, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    fdata = read["face"]
    counts, items = fdata.lists[face_list]
    few = np.flatnonzero(counts < 3)
    if few.size:
        raise MeshFileError(
            f"{path}: PLY face has fewer than 3 vertices (face {int(few[0])} has "
            f"{int(counts[few[0]])}, {where} {int(fdata.where[few[0]])}); every face needs at "
            "least 3 vertex indices"
        )
    return _Polygons(vertices, items.astype(np.int64), counts.astype(np.int64))


_PARSERS: dict[str, Callable[[str, bytes], _Polygons]] = {
    ".obj": _parse_obj,
    ".off": _parse_off,
    ".ply": _parse_ply,
}


def _extension(path: Path, label: str, error: type[ValueError] = MeshFileError) -> str:
    ext = path.suffix.lower()
    if ext not in SUPPORTED_EXTENSIONS:
        raise error(
            f"{label}: unknown mesh file extension ({path.suffix!r}); use one of "
            f"{', '.join(SUPPORTED_EXTENSIONS)} (case-insensitive)"
        )
    return ext


def load_mesh(path: PathLike, *, name: str | None = None) -> Mesh:
    """Read a triangle mesh from an OBJ, OFF or PLY file.

    The format is chosen by the extension (case-insensitive). The arrays go through
    :meth:`Mesh.from_arrays`, so the result is validated like any other mesh. Vertex order is
    preserved and vertices are never merged.

    * OBJ: ``v x y z [w | r g b]`` (extra values ignored) and ``f`` lines with ``a``, ``a/t``,
      ``a//n`` or ``a/t/n`` corners, 1-based or negative (relative to the latest vertex);
      every other statement of the OBJ specification (``vt``, ``vn``, ``g``, ``o``, ``s``,
      ``usemtl``, ``mtllib``, ``l``, ...) and ``#`` comments are ignored; a ``\\`` at the end of
      a line continues it. An unknown statement is an error.
    * OFF: header ``OFF`` (or ``COFF``, ``NOFF``, ``CNOFF``, ``STOFF``...), counts on the header
      line or the next one, ``#`` comments and blank lines anywhere, face lines
      ``k i1 ... ik [colour]`` with the colour ignored. Data after the last face is an error.
    * PLY: ``ascii``, ``binary_little_endian`` or ``binary_big_endian``; vertex ``x, y, z`` of any
      numeric type; the ``face`` element's ``vertex_indices`` (or ``vertex_index``) list of any
      integer count and index types; every other property and element (e.g. ``edge``,
      ``tristrips``) is skipped. Ascii PLY holds one record per line.

    Parameters
    ----------
    path : str or os.PathLike
        File to read; its extension selects the format.
    name : str, optional
        Label of the mesh; defaults to the file name without its extension.

    Returns
    -------
    Mesh
        ``vertices`` (n, 3) float64 in file order, ``faces`` (m, 3) int64 0-based, with
        polygons fan-triangulated in file order.

    Raises
    ------
    FileNotFoundError
        If the file does not exist (checked after the extension; other :class:`OSError` such
        as :class:`PermissionError` propagate as well).
    MeshFileError
        If the extension is unknown, or the file is empty, binary garbage, truncated, has wrong
        header counts, unparsable numbers or non-integer face indices. The message names the file
        and the line (text) or byte offset (binary) of the problem.
    InvalidMeshError
        If the file parses but the mesh fails the :class:`Mesh` gate (out-of-range indices,
        degenerate or non-manifold faces, ...); a note names the file.

    Warns
    -----
    MeshQualityWarning
        Once per file when polygons with more than 3 corners were fan-triangulated, plus the
        warnings of :meth:`Mesh.from_arrays`.
    """
    p = Path(path)
    label = os.fspath(path)
    ext = _extension(p, label)
    data = p.read_bytes()
    if not data or data.isspace():
        raise MeshFileError(
            f"{label}: file is empty ({len(data)} bytes{', all whitespace' if data else ''}, "
            "byte 0); the file was not written completely or is not a mesh"
        )
    polygons = _PARSERS[ext](label, data)
    faces = _fan_triangulate(polygons.corners, polygons.counts)
    split = int(np.count_nonzero(polygons.counts > 3))
    if split:
        warnings.warn(
            f"{label}: {split} polygons with more than 3 corners were fan-triangulated "
            f"({split} of {polygons.counts.size} faces, up to {int(polygons.counts.max())} "
            f"corners, {faces.shape[0]} triangles); triangulate them beforehand if fans give "
            "badly shaped triangles",
            MeshQualityWarning,
            stacklevel=2,
        )
    try:
        return Mesh.from_arrays(polygons.vertices, faces, name=p.stem if name is None else name)
    except InvalidMeshError as exc:
        exc.add_note(f"while loading {label}")
        raise


# --- writing -------------------------------------------------------------------------------------
def _colors_uint8(vertex_colors: object, n: int) -> np.ndarray:
    """Validate vertex colours; return (n, 3) or (n, 4) uint8."""
    c = np.asarray(vertex_colors)
    if c.ndim != 2 or c.shape[0] != n or c.shape[1] not in (3, 4):
        raise ValueError(
            f"vertex_colors: expected shape ({n}, 3) or ({n}, 4) for {n} vertices (got "
            f"{c.shape}); pass one RGB or RGBA row per vertex"
        )
    if c.dtype == np.uint8:
        return np.ascontiguousarray(c)
    if np.issubdtype(c.dtype, np.floating):
        if not np.isfinite(c).all():
            raise ValueError(
                "vertex_colors: float colours contain NaN or infinity; pass values in [0, 1]"
            )
        lo, hi = float(c.min()), float(c.max())
        if lo < 0.0 or hi > 1.0:
            raise ValueError(
                f"vertex_colors: float colours must lie in [0, 1] (observed range [{lo:g}, "
                f"{hi:g}]); divide 0-255 values by 255 or pass a uint8 array"
            )
        return np.rint(c * 255.0).astype(np.uint8)
    raise ValueError(
        f"vertex_colors: expected uint8 or float values (got dtype {c.dtype}); pass uint8 in "
        "[0, 255] or float in [0, 1] (e.g. colors.astype(np.uint8) after checking the range)"
    )


def _interleave(vertices: np.ndarray, colors: np.ndarray) -> tuple[float, ...]:
    """Row-major ``x y z c0 c1 ...`` values as Python floats, for one ``%`` format call."""
    return tuple(np.concatenate([vertices, colors.astype(np.float64)], axis=1).ravel().tolist())


def _obj_bytes(mesh: Mesh, colors: np.ndarray | None) -> bytes:
    n, m = mesh.n_vertices, mesh.n_faces
    head = f"# written by spectralpose\n# {n} vertices, {m} triangles\n"
    if colors is None:
        vertex_text = ("v %r %r %r\n" * n) % tuple(mesh.vertices.ravel().tolist())
    else:
        rgb = (colors[:, :3] / 255.0).round(6)
        rows = np.concatenate([mesh.vertices, rgb], axis=1)
        vertex_text = ("v %r %r %r %r %r %r\n" * n) % tuple(rows.ravel().tolist())
    face_text = ("f %d %d %d\n" * m) % tuple((mesh.faces + 1).ravel().tolist())
    return (head + vertex_text + face_text).encode("ascii")


def _off_bytes(mesh: Mesh, colors: np.ndarray | None) -> bytes:
    n, m = mesh.n_vertices, mesh.n_faces
    coords = mesh.vertices.ravel().tolist()
    if colors is None:
        head = f"OFF\n{n} {m} 0\n"
        vertex_text = ("%r %r %r\n" * n) % tuple(coords)
    else:
        head = f"COFF\n{n} {m} 0\n"
        rgba = colors if colors.shape[1] == 4 else np.column_stack([colors, np.full(n, 255)])
        vertex_text = ("%r %r %r %d %d %d %d\n" * n) % _interleave(mesh.vertices, rgba)
    face_text = ("3 %d %d %d\n" * m) % tuple(mesh.faces.ravel().tolist())
    return (head + vertex_text + face_text).encode("ascii")


def _ply_bytes(mesh: Mesh, colors: np.ndarray | None, *, binary: bool) -> bytes:
    n, m = mesh.n_vertices, mesh.n_faces
    index_type = "int" if n <= np.iinfo(np.int32).max else "uint"
    channels = ("red", "green", "blue", "alpha")[: 0 if colors is None else colors.shape[1]]
    header = "\n".join(
        [
            "ply",
            f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
            "comment written by spectralpose",
            f"element vertex {n}",
            "property double x",
            "property double y",
            "property double z",
            *(f"property uchar {c}" for c in channels),
            f"element face {m}",
            f"property list uchar {index_type} vertex_indices",
            "end_header",
            "",
        ]
    ).encode("ascii")
    if binary:
        vdt = np.dtype([("xyz", "<f8", (3,)), *((c, "u1") for c in channels)])
        vrec = np.empty(n, dtype=vdt)
        vrec["xyz"] = mesh.vertices
        if colors is not None:
            for k, c in enumerate(channels):
                vrec[c] = colors[:, k]
        fdt = np.dtype([("n", "u1"), ("i", "<i4" if index_type == "int" else "<u4", (3,))])
        frec = np.empty(m, dtype=fdt)
        frec["n"] = 3
        frec["i"] = mesh.faces
        return header + vrec.tobytes() + frec.tobytes()
    if colors is None:
        vertex_text = ("%r %r %r\n" * n) % tuple(mesh.vertices.ravel().tolist())
    else:
        k = colors.shape[1]
        vertex_text = (("%r %r %r" + " %d" * k + "\n") * n) % _interleave(mesh.vertices, colors)
    face_text = ("3 %d %d %d\n" * m) % tuple(mesh.faces.ravel().tolist())
    return header + (vertex_text + face_text).encode("ascii")


def save_polyline(path: PathLike, points: np.ndarray, edges: np.ndarray, *, comment: str) -> Path:
    """Write points as OBJ ``v`` lines and edges as ``l`` polyline elements, atomically.

    Parameters
    ----------
    points : (j, 3) float array_like
    edges : (e, 2) int array_like, 0-based indices into ``points``
    comment : str
        First line (``# comment``).
    """
    path = Path(path)
    lines = [f"# {comment}"]
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in np.asarray(points, dtype=float)]
    lines += [f"l {a + 1} {b + 1}" for a, b in np.asarray(edges, dtype=np.int64)]
    write_bytes_atomic(path, ("\n".join(lines) + "\n").encode("ascii"))
    return path


def save_mesh(
    path: PathLike,
    mesh: Mesh,
    *,
    vertex_colors: np.ndarray | None = None,
    binary: bool = True,
) -> None:
    """Write a mesh to an OBJ, OFF or PLY file, chosen by the extension (case-insensitive).

    The file is written atomically: to a temporary file in the same folder, then moved over
    ``path`` with :func:`os.replace`, so a reader never sees a half-written file. Text formats
    store coordinates in shortest round-trip form (``repr``), PLY stores them as ``double``: in
    every format :func:`load_mesh` gives back exactly the same vertices and faces.

    Parameters
    ----------
    path : str or os.PathLike
        Target file; ``.obj``, ``.off`` or ``.ply``.
    mesh : Mesh
    vertex_colors : (n, 3) or (n, 4) uint8 or float ndarray, optional
        Per-vertex RGB(A) colour, uint8 in [0, 255] or float in [0, 1] (converted with
        ``rint(255 c)``). PLY: ``uchar red green blue [alpha]`` vertex properties (read by
        MeshLab and Blender); OFF: a ``COFF`` file with integer ``r g b a`` (alpha 255 when not
        given); OBJ: ``v x y z r g b`` with floats in [0, 1] (alpha dropped).
    binary : bool, default True
        PLY only: binary little-endian (True) or ascii (False). OBJ and OFF are always text.

    Raises
    ------
    TypeError
        If ``mesh`` is not a :class:`Mesh`.
    ValueError
        If the extension is unknown or ``vertex_colors`` has the wrong shape, dtype or range.
    OSError
        If the folder does not exist or is not writable.
    """
    if not isinstance(mesh, Mesh):
        raise TypeError(
            f"mesh: expected a Mesh (got {type(mesh).__name__}); build one with "
            "Mesh.from_arrays(vertices, faces)"
        )
    p = Path(path)
    ext = _extension(p, os.fspath(path), ValueError)
    colors = None if vertex_colors is None else _colors_uint8(vertex_colors, mesh.n_vertices)
    if ext == ".obj":
        payload = _obj_bytes(mesh, colors)
    elif ext == ".off":
        payload = _off_bytes(mesh, colors)
    else:
        payload = _ply_bytes(mesh, colors, binary=binary)
    write_bytes_atomic(p, payload)
