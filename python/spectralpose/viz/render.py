"""Headless pictures of per-vertex results: scalar fields and rigid parts (paper Figs. 4 and 8).

Every picture is drawn by this module's own small renderer, not by ``mpl_toolkits.mplot3d``:
vertices are projected orthographically for each view, faces are sorted by depth and painted
far to near (painter's algorithm, vectorized), each face is shaded Lambertian from its normal
with a light fixed to the camera, and the result is a 2-D :class:`~matplotlib.collections.
PolyCollection` drawn by Agg. This keeps 30k faces under a second per view and never touches
matplotlib's global backend: figures are :class:`matplotlib.figure.Figure` objects with their own
:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg` (pyplot is never imported).

Conventions:

* colours: cold = low (rigid), warm = high (articulated) with the default ``"coolwarm"``;
  ``equalize=True`` is the paper's histogram equalization, rank based: a vertex's colour
  position is the empirical CDF of its value, ``(rank - 1) / (n - 1)`` with ties averaged, so the
  colours are spread evenly over the vertices whatever the distribution of the values; the colour
  bar is then labelled with the quantiles of the original values;
* a face's colour is the mean of its three vertices' colour positions (scalars) or the label
  most of its vertices carry (parts; the first vertex's when all three differ);
* views are named (:data:`VIEWS`): elevation and azimuth in degrees, matplotlib's convention, in
  a frame where ``up`` is vertical and, with ``align=True``, the mesh is turned about the
  vertical so that its broadest horizontal extent faces the ``"front"`` camera (the smallest
  such turn, so an already aligned mesh stays as it is);
* the PNG's size is exact and documented: every panel is ``size`` pixels tall and
  ``size * aspect`` wide (the aspect of the projected mesh, clipped to [0.4, 2.5]), a strip of
  :data:`SIDE_PX` pixels on the right holds the colour bar or the legend, a strip of
  :data:`TITLE_PX` on top holds the title (only when there is one).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Literal, cast

import numpy as np
from scipy.spatial import cKDTree

from ..mesh.gate import Mesh
from ..mesh.io import save_mesh

if TYPE_CHECKING:
    from matplotlib.colors import Colormap
    from matplotlib.figure import Figure

    from ..pose.analysis import PoseAnalysis

__all__ = [
    "VIEWS",
    "part_colors",
    "render_analysis",
    "render_parts",
    "render_scalar",
    "save_colored_ply",
    "vertex_colors",
]

log = logging.getLogger(__name__)

ViewName = Literal["front", "side", "top", "back"]
UpAxis = Literal["x", "y", "z"]

#: Named views: (elevation, azimuth) in degrees, matplotlib's convention (azimuth about the
#: vertical from +x, elevation above the horizontal plane). "front" looks along +y (x to the
#: right), "side" along -x (y to the right), "back" along -y, "top" straight down (x right, y up).
VIEWS: dict[str, tuple[float, float]] = {
    "front": (10.0, -90.0),
    "side": (10.0, 0.0),
    "back": (10.0, 90.0),
    "top": (90.0, -90.0),
}

#: Resolution of the PNGs (pixels per inch): sizes are given in pixels.
DPI = 100
#: Width in pixels of the strip on the right that holds the colour bar or the legend.
SIDE_PX = 150
#: Height in pixels of the strip on top that holds the title (absent without a title).
TITLE_PX = 40
#: Panel aspect (width / height) is the projected mesh's, clipped to this range.
ASPECT_RANGE = (0.4, 2.5)
#: Empty border around the projected mesh, as a fraction of its larger projected extent.
MARGIN = 0.03
#: The mesh is turned to face the front camera only when its broadest horizontal extent is at
#: least this much broader (ratio of standard deviations) than the perpendicular one: below,
#: the principal direction is unstable (a sphere, a cube) and the mesh is left as it is.
ALIGN_RATIO = 1.15
#: Lambertian shading: ambient + diffuse * |n . l|, two-sided (open meshes show their inside).
AMBIENT, DIFFUSE = 0.35, 0.65
#: Light direction in camera coordinates (right, up, towards the viewer): from the upper left.
LIGHT = np.array([-0.35, 0.45, 1.0]) / np.linalg.norm([-0.35, 0.45, 1.0])
#: Agg antialiasing of the faces (smooth silhouettes; the face-coloured edges hide the seams).
ANTIALIASED = True
#: Colour of the articulated band (label -1) and of the figure background.
ARTICULATED_RGB = (0.62, 0.62, 0.62)
BACKGROUND = "white"
#: Quantiles at which the colour bar of an equalized picture is labelled with the values.
QUANTILES = (0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0)
#: Quantile labels this small relative to the largest one are round-off and written as 0.
ZERO_RTOL = 1e-12
#: Legend entries shown at most by :func:`render_parts` (the rest are summarized in one line).
MAX_LEGEND = 14


# --- validation ----------------------------------------------------------------------------------
def _check_mesh(mesh: object) -> Mesh:
    if not isinstance(mesh, Mesh):
        raise TypeError(
            f"mesh: expected a Mesh (got {type(mesh).__name__}); build one with "
            "Mesh.from_arrays(vertices, faces)"
        )
    return mesh


def _check_values(values: object, n: int | None, name: str = "values") -> np.ndarray:
    v = np.asarray(values)
    if v.ndim != 1 or (n is not None and v.shape[0] != n):
        want = f"({n},)" if n is not None else "(n,)"
        raise ValueError(
            f"{name}: expected shape {want}{f' for {n} vertices' if n is not None else ''} "
            f"(got {v.shape}); pass one value per vertex"
        )
    if v.size == 0:
        raise ValueError(f"{name}: no values (got shape {v.shape}); pass one value per vertex")
    if not (np.issubdtype(v.dtype, np.number) or v.dtype == np.bool_):
        raise ValueError(
            f"{name}: expected numbers (got dtype {v.dtype}); pass a float or integer array"
        )
    v = v.astype(np.float64)
    bad = ~np.isfinite(v)
    if bad.any():
        raise ValueError(
            f"{name}: {int(bad.sum())} of {v.size} values are NaN or infinite (first at vertex "
            f"{int(np.flatnonzero(bad)[0])}); replace them (e.g. np.nan_to_num) or drop them "
            "before drawing"
        )
    return v


def _check_parts(parts: object, n: int | None) -> np.ndarray:
    p = np.asarray(parts)
    if p.ndim != 1 or (n is not None and p.shape[0] != n):
        want = f"({n},)" if n is not None else "(n,)"
        raise ValueError(
            f"parts: expected shape {want}{f' for {n} vertices' if n is not None else ''} "
            f"(got {p.shape}); pass one part label per vertex"
        )
    if not np.issubdtype(p.dtype, np.integer):
        raise ValueError(
            f"parts: expected integer labels (got dtype {p.dtype}); pass 0..P-1 for the parts "
            "and -1 for the articulated bands (e.g. PoseAnalysis.parts)"
        )
    p = p.astype(np.int64)
    if p.size and int(p.min()) < -1:
        raise ValueError(
            f"parts: labels below -1 (minimum {int(p.min())}); use 0..P-1 for parts and -1 "
            "for articulated vertices"
        )
    return p


def _check_views(views: object) -> list[tuple[str, float, float]]:
    names = [views] if isinstance(views, str) else list(views)  # type: ignore[call-overload]
    if not names:
        raise ValueError(
            f"views: no view given (got {views!r}); pass names among {', '.join(VIEWS)}"
        )
    out = []
    for name in names:
        if not isinstance(name, str) or name not in VIEWS:
            raise ValueError(
                f"views: unknown view {name!r} (known: {', '.join(VIEWS)}); pass a tuple of "
                "these names, e.g. ('front', 'side')"
            )
        out.append((name, *VIEWS[name]))
    return out


def _check_up(up: object) -> int:
    if up not in ("x", "y", "z"):
        raise ValueError(f"up: unknown axis {up!r}; pass 'x', 'y' or 'z' (the vertical axis)")
    return "xyz".index(str(up))


def _check_size(size: object) -> int:
    if isinstance(size, bool) or not isinstance(size, int | np.integer) or int(size) < 32:
        raise ValueError(
            f"size: panel height must be an integer of at least 32 pixels (got {size!r}); "
            "pass e.g. 400"
        )
    return int(size)


def _colormap(colormap: str | Colormap) -> Colormap:
    import matplotlib
    from matplotlib.colors import Colormap

    if isinstance(colormap, Colormap):
        return colormap
    try:
        return matplotlib.colormaps[str(colormap)]
    except (KeyError, ValueError):
        raise ValueError(
            f"colormap: unknown name {colormap!r}; pass a matplotlib colormap name such as "
            "'coolwarm', 'viridis' or 'RdBu_r', or a Colormap"
        ) from None


def _check_limits(vmin: float | None, vmax: float | None) -> None:
    for name, v in (("vmin", vmin), ("vmax", vmax)):
        if v is not None and not np.isfinite(v):
            raise ValueError(f"{name}: must be a finite number (got {v!r}); pass a float or None")
    if vmin is not None and vmax is not None and not vmin < vmax:
        raise ValueError(
            f"vmin/vmax: vmin must be below vmax (got {vmin!r} >= {vmax!r}); swap or widen them"
        )


# --- colours -------------------------------------------------------------------------------------
def _positions(
    values: np.ndarray, *, equalize: bool, vmin: float | None, vmax: float | None
) -> tuple[np.ndarray, float, float]:
    """Colour positions in [0, 1] per vertex, and the value range they span."""
    from scipy.stats import rankdata

    lo = float(values.min()) if vmin is None else float(vmin)
    hi = float(values.max()) if vmax is None else float(vmax)
    v = np.clip(values, lo, hi)
    if v.size == 1 or hi <= lo:
        return np.full(v.size, 0.5), lo, hi
    if equalize:
        t = (rankdata(v, method="average") - 1.0) / (v.size - 1)
    else:
        t = (v - lo) / (hi - lo)
    return t, lo, hi


def _to_uint8(rgb: np.ndarray) -> np.ndarray:
    return np.rint(np.clip(rgb[:, :3], 0.0, 1.0) * 255.0).astype(np.uint8)


def vertex_colors(
    values: np.ndarray,
    *,
    colormap: str | Colormap = "coolwarm",
    equalize: bool = True,
    vmin: float | None = None,
    vmax: float | None = None,
) -> np.ndarray:
    """Per-vertex RGB colours of a scalar field, as drawn by :func:`render_scalar`.

    Parameters
    ----------
    values : (n,) float ndarray
        Finite values.
    colormap : str or Colormap, default "coolwarm"
        Low values get the colormap's start (cold), high values its end (warm).
    equalize : bool, default True
        Histogram equalization: the colour position is the empirical CDF of the value,
        ``(rank - 1) / (n - 1)`` with tied values sharing their mean rank. Otherwise the
        position is linear in the value between ``vmin`` and ``vmax``.
    vmin, vmax : float, optional
        Values are clipped to ``[vmin, vmax]`` (default: their range) before either mapping.

    Returns
    -------
    (n, 3) uint8 ndarray
        The colours, non-decreasing in the value along the colormap.

    Raises
    ------
    ValueError
        If ``values`` is not 1-D, empty, or holds NaN or infinity; if ``colormap`` is unknown;
        if ``vmin >= vmax``.
    """
    v = _check_values(values, None)
    cmap = _colormap(colormap)
    _check_limits(vmin, vmax)
    t, _, _ = _positions(v, equalize=equalize, vmin=vmin, vmax=vmax)
    return _to_uint8(np.asarray(cmap(t)))


def _palette(k: int) -> np.ndarray:
    """RGB float colour of part labels ``0 .. k-1``: a fixed sequence, so a label's colour does
    not depend on how many parts there are (poses and pictures agree)."""
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap, hsv_to_rgb

    # tab10 / tab20 are ListedColormaps; the registry is typed as plain Colormap
    tab10 = np.asarray(cast(ListedColormap, colormaps["tab10"]).colors)
    tab20 = np.asarray(cast(ListedColormap, colormaps["tab20"]).colors)
    grey = 7  # tab10's grey is the articulated band's colour: left out
    base = np.concatenate([np.delete(tab10, grey, axis=0), np.delete(tab20[1::2], grey, axis=0)])
    if k <= base.shape[0]:
        return base[:k]
    extra = np.arange(k - base.shape[0])
    hue = (0.11 + extra * 0.618033988749895) % 1.0  # golden-angle hues never repeat
    sat = 0.55 + 0.35 * ((extra // 3) % 2)
    val = 0.95 - 0.25 * ((extra // 6) % 2)
    return np.concatenate([base, hsv_to_rgb(np.stack([hue, sat, val], axis=1))])


def _part_rgb(parts: np.ndarray) -> np.ndarray:
    pal = _palette(int(parts.max()) + 1 if parts.size and parts.max() >= 0 else 0)
    rgb = np.empty((parts.size, 3))
    rgb[:] = ARTICULATED_RGB
    rigid = parts >= 0
    rgb[rigid] = pal[parts[rigid]]
    return rgb


def part_colors(parts: np.ndarray) -> np.ndarray:
    """Per-vertex RGB colours of part labels, as drawn by :func:`render_parts`.

    Parameters
    ----------
    parts : (n,) int ndarray
        ``0 .. P-1`` for rigid parts, ``-1`` for the articulated bands (``PoseAnalysis.parts``,
        ``PoseAnalysis.labels_on(p)``).

    Returns
    -------
    (n, 3) uint8 ndarray
        Label ``k`` always gets the same colour (tab10, then tab20's light tones, then
        golden-angle hues; every one distinct and none grey); ``-1`` gets a neutral grey.

    Raises
    ------
    ValueError
        If ``parts`` is not 1-D or not integer, or holds labels below -1.
    """
    return _to_uint8(_part_rgb(_check_parts(parts, None)))


def save_colored_ply(path: str | Path, mesh: Mesh, values_or_colors: np.ndarray) -> Path:
    """Write ``mesh`` as a binary PLY with per-vertex ``uchar red green blue`` (MeshLab, Blender).

    Parameters
    ----------
    path : str or Path
        Target file; must end in ``.ply``.
    mesh : Mesh
    values_or_colors : (n,) float ndarray or (n, 3) / (n, 4) uint8 or float ndarray
        A scalar field (coloured with :func:`vertex_colors` defaults: coolwarm, equalized) or
        ready colours (uint8, or float in [0, 1]). For parts pass ``part_colors(parts)``.

    Returns
    -------
    Path
    """
    _check_mesh(mesh)
    p = Path(path)
    if p.suffix.lower() != ".ply":
        raise ValueError(
            f"path: a coloured mesh is written as PLY (got suffix {p.suffix!r} in {str(p)!r}); "
            "name the file *.ply, or use spectralpose.save_mesh for OBJ/OFF"
        )
    arr = np.asarray(values_or_colors)
    colors = (
        vertex_colors(_check_values(arr, mesh.n_vertices, "values_or_colors"))
        if arr.ndim == 1
        else arr
    )
    save_mesh(p, mesh, vertex_colors=colors, binary=True)
    return p


# --- geometry of the views -----------------------------------------------------------------------
def _world(mesh: Mesh, up: int, align: bool) -> np.ndarray:
    """Vertices in the drawing frame: ``up`` made vertical by a cyclic permutation (a rotation),
    centred, and turned about the vertical so the broadest horizontal extent is along x."""
    v = np.roll(mesh.vertices, 2 - up, axis=1)
    v = v - 0.5 * (v.min(axis=0) + v.max(axis=0))
    if align:
        f = mesh.faces
        area = 0.5 * np.linalg.norm(
            np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1
        )
        c = v[f].mean(axis=1)[:, :2]
        c = c - np.average(c, axis=0, weights=area)
        w, vec = np.linalg.eigh((c * area[:, None]).T @ c / area.sum())
        if w[1] > ALIGN_RATIO**2 * max(w[0], 0.0):
            a = vec[:, 1]
            if (a[0], a[1]) < (0.0, 0.0):  # the smallest turn: the axis keeps pointing to +x
                a = -a
            rot = np.array([[a[0], a[1]], [-a[1], a[0]]])  # maps a to +x
            v = np.column_stack([v[:, :2] @ rot.T, v[:, 2]])
    return v


def _camera(elev: float, azim: float) -> np.ndarray:
    """Rows: screen right, screen up, towards the viewer (an orthonormal, right-handed frame)."""
    e, a = np.radians(elev), np.radians(azim)
    eye = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    right = np.array([-np.sin(a), np.cos(a), 0.0])
    return np.stack([right, np.cross(eye, right), eye])


class _Panel:
    """One view of one mesh: projected triangles sorted far to near, and their shading."""

    def __init__(self, world: np.ndarray, faces: np.ndarray, elev: float, azim: float):
        cam = _camera(elev, azim)
        p = world @ cam.T
        depth = p[faces, 2].mean(axis=1)
        self.order = np.argsort(depth, kind="stable")  # far (small depth) first
        self.tris = p[faces[self.order]][:, :, :2]
        e1 = p[faces[:, 1]] - p[faces[:, 0]]
        e2 = p[faces[:, 2]] - p[faces[:, 0]]
        n = np.cross(e1, e2)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        self.shade = (AMBIENT + DIFFUSE * np.abs(n @ LIGHT))[self.order]
        lo, hi = p[:, :2].min(axis=0), p[:, :2].max(axis=0)
        pad = MARGIN * float((hi - lo).max())
        self.lo, self.hi = lo - pad, hi + pad
        ext = np.maximum(self.hi - self.lo, 1e-300)
        self.aspect = float(np.clip(ext[0] / ext[1], *ASPECT_RANGE))


# --- drawing -------------------------------------------------------------------------------------
#: Fills the strip on the right of a row: ``side(fig, (x, y, width, height))`` in figure fractions.
_Side = Callable[["Figure", tuple[float, float, float, float]], None]


def _new_figure(width_px: int, height_px: int) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_px / DPI, height_px / DPI), dpi=DPI, facecolor=BACKGROUND)
    FigureCanvasAgg(fig)
    return fig


def _layout(
    panels: list[_Panel], size: int, n_rows: int, title: str | None
) -> tuple[list[int], int, int]:
    widths = [round(size * p.aspect) for p in panels]
    width = sum(widths) + SIDE_PX
    height = n_rows * size + (TITLE_PX if title else 0)
    return widths, width, height


def _draw_rows(
    mesh: Mesh,
    path: Path,
    *,
    views: list[tuple[str, float, float]],
    up: int,
    align: bool,
    size: int,
    title: str | None,
    face_rgb: list[np.ndarray],
    side: list[_Side],
) -> Path:
    """Draw one row of ``len(views)`` panels per entry of ``face_rgb`` ((m, 3) float RGB);
    ``side[r](fig, rect)`` fills the strip on the right of row ``r`` (colour bar or legend)."""
    from matplotlib.collections import PolyCollection

    t0 = time.perf_counter()
    world = _world(mesh, up, align)
    panels = [_Panel(world, mesh.faces, e, a) for _, e, a in views]
    n_rows = len(face_rgb)
    widths, width, height = _layout(panels, size, n_rows, title)
    fig = _new_figure(width, height)
    for r, rgb in enumerate(face_rgb):
        y0 = (n_rows - 1 - r) * size
        x0 = 0
        for panel, w in zip(panels, widths, strict=True):
            ax = fig.add_axes((x0 / width, y0 / height, w / width, size / height))
            ax.set_axis_off()
            c = rgb[panel.order] * panel.shade[:, None]
            ax.add_collection(
                PolyCollection(
                    panel.tris,
                    facecolors=c,
                    edgecolors=c,
                    linewidths=0.3,
                    antialiaseds=ANTIALIASED,
                    closed=True,
                )
            )
            ax.set_xlim(panel.lo[0], panel.hi[0])
            ax.set_ylim(panel.lo[1], panel.hi[1])
            ax.set_aspect("equal", adjustable="box", anchor="C")
            x0 += w
        side[r](fig, (x0 / width, y0 / height, SIDE_PX / width, size / height))
    if title:
        fig.text(
            0.5,
            1.0 - 0.5 * TITLE_PX / height,
            title,
            ha="center",
            va="center",
            fontsize=13,
        )
    fig.savefig(path, dpi=DPI, facecolor=BACKGROUND)
    log.debug(
        "render: %s, %d faces x %d views x %d rows in %.2f s",
        path.name,
        mesh.n_faces,
        len(views),
        n_rows,
        time.perf_counter() - t0,
    )
    return path


def _colorbar(
    cmap: Colormap,
    values: np.ndarray,
    lo: float,
    hi: float,
    *,
    equalize: bool,
    label: str | None,
) -> _Side:
    """A ``side`` callback drawing a vertical colour bar in the strip's left part."""

    def draw(fig: Figure, rect: tuple[float, float, float, float]) -> None:
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        x, y, w, h = rect
        cax = fig.add_axes((x + 0.10 * w, y + 0.12 * h, 0.14 * w, 0.76 * h))
        if equalize:
            sm = ScalarMappable(norm=Normalize(0.0, 1.0), cmap=cmap)
            bar = fig.colorbar(sm, cax=cax)
            q = np.asarray(QUANTILES)
            bar.set_ticks(list(q))
            at = np.quantile(np.clip(values, lo, hi), q)
            tiny = ZERO_RTOL * float(np.abs(at).max())  # round-off around zero reads "0"
            bar.set_ticklabels([f"{0.0 if abs(v) <= tiny else v:.3g}" for v in at])
            text = "equalized; ticks at quantiles\n" + " ".join(f"{100 * v:g}" for v in q) + " %"
        else:
            sm = ScalarMappable(norm=Normalize(lo, hi if hi > lo else lo + 1.0), cmap=cmap)
            bar = fig.colorbar(sm, cax=cax)
            text = "linear"
        bar.ax.tick_params(labelsize=8)
        bar.outline.set_linewidth(0.5)
        bar.set_label(label or "value", fontsize=9)
        fig.text(x + 0.5 * w, y + 0.05 * h, text, ha="center", va="center", fontsize=6.5)

    return draw


def _scalar_face_rgb(mesh: Mesh, t: np.ndarray, cmap: Colormap) -> np.ndarray:
    return np.asarray(cmap(t[mesh.faces].mean(axis=1)))[:, :3]


def render_scalar(
    mesh: Mesh,
    values: np.ndarray,
    path: str | Path,
    *,
    colormap: str | Colormap = "coolwarm",
    views: Sequence[ViewName] = ("front", "side"),
    title: str | None = None,
    equalize: bool = True,
    colorbar: bool = True,
    vmin: float | None = None,
    vmax: float | None = None,
    label: str | None = None,
    up: UpAxis = "z",
    align: bool = True,
    size: int = 400,
) -> Path:
    """Write a PNG of ``mesh`` coloured by a per-vertex scalar field, several views side by side.

    Parameters
    ----------
    mesh : Mesh
    values : (n,) float ndarray
        One finite value per vertex; a face shows the mean colour position of its vertices.
    path : str or Path
        The PNG to write.
    colormap : str or Colormap, default "coolwarm"
        Cold = low (rigid), warm = high (articulated).
    views : sequence of {"front", "side", "top", "back"}
        Panels from left to right (see :data:`VIEWS`).
    title : str, optional
        Written above the panels.
    equalize : bool, default True
        Histogram equalization (the paper's Figs. 4 and 8): colour = empirical CDF of the value;
        the colour bar is labelled with the values' quantiles.
    colorbar : bool, default True
        Draw the colour bar (the strip on the right stays, empty, without it).
    vmin, vmax : float, optional
        Clip the values to this range first (default: their own range).
    label : str, optional
        Label of the colour bar (default "value").
    up : {"x", "y", "z"}, default "z"
        The mesh's vertical axis.
    align : bool, default True
        Turn the mesh about the vertical so its broadest horizontal extent faces "front".
    size : int, default 400
        Height of a panel in pixels (see the module docstring for the exact PNG size).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    TypeError
        If ``mesh`` is not a :class:`Mesh`.
    ValueError
        If ``values`` has the wrong shape or holds NaN or infinity, a view, ``up`` or the
        colormap is unknown, ``vmin >= vmax`` or ``size`` is below 32.
    """
    mesh = _check_mesh(mesh)
    v = _check_values(values, mesh.n_vertices)
    view_list = _check_views(views)
    axis = _check_up(up)
    cmap = _colormap(colormap)
    _check_limits(vmin, vmax)
    size = _check_size(size)
    t, lo, hi = _positions(v, equalize=equalize, vmin=vmin, vmax=vmax)

    def nothing(fig: Figure, rect: tuple[float, float, float, float]) -> None:
        return None

    side = _colorbar(cmap, v, lo, hi, equalize=equalize, label=label) if colorbar else nothing
    return _draw_rows(
        mesh,
        Path(path),
        views=view_list,
        up=axis,
        align=align,
        size=size,
        title=title,
        face_rgb=[_scalar_face_rgb(mesh, t, cmap)],
        side=[side],
    )


def _face_labels(faces: np.ndarray, parts: np.ndarray) -> np.ndarray:
    """The label most of a face's vertices carry (its first vertex's when all differ)."""
    a, b, c = parts[faces].T
    return np.where((a == b) | (a == c), a, np.where(b == c, b, a))


def render_parts(
    mesh: Mesh,
    parts: np.ndarray,
    path: str | Path,
    *,
    views: Sequence[ViewName] = ("front", "side"),
    title: str | None = None,
    legend: bool = True,
    up: UpAxis = "z",
    align: bool = True,
    size: int = 400,
) -> Path:
    """Write a PNG of ``mesh`` coloured by rigid part (paper Fig. 8), several views side by side.

    Parameters
    ----------
    mesh : Mesh
    parts : (n,) int ndarray
        ``0 .. P-1`` per rigid part, ``-1`` on the articulated bands (drawn in neutral grey).
        Colours as in :func:`part_colors`; a face takes the label most of its vertices carry.
    path : str or Path
    views, title, up, align, size
        As in :func:`render_scalar`.
    legend : bool, default True
        List the parts (with their share of the vertices) in the strip on the right.

    Returns
    -------
    Path

    Raises
    ------
    TypeError
        If ``mesh`` is not a :class:`Mesh`.
    ValueError
        If ``parts`` has the wrong shape or dtype or labels below -1, or a view, ``up`` or
        ``size`` is invalid.
    """
    mesh = _check_mesh(mesh)
    labels = _check_parts(parts, mesh.n_vertices)
    view_list = _check_views(views)
    axis = _check_up(up)
    size = _check_size(size)
    face_rgb = _part_rgb(_face_labels(mesh.faces, labels))

    def draw_legend(fig: Figure, rect: tuple[float, float, float, float]) -> None:
        if not legend:
            return
        from matplotlib.patches import Patch

        present, count = np.unique(labels, return_counts=True)
        share = 100.0 * count / labels.size
        pal = _part_rgb(present)
        handles = [
            Patch(
                facecolor=pal[i],
                edgecolor="none",
                label=("articulated" if k < 0 else f"part {k}") + f" ({share[i]:.0f} %)",
            )
            for i, k in enumerate(present.tolist())
        ]
        if len(handles) > MAX_LEGEND:
            rest = len(handles) - MAX_LEGEND + 1
            handles = [*handles[: MAX_LEGEND - 1], Patch(color="none", label=f"... {rest} more")]
        x, y, _, h = rect
        fig.legend(
            handles=handles,
            loc="center left",
            bbox_to_anchor=(x, y + 0.5 * h),
            fontsize=8,
            frameon=False,
            handlelength=1.2,
            borderaxespad=0.2,
        )

    return _draw_rows(
        mesh,
        Path(path),
        views=view_list,
        up=axis,
        align=align,
        size=size,
        title=title,
        face_rgb=[face_rgb],
        side=[draw_legend],
    )


# --- a whole analysis ----------------------------------------------------------------------------
def _carry(analysis: PoseAnalysis, p: int, rows: np.ndarray) -> np.ndarray:
    """Per-reference-vertex rows carried to pose ``p`` like :meth:`PoseAnalysis.labels_on`: a
    pose vertex hit by the map takes the row of its lowest-index reference vertex, the others
    the row of the nearest hit vertex in space."""
    mesh = analysis.meshes[p]
    match = analysis.correspondence[p]
    order = np.argsort(match, kind="stable")
    hit_vertex, first = np.unique(match[order], return_index=True)
    source = np.full(mesh.n_vertices, -1, dtype=np.int64)
    source[hit_vertex] = order[first]
    hit = source >= 0
    if not hit.all():
        _, j = cKDTree(mesh.vertices[hit]).query(mesh.vertices[~hit])
        source[~hit] = source[hit][j]
    return rows[source]


def render_analysis(
    analysis: PoseAnalysis,
    folder: str | Path,
    *,
    views: Sequence[ViewName] = ("front", "side"),
    up: UpAxis = "z",
    size: int = 320,
) -> list[Path]:
    """Write the pictures and coloured meshes of a
    :class:`~spectralpose.pose.analysis.PoseAnalysis`.

    On the reference pose (paper Figs. 4 and 8): ``curvature.png`` (three rows: minimum,
    maximum and range of the mean curvature over the poses, each equalized),
    ``rigidity_residual.png`` and ``parts.png``. On every pose ``p``: ``pose{p}_range.ply``
    (the reference's equalized curvature-range colours carried through the correspondence, so
    a body part has the same colour in every pose) and ``pose{p}_parts.ply``
    (``analysis.labels_on(p)`` coloured as in :func:`part_colors`).

    Parameters
    ----------
    analysis : PoseAnalysis
    folder : str or Path
        Created if missing; existing files of these names are replaced.
    views, up, size
        As in :func:`render_scalar`.

    Returns
    -------
    list of Path
        The three PNGs, then the PLYs pose by pose (range, parts).
    """
    from ..pose.analysis import PoseAnalysis

    if not isinstance(analysis, PoseAnalysis):
        raise TypeError(
            f"analysis: expected a PoseAnalysis (got {type(analysis).__name__}); run "
            "spectralpose.analyze_poses or PoseAnalysis.load first"
        )
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ref = analysis.reference
    view_list = _check_views(views)
    axis = _check_up(up)
    size = _check_size(size)
    cmap = _colormap("coolwarm")

    fields = [
        (analysis.curvature_min, "curvature min"),
        (analysis.curvature_max, "curvature max"),
        (analysis.curvature_range, "curvature range"),
    ]
    face_rgb, side = [], []
    for values, label in fields:
        v = _check_values(values, ref.n_vertices, label.replace(" ", "_"))
        t, lo, hi = _positions(v, equalize=True, vmin=None, vmax=None)
        face_rgb.append(_scalar_face_rgb(ref, t, cmap))
        side.append(_colorbar(cmap, v, lo, hi, equalize=True, label=label))
    n = len(analysis.meshes)
    paths = [
        _draw_rows(
            ref,
            folder / "curvature.png",
            views=view_list,
            up=axis,
            align=True,
            size=size,
            title=f"Mean curvature over {n} poses (reference {ref.name or 'pose'})",
            face_rgb=face_rgb,
            side=side,
        ),
        render_scalar(
            ref,
            analysis.rigidity_residual,
            folder / "rigidity_residual.png",
            views=views,
            title=f"Rigid-fit residual over {n} poses",
            label="relative residual",
            up=up,
            size=size,
        ),
        render_parts(
            ref,
            analysis.parts,
            folder / "parts.png",
            views=views,
            title=f"{analysis.n_parts} rigid parts, articulated bands in grey",
            up=up,
            size=size,
        ),
    ]
    range_rgb = vertex_colors(analysis.curvature_range)
    for p, mesh in enumerate(analysis.meshes):
        paths.append(
            save_colored_ply(folder / f"pose{p}_range.ply", mesh, _carry(analysis, p, range_rgb))
        )
        paths.append(
            save_colored_ply(
                folder / f"pose{p}_parts.ply", mesh, part_colors(analysis.labels_on(p))
            )
        )
    return paths
