"""Which way is up: the vertical axis a mesh is drawn with when the user does not say.

Mesh files carry no gravity. :func:`detect_up` applies one set of rules, in this order, and says
which one decided (:class:`UpDecision`):

1. ``"format convention"``: a Wavefront OBJ file is +y up. OBJ has no up field, but +y is the
   convention of the programs that write it (Wavefront, Maya, 3ds Max's and Blender's default
   OBJ export), and the OBJ files of the development data (Sumner–Popović, CraGL) follow it.
   OFF and PLY have no such convention (TOSCA's OFF files are +z up, SHREC 2007's mix +y and
   +z), so they go on to the next rules.
2. ``"four legs"``: a standing quadruped is longer than it is tall and stands on four legs, so
   the lowest fifth of its extent along its *second-longest* axis splits into at least
   :data:`LEGS` separate surface pieces, each at least :data:`LEG_AREA` of the surface. The
   direction in which that happens (on one side only) is up. Detected on one pose of a model,
   it holds for the model's poses that show no evidence of their own when every pose that shows
   it agrees (a lying or rearing pose of the same animal is drawn the same way up).
3. ``"longest axis"``: the axis along which the bounding box is longest, positive side up: a
   standing biped, a sitting toy, a raised hand.

The rules only choose among the coordinate axes (``±x``, ``±y``, ``±z``): pictures are turned
by a permutation of the axes (and a half turn for a negative up), never by an arbitrary
rotation. Shapes without a natural up (an octopus, a pair of pliers) get the longest axis.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from ..mesh import Mesh

__all__ = ["LEGS", "LEG_AREA", "LOW_FRACTION", "RULES", "UpDecision", "detect_up", "detect_ups"]

#: The rules of :func:`detect_up`, in the order they are tried.
RULES = ("format convention", "four legs", "longest axis")
#: Suffixes whose format has an up convention (rule 1), and that direction.
FORMAT_UP: dict[str, str] = {".obj": "+y"}
#: Rule 2: the slab examined is this fraction of the extent along the axis, at either end.
LOW_FRACTION = 0.2
#: Rule 2: at least this many separate pieces in the slab (a quadruped's legs).
LEGS = 4
#: Rule 2: a piece counts when it holds at least this fraction of the surface area.
LEG_AREA = 0.01

Rule = Literal["given", "format convention", "four legs", "longest axis"]


@dataclass(frozen=True)
class UpDecision:
    """The vertical direction chosen for a mesh, and why.

    Attributes
    ----------
    axis : {"x", "y", "z"}
    sign : {1, -1}
        ``-1``: the negative side of ``axis`` is up.
    rule : str
        The rule that decided: ``"given"`` (the user's ``--up``), or one of :data:`RULES`.
    detail : str
        One sentence on the evidence (e.g. ``"4 pieces in the lowest fifth along +z"``).
    """

    axis: Literal["x", "y", "z"]
    sign: int
    rule: Rule
    detail: str

    @property
    def up(self) -> str:
        """``"+y"``, ``"-z"``, ... (what :func:`spectralpose.render.render_scalar` accepts)."""
        return ("+" if self.sign > 0 else "-") + self.axis

    def to_json(self) -> dict[str, object]:
        return {"up": self.up, "rule": self.rule, "detail": self.detail}


def _check_mesh(mesh: object, name: str = "mesh") -> Mesh:
    if not isinstance(mesh, Mesh):
        raise TypeError(
            f"{name}: expected a Mesh (got {type(mesh).__name__}); load one with "
            "spectralpose.io.load_mesh or build one with Mesh.from_arrays"
        )
    return mesh


def _face_areas(mesh: Mesh) -> np.ndarray:
    v, f = mesh.vertices, mesh.faces
    return 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)


def _pieces(mesh: Mesh, area: np.ndarray, inside: np.ndarray) -> int:
    """Separate surface pieces made of the faces whose three vertices are ``inside``, counting
    those of at least :data:`LEG_AREA` of the area."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    keep = inside[mesh.faces].all(axis=1)
    f = mesh.faces[keep]
    if f.shape[0] == 0:
        return 0
    n = mesh.n_vertices
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]]])
    graph = coo_matrix((np.ones(e.shape[0]), (e[:, 0], e[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    piece_area = np.bincount(label[f[:, 0]], weights=area[keep], minlength=n)
    return int(np.count_nonzero(piece_area >= LEG_AREA * area.sum()))


def _legs(mesh: Mesh) -> UpDecision | None:
    """Rule 2 on one mesh, or None when it does not apply."""
    v = mesh.vertices
    extent = np.ptp(v, axis=0)
    axis = int(np.argsort(extent, kind="stable")[1])  # the second-longest axis
    if extent[axis] <= 0:
        return None
    t = (v[:, axis] - v[:, axis].min()) / extent[axis]
    area = _face_areas(mesh)
    low = _pieces(mesh, area, t <= LOW_FRACTION)  # pieces at the - end: feet if +axis is up
    high = _pieces(mesh, area, t >= 1.0 - LOW_FRACTION)
    if (low >= LEGS) == (high >= LEGS):
        return None
    sign, n = (1, low) if low >= LEGS else (-1, high)
    name = "xyz"[axis]
    return UpDecision(
        name,  # type: ignore[arg-type]
        sign,
        "four legs",
        f"{n} separate pieces in the lowest fifth along {'+' if sign > 0 else '-'}{name} "
        "(the second-longest axis)",
    )


def _longest(mesh: Mesh) -> UpDecision:
    extent = np.ptp(mesh.vertices, axis=0)
    axis = int(np.argmax(extent))
    name = "xyz"[axis]
    return UpDecision(
        name,  # type: ignore[arg-type]
        1,
        "longest axis",
        f"the bounding box is longest along {name} "
        f"({', '.join(f'{a} {e:.3g}' for a, e in zip('xyz', extent, strict=True))})",
    )


def _format(path: str | Path | None) -> UpDecision | None:
    if path is None:
        return None
    suffix = Path(path).suffix.lower()
    up = FORMAT_UP.get(suffix)
    if up is None:
        return None
    return UpDecision(
        up[1],  # type: ignore[arg-type]
        1 if up[0] == "+" else -1,
        "format convention",
        f"{suffix[1:].upper()} files are {up} up by convention",
    )


def detect_up(mesh: Mesh, *, path: str | Path | None = None) -> UpDecision:
    """The vertical direction of one mesh, by the module's rules (format, four legs, longest).

    Parameters
    ----------
    mesh : Mesh
    path : str or Path, optional
        The file the mesh came from; only its suffix is used (rule 1).

    Returns
    -------
    UpDecision

    Raises
    ------
    TypeError
        If ``mesh`` is not a :class:`~spectralpose.mesh.Mesh`.
    """
    mesh = _check_mesh(mesh)
    return _format(path) or _legs(mesh) or _longest(mesh)


def detect_ups(
    meshes: Sequence[Mesh], *, paths: Sequence[str | Path | None] | None = None
) -> list[UpDecision]:
    """:func:`detect_up` for the poses of one model, sharing the four-legs evidence.

    A pose decided by the longest axis takes the direction that rule 2 found on other poses,
    when every pose on which rule 2 applies agrees (its ``detail`` then says which poses).

    Raises
    ------
    TypeError
        If an entry of ``meshes`` is not a Mesh.
    ValueError
        If ``paths`` is given with a length other than ``len(meshes)``.
    """
    meshes = [_check_mesh(m, f"meshes[{i}]") for i, m in enumerate(meshes)]
    if paths is None:
        paths = [None] * len(meshes)
    if len(paths) != len(meshes):
        raise ValueError(
            f"paths: one path per mesh expected (got {len(paths)} for {len(meshes)} meshes); "
            "pass None or a list as long as meshes"
        )
    decisions = [detect_up(m, path=p) for m, p in zip(meshes, paths, strict=True)]
    legs = {d.up for d in decisions if d.rule == "four legs"}
    if len(legs) == 1:
        up = legs.pop()
        shown = [i for i, d in enumerate(decisions) if d.rule == "four legs"]
        decisions = [
            UpDecision(
                up[1],  # type: ignore[arg-type]
                1 if up[0] == "+" else -1,
                "four legs",
                f"as the model's pose{'s' if len(shown) > 1 else ''} "
                f"{', '.join(str(i) for i in shown)} (four legs along {up})",
            )
            if d.rule == "longest axis"
            else d
            for d in decisions
        ]
    return decisions
