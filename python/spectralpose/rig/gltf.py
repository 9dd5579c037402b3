"""glTF 2.0 binary (.glb) export of a rig: the rest mesh skinned to the joints (JOINTS_n /
WEIGHTS_n, inverse bind matrices) and an optional animation (per-joint rotation channels, the
root's translation). Written with numpy, struct and json only; :func:`read_glb` reads such a
file back (for tests and checks).

Layout: node 0 is the skinned mesh (no transform, as the spec asks of skinned meshes), nodes
``1 .. J`` the joints in rig order, each with its rest ``translation`` relative to its parent
(the root's: its rest position) and no rest rotation, so that joint ``j``'s inverse bind matrix
is the translation by ``-joint_positions[j]``.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from .._files import write_bytes_atomic
from ..errors import RigError
from .animation import Animation
from .model import Rig

__all__ = ["read_glb", "save_gltf"]

_FLOAT, _USHORT, _UINT = 5126, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_TYPES = {1: "SCALAR", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
_DTYPES = {_FLOAT: np.float32, _USHORT: np.uint16, _UINT: np.uint32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


class _Builder:
    def __init__(self) -> None:
        self.blob = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(
        self, array: np.ndarray, ctype: int, target: int | None = None, minmax: bool = False
    ) -> int:
        a = np.ascontiguousarray(array, dtype=_DTYPES[ctype])
        width = 1 if a.ndim == 1 else a.shape[1]
        while len(self.blob) % 4:
            self.blob.append(0)
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": a.nbytes}
        if target is not None:
            view["target"] = target
        self.blob.extend(a.tobytes())
        self.views.append(view)
        acc = {
            "bufferView": len(self.views) - 1,
            "componentType": ctype,
            "count": int(a.shape[0]),
            "type": _TYPES[width],
        }
        if minmax:
            flat = a.reshape(a.shape[0], -1)
            acc["min"] = [float(v) if ctype == _FLOAT else int(v) for v in flat.min(axis=0)]
            acc["max"] = [float(v) if ctype == _FLOAT else int(v) for v in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _influence_sets(rig: Rig) -> tuple[np.ndarray, np.ndarray]:
    """(n, 4s) joint indices and float32 weights, rows renormalized in float32."""
    w = rig.weights.tocsr()
    counts = np.diff(w.indptr)
    width = max(4, int(np.ceil(counts.max() / 4)) * 4) if counts.size else 4
    n = rig.n_vertices
    joints = np.zeros((n, width), dtype=np.uint16)
    weights = np.zeros((n, width), dtype=np.float64)
    rows = np.repeat(np.arange(n), counts)
    slot = np.arange(w.nnz) - np.repeat(w.indptr[:-1], counts)
    joints[rows, slot] = w.indices
    weights[rows, slot] = w.data
    w32 = weights.astype(np.float32)
    w32 /= w32.sum(axis=1, keepdims=True, dtype=np.float32)
    return joints, w32


def gltf_document(rig: Rig, *, animation: Animation | None = None) -> tuple[dict, bytes]:
    """The glTF JSON document and its binary buffer (see the module docstring)."""
    if not isinstance(rig, Rig):
        raise RigError(f"rig: expected a Rig (got {type(rig).__name__})")
    if rig.n_joints > 65535:
        raise RigError(f"rig: {rig.n_joints} joints do not fit glTF's unsigned-short JOINTS_n")
    if animation is not None:
        if not isinstance(animation, Animation):
            raise RigError(f"animation: expected an Animation (got {type(animation).__name__})")
        if animation.joint_names != rig.joint_names:
            raise RigError(
                "animation: made for another rig (its joints differ); interpolate on this rig"
            )
        if not (
            np.all(np.isfinite(animation.rotations)) and np.all(np.isfinite(animation.translations))
        ):
            raise RigError("animation: NaN or inf rotations/translations; nothing was written")
    b = _Builder()
    pos = b.add(rig.rest_vertices, _FLOAT, _ARRAY_BUFFER, minmax=True)
    idx = b.add(rig.faces.reshape(-1), _UINT, _ELEMENT_ARRAY_BUFFER)
    joints, weights = _influence_sets(rig)
    attributes = {"POSITION": pos}
    for s in range(joints.shape[1] // 4):
        attributes[f"JOINTS_{s}"] = b.add(joints[:, 4 * s : 4 * s + 4], _USHORT, _ARRAY_BUFFER)
        attributes[f"WEIGHTS_{s}"] = b.add(weights[:, 4 * s : 4 * s + 4], _FLOAT, _ARRAY_BUFFER)
    c = rig.joint_positions
    ibm = np.tile(np.eye(4), (rig.n_joints, 1, 1))
    ibm[:, :3, 3] = -c
    ibm_acc = b.add(np.transpose(ibm, (0, 2, 1)).reshape(rig.n_joints, 16), _FLOAT)  # column-major
    nodes: list[dict] = [{"name": "mesh", "mesh": 0, "skin": 0}]
    for j, name in enumerate(rig.joint_names):
        k = rig.parents[j]
        t = c[j] - (c[k] if k >= 0 else 0.0)
        nodes.append({"name": name, "translation": [float(v) for v in t]})
    for j in range(rig.n_joints):
        kids = [int(i) + 1 for i in np.flatnonzero(rig.parents == j)]
        if kids:
            nodes[j + 1]["children"] = kids
    roots = [int(j) + 1 for j in np.flatnonzero(rig.parents < 0)]
    doc: dict = {
        "asset": {"version": "2.0", "generator": "spectralpose"},
        "scene": 0,
        "scenes": [{"nodes": [0, *roots]}],
        "nodes": nodes,
        "meshes": [
            {"name": "skin", "primitives": [{"attributes": attributes, "indices": idx, "mode": 4}]}
        ],
        "skins": [
            {
                "joints": list(range(1, rig.n_joints + 1)),
                "inverseBindMatrices": ibm_acc,
                "skeleton": roots[0],
            }
        ],
    }
    if animation is not None:
        times = b.add(animation.times - animation.times[0], _FLOAT, minmax=True)
        samplers, channels = [], []
        xyzw = animation.rotations[:, :, [1, 2, 3, 0]]
        for j in range(rig.n_joints):
            out = b.add(xyzw[:, j], _FLOAT)
            samplers.append({"input": times, "output": out, "interpolation": "LINEAR"})
            channels.append(
                {"sampler": len(samplers) - 1, "target": {"node": j + 1, "path": "rotation"}}
            )
        for r in np.flatnonzero(rig.parents < 0).tolist():
            out = b.add(c[r] + animation.translations, _FLOAT)
            samplers.append({"input": times, "output": out, "interpolation": "LINEAR"})
            channels.append(
                {
                    "sampler": len(samplers) - 1,
                    "target": {"node": r + 1, "path": "translation"},
                }
            )
        doc["animations"] = [{"name": "poses", "samplers": samplers, "channels": channels}]
    while len(b.blob) % 4:
        b.blob.append(0)
    doc["buffers"] = [{"byteLength": len(b.blob)}]
    doc["bufferViews"] = b.views
    doc["accessors"] = b.accessors
    return doc, bytes(b.blob)


def save_gltf(path: str | Path, rig: Rig, *, animation: Animation | None = None) -> Path:
    """Write ``rig`` (and ``animation``) as a binary glTF 2.0 file (.glb), atomically.

    Parameters
    ----------
    path : str or Path
        Output file (``.glb``).
    rig : Rig
    animation : Animation, optional
        From :func:`~spectralpose.rig.interpolate`; written as one glTF animation with a
        rotation channel per joint and a translation channel on the root.

    Returns
    -------
    Path

    Raises
    ------
    RigError
        An animation of another rig or with non-finite values (nothing is written).
    """
    doc, blob = gltf_document(rig, animation=animation)
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    total = 12 + 8 + len(text) + 8 + len(blob)
    data = b"".join(
        [
            struct.pack("<4sII", b"glTF", 2, total),
            struct.pack("<I4s", len(text), b"JSON"),
            text,
            struct.pack("<I4s", len(blob), b"BIN\x00"),
            blob,
        ]
    )
    return write_bytes_atomic(path, data)


def read_glb(path: str | Path) -> tuple[dict, list[np.ndarray]]:
    """A .glb file's JSON document and every accessor decoded as an array (float64 or
    int64, shape (count, width)); sparse accessors and external buffers are not supported."""
    raw = Path(path).read_bytes()
    magic, version, total = struct.unpack_from("<4sII", raw, 0)
    if magic != b"glTF" or version != 2 or total != len(raw):
        raise RigError(
            f"path: {path} is not a glTF 2.0 binary file (magic {magic!r}, version {version})"
        )
    n_json, kind = struct.unpack_from("<I4s", raw, 12)
    if kind != b"JSON":
        raise RigError(f"path: first chunk of {path} is {kind!r}, not JSON")
    doc = json.loads(raw[20 : 20 + n_json])
    off = 20 + n_json
    n_bin, kind = struct.unpack_from("<I4s", raw, off)
    blob = raw[off + 8 : off + 8 + n_bin]
    arrays = []
    for acc in doc["accessors"]:
        view = doc["bufferViews"][acc["bufferView"]]
        width = _WIDTH[acc["type"]]
        dt = np.dtype(_DTYPES[acc["componentType"]]).newbyteorder("<")
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        a = np.frombuffer(blob, dtype=dt, count=acc["count"] * width, offset=start)
        a = a.reshape(acc["count"], width)
        arrays.append(a.astype(np.float64 if acc["componentType"] == _FLOAT else np.int64))
    return doc, arrays
