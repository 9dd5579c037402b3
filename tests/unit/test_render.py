"""Pictures and coloured meshes: render_scalar, render_parts, colours, PLY export, analyses."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import matplotlib
import numpy as np
import pytest
from matplotlib.image import imread

from spectralpose import Mesh, load_mesh
from spectralpose.pose.analysis import analyze_poses
from spectralpose.samples import figure_poses, icosphere
from spectralpose.viz.render import (
    ARTICULATED_RGB,
    ASPECT_RANGE,
    MARGIN,
    SIDE_PX,
    TITLE_PX,
    VIEWS,
    part_colors,
    render_analysis,
    render_parts,
    render_scalar,
    save_colored_ply,
    vertex_colors,
)

#: matplotlib's colormaps are 256-entry tables: position t picks entry floor(256 t), so a colour
#: channel is within one table step (1/255 of the range, 1 in uint8) of 255 t.
LUT_ATOL = 1
#: Icosphere vertices do not sit on the axes: projected extents differ from the ellipsoid's by
#: a few tenths of a percent, i.e. a panel's width by up to 2 pixels at 200 pixels.
PANEL_WIDTH_ATOL = 2
#: A channel difference of this many levels (of 255) is "clearly" warm or cold, not grey.
CLEAR = 40 / 255

SIZE = 160  # panel height of the test pictures: small and fast


@pytest.fixture(scope="module")
def sphere() -> Mesh:
    return icosphere(3)


@pytest.fixture(scope="module")
def analysis():
    return analyze_poses([f.mesh for f in figure_poses(2)], jobs=1)


def _rgb(path) -> np.ndarray:
    """The PNG as (h, w, 3) float in [0, 1], checking its signature first."""
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return imread(path)[:, :, :3]


def _n_colours(img: np.ndarray) -> int:
    return np.unique((img * 255).round().astype(np.uint8).reshape(-1, 3), axis=0).shape[0]


def _ply_colours(path) -> np.ndarray:
    """Vertex colours of a binary PLY written by spectralpose, read from the raw bytes."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    assert header[1] == "format binary_little_endian 1.0"
    n = int(next(h for h in header if h.startswith("element vertex")).split()[-1])
    props = [h.split()[1:] for h in header if h.startswith("property") and "list" not in h]
    props = props[: props.index(["uchar", "blue"]) + 1]
    assert props == [["double", c] for c in "xyz"] + [
        ["uchar", c] for c in ("red", "green", "blue")
    ]
    dt = np.dtype([("xyz", "<f8", (3,)), ("rgb", "u1", (3,))])
    return np.frombuffer(data, dtype=dt, count=n, offset=end)["rgb"]


# --- render_scalar -------------------------------------------------------------------------------


def test_scalar_png_has_the_documented_size_and_shows_the_field(sphere, tmp_path) -> None:
    path = render_scalar(
        sphere, sphere.vertices[:, 2], tmp_path / "z.png", title="height", size=SIZE
    )
    img = _rgb(path)
    assert img.shape[0] == SIZE + TITLE_PX  # a sphere's panels are square:
    assert abs(img.shape[1] - (2 * SIZE + SIDE_PX)) <= 2 * PANEL_WIDTH_ATOL
    assert img.var() > 0 and _n_colours(img) > 100
    np.testing.assert_array_equal(img[TITLE_PX + 2, 2], [1, 1, 1])  # white background corner
    panel = img[TITLE_PX:, :SIZE]  # front view: z up, warm on top, cold below
    top, bottom = panel[SIZE // 5, SIZE // 2], panel[4 * SIZE // 5, SIZE // 2]
    assert top[0] - top[2] > CLEAR and bottom[2] - bottom[0] > CLEAR


def test_painter_draws_the_near_side_last(sphere, tmp_path) -> None:
    z = sphere.vertices[:, 2]
    img = _rgb(render_scalar(sphere, z, tmp_path / "top.png", views=("top",), size=SIZE))
    panel = img[:, :SIZE]
    warm = panel[..., 0] - panel[..., 2] > CLEAR
    cold = panel[..., 2] - panel[..., 0] > CLEAR
    assert img.shape[0] == SIZE  # no title strip without a title
    assert abs(img.shape[1] - (SIZE + SIDE_PX)) <= PANEL_WIDTH_ATOL
    assert warm.sum() > 0.4 * SIZE**2 and not cold.any()  # only the upper (z > 0) half shows


def _panel_width(half_width: float, half_height: float) -> int:
    """The documented width of a panel showing an extent of 2 half_width x 2 half_height."""
    w, h = 2 * half_width, 2 * half_height
    pad = 2 * MARGIN * max(w, h)
    return round(SIZE * float(np.clip((w + pad) / (h + pad), *ASPECT_RANGE)))


def test_panels_follow_the_projected_aspect_and_align(sphere, tmp_path) -> None:
    along_y = Mesh.from_arrays(sphere.vertices * [1.0, 2.0, 1.0], sphere.faces)
    along_z = Mesh.from_arrays(sphere.vertices * [1.0, 1.0, 2.0], sphere.faces)
    v = along_y.vertices[:, 0]
    aligned = _rgb(render_scalar(along_y, v, tmp_path / "a.png", size=SIZE))
    raw = _rgb(render_scalar(along_y, v, tmp_path / "r.png", size=SIZE, align=False))
    upright = _rgb(render_scalar(along_z, v, tmp_path / "u.png", size=SIZE, up="y", align=False))
    # An ellipsoid with half-axes (a, b, c) seen from elevation e: the horizontal half-extent is
    # the half-axis across the view, the vertical one hypot(depth half-axis * sin e, c cos e).
    e = np.radians(VIEWS["front"][0])
    long_across = _panel_width(2.0, 1.0)  # the long axis across: the depth is a short one
    long_deep = _panel_width(1.0, np.hypot(2.0 * np.sin(e), np.cos(e)))
    # aligned: the long axis faces the front camera; the side camera looks along it
    assert abs(aligned.shape[1] - (long_across + long_deep + SIDE_PX)) <= 2 * PANEL_WIDTH_ATOL
    # as given: the front camera looks along the long y axis, the side one sees it across
    assert abs(raw.shape[1] - (long_deep + long_across + SIDE_PX)) <= 2 * PANEL_WIDTH_ATOL
    # y up: the mesh's long z axis is horizontal, along x of the drawing frame, across "front"
    assert abs(upright.shape[1] - (long_across + long_deep + SIDE_PX)) <= 2 * PANEL_WIDTH_ATOL
    assert aligned.shape[0] == raw.shape[0] == upright.shape[0] == SIZE
    front_aligned = aligned[:, :long_across]
    front_raw = raw[:, :long_deep]
    assert (front_aligned < 1).any(axis=2).any(axis=0).sum() > 0.9 * long_across  # fills it
    assert (front_raw < 1).any(axis=2).any(axis=0).sum() > 0.9 * long_deep


def test_four_views_and_no_colorbar(sphere, tmp_path) -> None:
    views = ("front", "side", "top", "back")
    x = sphere.vertices[:, 0]
    img = _rgb(render_scalar(sphere, x, tmp_path / "4.png", views=views, size=SIZE))
    assert img.shape[0] == SIZE
    assert abs(img.shape[1] - (4 * SIZE + SIDE_PX)) <= 4 * PANEL_WIDTH_ATOL
    front, back = img[:, :SIZE], img[:, 3 * SIZE : 4 * SIZE]
    # x grows to the right in front, to the left from the back: the views mirror each other
    assert front[SIZE // 2, SIZE // 5, 2] > front[SIZE // 2, SIZE // 5, 0] + CLEAR
    assert back[SIZE // 2, SIZE // 5, 0] > back[SIZE // 2, SIZE // 5, 2] + CLEAR
    bare = _rgb(render_scalar(sphere, x, tmp_path / "b.png", colorbar=False, size=SIZE))
    assert np.all(bare[:, 2 * SIZE :] == 1.0)  # the strip stays, empty
    assert _n_colours(img[:, 4 * SIZE :]) > 20  # the colour bar and its labels


def test_render_is_headless_and_leaves_pyplot_alone(tmp_path) -> None:
    script = textwrap.dedent(
        f"""
        import sys, matplotlib
        backend = dict.__getitem__(matplotlib.rcParams, "backend")  # reading it would resolve it
        from spectralpose.viz.render import render_scalar
        from spectralpose.samples import icosphere
        s = icosphere(2)
        render_scalar(s, s.vertices[:, 0], {str(tmp_path / "h.png")!r}, size=64)
        assert "matplotlib.pyplot" not in sys.modules
        assert dict.__getitem__(matplotlib.rcParams, "backend") == backend
        """
    )
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    env["MPLCONFIGDIR"] = str(tmp_path)
    subprocess.run([sys.executable, "-c", script], check=True, env=env, timeout=60)
    assert (tmp_path / "h.png").stat().st_size > 0


# --- colours -------------------------------------------------------------------------------------


def _lut_index(colors: np.ndarray, cmap_name: str) -> np.ndarray:
    """The colormap table entry each uint8 colour comes from (the table's entries are unique)."""
    lut = np.rint(matplotlib.colormaps[cmap_name](np.arange(256))[:, :3] * 255).astype(np.int64)
    code = (lut[:, 0] << 16) | (lut[:, 1] << 8) | lut[:, 2]
    assert np.unique(code).size == 256
    c = colors.astype(np.int64)
    want = (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]
    order = np.argsort(code)
    idx = order[np.searchsorted(code, want, sorter=order)]
    np.testing.assert_array_equal(code[idx], want)
    return idx


def test_equalized_colours_are_the_empirical_cdf() -> None:
    rng = np.random.default_rng(0)
    v = rng.exponential(size=500) ** 3  # a skewed distribution: equalization spreads it
    c = vertex_colors(v, colormap="gray")
    rank = np.argsort(np.argsort(v))
    np.testing.assert_allclose(c[:, 0], 255 * rank / (v.size - 1), atol=LUT_ATOL)
    assert (c[:, 0] == c[:, 1]).all() and (c[:, 1] == c[:, 2]).all()
    idx = _lut_index(vertex_colors(v), "coolwarm")  # cold = low, warm = high, monotone
    assert (np.diff(idx[np.argsort(v)]) >= 0).all() and idx.min() == 0 and idx.max() == 255
    # a strictly increasing transform leaves equalized colours unchanged
    np.testing.assert_array_equal(vertex_colors(np.log(v)), vertex_colors(v))
    ties = vertex_colors(np.array([3.0, 1.0, 3.0, 2.0]), colormap="gray")
    np.testing.assert_array_equal(ties[0], ties[2])


def test_linear_colours_and_limits() -> None:
    v = np.array([0.0, 1.0, 2.0, 4.0])
    gray = vertex_colors(v, colormap="gray", equalize=False)[:, 0]
    np.testing.assert_allclose(gray, 255 * v / 4, atol=LUT_ATOL)
    clipped = vertex_colors(v, colormap="gray", equalize=False, vmin=1.0, vmax=2.0)[:, 0]
    np.testing.assert_array_equal(clipped[[0, 1]], [0, 0])
    np.testing.assert_array_equal(clipped[[2, 3]], [255, 255])
    flat = vertex_colors(np.full(5, 7.0))
    assert (flat == flat[0]).all()


def test_part_colours_are_distinct_stable_and_grey_for_bands() -> None:
    labels = np.arange(-1, 40)
    c = part_colors(labels)
    assert c.shape == (41, 3) and c.dtype == np.uint8
    assert np.unique(c, axis=0).shape[0] == 41  # every part its own colour
    np.testing.assert_array_equal(c[0], np.rint(np.array(ARTICULATED_RGB) * 255))
    spread = c[1:].astype(int).max(axis=1) - c[1:].astype(int).min(axis=1)
    assert spread.min() > 30  # no part is drawn in a grey
    np.testing.assert_array_equal(part_colors(np.array([2, 0, -1])), c[[3, 1, 0]])


def test_render_parts_png(tmp_path) -> None:
    fig = figure_poses(1)[0]
    mesh = fig.mesh
    parts = np.where(mesh.vertices[:, 2] > 0.4, 0, np.where(mesh.vertices[:, 0] > 0, 1, 2))
    parts[np.abs(mesh.vertices[:, 2] - 0.4) < 0.05] = -1
    img = _rgb(render_parts(mesh, parts, tmp_path / "p.png", title="parts", size=SIZE))
    assert img.shape[0] == SIZE + TITLE_PX
    pixels = (img[TITLE_PX:, : img.shape[1] - SIDE_PX] * 255).round().astype(int)
    want = part_colors(np.arange(-1, 3)).astype(int)
    for colour in want:  # each part shows, shaded: some pixel is a darker copy of its colour
        ratio = pixels / np.maximum(colour, 1)
        near = (np.ptp(ratio, axis=2) < 0.05) & (ratio[..., 0] > 0.3)
        assert near.sum() > 20
    plain = _rgb(render_parts(mesh, parts, tmp_path / "q.png", legend=False, size=SIZE))
    assert np.all(plain[:, plain.shape[1] - SIDE_PX :] == 1.0)


# --- PLY export ----------------------------------------------------------------------------------


def test_colored_ply_round_trips(sphere, tmp_path) -> None:
    z = sphere.vertices[:, 2]
    path = save_colored_ply(tmp_path / "z.ply", sphere, z)
    back = load_mesh(path)
    np.testing.assert_array_equal(back.vertices, sphere.vertices)
    np.testing.assert_array_equal(back.faces, sphere.faces)
    np.testing.assert_array_equal(_ply_colours(path), vertex_colors(z))
    labels = (z > 0).astype(np.int64) - (np.abs(z) < 0.1)
    path = save_colored_ply(tmp_path / "p.PLY", sphere, part_colors(labels))
    np.testing.assert_array_equal(_ply_colours(path), part_colors(labels))


# --- render_analysis -----------------------------------------------------------------------------


def test_render_analysis_writes_pictures_and_carried_meshes(analysis, tmp_path) -> None:
    paths = render_analysis(analysis, tmp_path / "out", size=SIZE)
    names = [p.name for p in paths]
    assert names == [
        "curvature.png",
        "rigidity_residual.png",
        "parts.png",
        "pose0_range.ply",
        "pose0_parts.ply",
        "pose1_range.ply",
        "pose1_parts.ply",
    ]
    curvature = _rgb(paths[0])
    assert curvature.shape[0] == 3 * SIZE + TITLE_PX  # minimum, maximum, range
    for png in paths[:3]:
        img = _rgb(png)
        assert img.var() > 0 and _n_colours(img) > 50
    ref_range = vertex_colors(analysis.curvature_range)
    np.testing.assert_array_equal(_ply_colours(paths[3]), ref_range)
    for p in range(2):
        mesh = analysis.meshes[p]
        np.testing.assert_array_equal(
            _ply_colours(paths[4 + 2 * p]), part_colors(analysis.labels_on(p))
        )
        carried = _ply_colours(paths[3 + 2 * p])
        assert carried.shape == (mesh.n_vertices, 3)
        match = analysis.correspondence[p]
        first = np.unique(match, return_index=True)  # lowest reference index per hit vertex
        np.testing.assert_array_equal(carried[first[0]], ref_range[first[1]])
        assert load_mesh(paths[3 + 2 * p]).n_vertices == mesh.n_vertices


# --- errors --------------------------------------------------------------------------------------


def test_bad_input_raises(sphere, tmp_path) -> None:
    n = sphere.n_vertices
    z = sphere.vertices[:, 2]
    out = tmp_path / "x.png"
    with pytest.raises(ValueError, match=r"values: expected shape \(642,\)"):
        render_scalar(sphere, z[:-1], out)
    with pytest.raises(ValueError, match=r"values: 1 of 642 values are NaN or infinite \(first"):
        render_scalar(sphere, np.where(np.arange(n) == 5, np.nan, z), out)
    with pytest.raises(ValueError, match="values: expected numbers"):
        vertex_colors(np.array(["a", "b"]))
    with pytest.raises(ValueError, match="values: no values"):
        vertex_colors(np.zeros(0))
    with pytest.raises(ValueError, match="views: unknown view 'left'"):
        render_scalar(sphere, z, out, views=("front", "left"))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="views: no view given"):
        render_scalar(sphere, z, out, views=())
    with pytest.raises(ValueError, match="colormap: unknown name 'nope'"):
        render_scalar(sphere, z, out, colormap="nope")
    with pytest.raises(ValueError, match="vmin/vmax: vmin must be below vmax"):
        render_scalar(sphere, z, out, vmin=1.0, vmax=0.0)
    with pytest.raises(ValueError, match="vmax: must be a finite number"):
        vertex_colors(z, vmax=np.inf)
    with pytest.raises(ValueError, match="up: unknown axis 'w'"):
        render_scalar(sphere, z, out, up="w")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="size: panel height must be an integer"):
        render_scalar(sphere, z, out, size=10)
    with pytest.raises(TypeError, match="mesh: expected a Mesh"):
        render_scalar(sphere.vertices, z, out)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="parts: expected integer labels"):
        render_parts(sphere, z, out)
    with pytest.raises(ValueError, match=r"parts: expected shape \(642,\)"):
        render_parts(sphere, np.zeros(3, dtype=int), out)
    with pytest.raises(ValueError, match=r"parts: labels below -1 \(minimum -2\)"):
        part_colors(np.array([0, -2]))
    with pytest.raises(ValueError, match="path: a coloured mesh is written as PLY"):
        save_colored_ply(tmp_path / "x.obj", sphere, z)
    with pytest.raises(ValueError, match=r"values_or_colors: expected shape \(642,\)"):
        save_colored_ply(tmp_path / "x.ply", sphere, z[:3])
    with pytest.raises(ValueError, match=r"vertex_colors: expected shape \(642, 3\)"):
        save_colored_ply(tmp_path / "x.ply", sphere, np.zeros((n, 2)))
    with pytest.raises(TypeError, match="analysis: expected a PoseAnalysis"):
        render_analysis(sphere, tmp_path)  # type: ignore[arg-type]
    assert not out.exists()
