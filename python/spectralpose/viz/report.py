"""The pictures and the ``index.html`` report of a result folder (and of a batch).

Pictures (paper figures in brackets), all PNG, in ``figures/``:

* ``eigenfunctions.png`` [Fig. 2]: eigenfunctions ``φ_i`` (``BatchParameters.eigenfunctions``)
  on every pose, one row per pose, one column per index, same view. Eigenvectors carry an
  arbitrary sign, so each pose's ``φ_i`` is flipped to agree with the reference's through the
  correspondence (``Σ m φ_ref · φ_pose∘match > 0``); a single file shows its canonical sign.
  Colours are linear and symmetric about 0 (``±max|φ|``), blue negative, red positive.
* ``curvature.png`` [Fig. 4], ``rigidity_residual.png``, ``parts.png`` [Fig. 8]: from
  :func:`spectralpose.viz.render.render_analysis` on the reference pose; ``parts_poses.png``: the
  parts carried to every pose.
* ``skeleton.png`` [Figs. 7 and 9]: the skeleton (red; ends blue, branch points black) and the
  joints (green) inside the translucent reference mesh, two views.

The HTML pages use relative links and ``<img>`` only (no script, no style sheet, no network),
so a result folder can be opened from disk, copied or zipped as it is.
"""

from __future__ import annotations

import dataclasses
import html
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._files import save_atomic, write_text_atomic

__all__ = ["orientations", "write_batch_report", "write_figures", "write_item_report"]

#: Panel height (pixels) of the pictures in a report.
PANEL_PX = 300
#: Eigenfunction panels are drawn smaller (one per pose and index).
EIGEN_PANEL_PX = 240
#: Title strip height of the composed figures (pixels).
TITLE_PX = 44
#: Font sizes (points at 100 dpi) of the composed figures' title and labels.
TITLE_FONT, LABEL_FONT = 14, 11
#: Height of a strip of column or cell labels (pixels).
CAPTION_PX = 26
#: Space between a label and the panels or the figure's edge (pixels).
LABEL_PAD_PX = 12
#: The per-pose figure (parts on every pose) wraps into rows at most this wide (pixels).
MAX_WIDTH_PX = 2000
#: White margin kept around a cropped panel (pixels).
CROP_MARGIN_PX = 12


def _e(text: object) -> str:
    return html.escape(str(text), quote=True)


def _replace(src: Path, dst: Path) -> Path:
    os.replace(src, dst)
    return dst


def _measure(text: str, fontsize: float) -> float:
    from .render import _text_px

    # the widest line: Agg measures one line, and row titles may hold several
    return max(_text_px(line, fontsize) for line in text.split("\n"))


def _wrap(panels: Sequence[Path], max_width: int) -> list[list[Path]]:
    """Panels in reading order on rows no wider than ``max_width`` pixels (at least one each)."""
    from matplotlib.image import imread

    rows: list[list[Path]] = [[]]
    used = 0
    for p in panels:
        w = imread(p).shape[1]
        if rows[-1] and used + w > max_width:
            rows.append([])
            used = 0
        rows[-1].append(p)
        used += w
    return rows


def _compose(
    grid: Sequence[Sequence[Path | None]],
    path: Path,
    *,
    title: str,
    column_titles: Sequence[str] = (),
    row_titles: Sequence[str] = (),
    cell_titles: Sequence[Sequence[str]] = (),
    crop: bool = False,
) -> Path:
    """Place PNG panels on a grid with a title, column, row or cell labels; write ``path``
    atomically. Every label is measured, and the strips that hold them are as wide as the
    longest one, so none is clipped.

    ``crop`` trims each panel's white border (keeping :data:`CROP_MARGIN_PX`)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.image import imread

    images = [[imread(p) if p is not None else None for p in row] for row in grid]
    if crop:
        images = [[None if im is None else _crop(im) for im in row] for row in images]
    n_cols = max(len(r) for r in images)
    col_w = [
        max((im.shape[1] for r in images if c < len(r) and (im := r[c]) is not None), default=0)
        for c in range(n_cols)
    ]
    cap = CAPTION_PX if cell_titles else 0
    row_h = [max((im.shape[0] for im in r if im is not None), default=0) + cap for r in images]
    head = TITLE_PX + (CAPTION_PX if column_titles else 0)
    left = (
        int(max(_measure(t, LABEL_FONT) for t in row_titles)) + 2 * LABEL_PAD_PX
        if row_titles
        else 0
    )
    width, height = left + sum(col_w), head + sum(row_h)
    width = max(width, int(_measure(title, TITLE_FONT)) + 2 * LABEL_PAD_PX)
    fig = Figure(figsize=(width / 100, height / 100), dpi=100, facecolor="white")
    FigureCanvasAgg(fig)
    fig.text(0.5, 1 - 0.5 * TITLE_PX / height, title, ha="center", va="center", fontsize=TITLE_FONT)
    y = height - head
    pad = (width - left - sum(col_w)) // 2  # centres the panels under a wider title
    for r, row in enumerate(images):
        y -= row_h[r]
        x = left + pad
        if row_titles:
            fig.text(
                (pad + left - LABEL_PAD_PX) / width,
                (y + 0.5 * row_h[r]) / height,
                row_titles[r],
                ha="right",
                va="center",
                fontsize=LABEL_FONT,
            )
        for c, im in enumerate(row):
            if im is not None:
                h, w = im.shape[:2]
                x_c = x + (col_w[c] - w) // 2  # centred in its cell
                y_c = y + (row_h[r] - cap - h) // 2
                ax = fig.add_axes((x_c / width, y_c / height, w / width, h / height))
                ax.imshow(im, interpolation="nearest")
                ax.set_axis_off()
                if cell_titles and c < len(cell_titles[r]):
                    fig.text(
                        (x + 0.5 * col_w[c]) / width,
                        (y + row_h[r] - 0.5 * cap) / height,
                        cell_titles[r][c],
                        ha="center",
                        va="center",
                        fontsize=LABEL_FONT,
                    )
            x += col_w[c]
    x = left + pad
    for c, t in enumerate(column_titles):
        fig.text(
            (x + 0.5 * col_w[c]) / width,
            1 - (TITLE_PX + 0.5 * CAPTION_PX) / height,
            t,
            ha="center",
            va="center",
            fontsize=LABEL_FONT + 1,
        )
        x += col_w[c]
    return save_atomic(lambda tmp: fig.savefig(tmp, dpi=100, facecolor="white"), path)


def _crop(image: np.ndarray) -> np.ndarray:
    """The image without its near-white border (a margin of :data:`CROP_MARGIN_PX` kept)."""
    ink = np.any(image[..., :3] < 0.97, axis=2)
    if image.shape[2] == 4:
        ink &= image[..., 3] > 0.03
    rows, cols = np.flatnonzero(np.any(ink, axis=1)), np.flatnonzero(np.any(ink, axis=0))
    if rows.size == 0:
        return image
    m = CROP_MARGIN_PX
    r0, r1 = max(rows[0] - m, 0), min(rows[-1] + m + 1, image.shape[0])
    c0, c1 = max(cols[0] - m, 0), min(cols[-1] + m + 1, image.shape[1])
    return image[r0:r1, c0:c1]


def _aligned_eigenvector(
    p: int, j: int, spectra: Sequence[Any], analysis: Any, reference: int
) -> np.ndarray:
    """``φ_j`` of pose ``p`` with its sign chosen to agree with the reference's."""
    phi = np.asarray(spectra[p].eigenvectors[:, j])
    if analysis is None or p == reference:
        return phi
    ref_phi = np.asarray(spectra[reference].eigenvectors[:, j])
    carried = phi[analysis.correspondence[p]]
    agreement = float(np.sum(spectra[reference].mass * ref_phi * carried))
    return -phi if agreement < 0 else phi


def resolve_up(mesh: Any, up: str, *, path: str | Path | None = None) -> str:
    """``up`` as given, or for ``"auto"`` the direction :func:`spectralpose.viz.orientation.
    detect_up` finds (file format's convention, four legs, longest axis), e.g. ``"+y"``."""
    if up != "auto":
        return up
    from .orientation import detect_up

    return detect_up(mesh, path=path).up


def orientations(
    meshes: Sequence[Any],
    paths: Sequence[str | Path | None] | None,
    up: str,
    *,
    shared: bool = True,
) -> list[Any]:
    """One :class:`~spectralpose.viz.orientation.UpDecision` per mesh: ``up`` as given (rule
    ``"given"``), or for ``"auto"`` :func:`~spectralpose.viz.orientation.detect_ups` over the
    poses of one model (``shared``) or :func:`~spectralpose.viz.orientation.detect_up` of each
    file alone (different models, e.g. a SHREC07 class); written to ``result.json`` as
    ``summary.orientation`` and shown in the report."""
    from .orientation import UpDecision, detect_up, detect_ups

    if up != "auto":
        sign = -1 if up.startswith("-") else 1
        return [
            UpDecision(up[-1], sign, "given", "--up on the command line")  # type: ignore[arg-type]
            for _ in meshes
        ]
    if not shared:
        where = list(paths) if paths is not None else [None] * len(meshes)
        return [detect_up(m, path=p) for m, p in zip(meshes, where, strict=True)]
    return detect_ups(list(meshes), paths=paths)


def _rolled(vertices: np.ndarray, up: str) -> np.ndarray:
    """Coordinates with ``up`` as the third axis (a cyclic permutation: a rotation; a negative
    up adds a half turn about the new y axis), as :func:`spectralpose.render` draws them."""
    v = np.roll(np.asarray(vertices), 2 - "xyz".index(up[-1]), axis=1)
    return v * np.array([-1.0, 1.0, -1.0]) if up.startswith("-") else v


def write_figures(
    out: Path,
    *,
    meshes: Sequence[Any],
    names: Sequence[str],
    spectra: Sequence[Any],
    analysis: Any = None,
    skeleton: Any = None,
    joints: Any = None,
    eigenfunctions: Sequence[int] = (3, 5, 10),
    up: str | Sequence[str] = "auto",
) -> tuple[dict[str, str], list[str]]:
    """Draw the pictures of a result folder and write the coloured PLYs.

    ``up``: one direction for every mesh (``"x"``, ``"-z"``, ..., or ``"auto"``: detected
    per mesh), or a sequence with one direction per mesh (e.g. from :func:`orientations`).

    Returns the figures (key → path relative to ``out``) and the PLY paths.
    """
    from ..mesh.gate import Mesh
    from .render import render_analysis, render_parts, render_scalar

    fig_dir = out / "figures"
    fig_dir.mkdir(exist_ok=True)
    panel_dir = fig_dir / "panels"
    panel_dir.mkdir(exist_ok=True)
    figures: dict[str, str] = {}
    plys: list[str] = []
    reference = 0 if analysis is None else analysis.parameters.reference
    ups = [up] * len(meshes) if isinstance(up, str) else list(up)
    if len(ups) != len(meshes):
        raise ValueError(
            f"up: one direction per mesh expected (got {len(ups)} for {len(meshes)} meshes); "
            "pass one string or a list as long as meshes"
        )
    ups = [resolve_up(m, u) for m, u in zip(meshes, ups, strict=True)]

    # Fig. 2: eigenfunctions on every pose
    k = min(s.k for s in spectra)
    idx = [int(j) for j in eigenfunctions if 0 < int(j) < k]
    if idx:
        from .render import SIDE_PX, front_aspect

        # panels as large as EIGEN_PANEL_PX allows within MAX_WIDTH_PX for the widest pose
        label_px = max(_measure(str(n), LABEL_FONT) for n in names) + 2 * LABEL_PAD_PX
        widest = max(front_aspect(m, u) for m, u in zip(meshes, ups, strict=True))  # type: ignore[arg-type]
        room = (MAX_WIDTH_PX - label_px) / len(idx) - SIDE_PX
        eigen_px = max(64, min(EIGEN_PANEL_PX, int(room / widest)))
        grid = []
        for p, mesh in enumerate(meshes):
            row = []
            for j in idx:
                phi = _aligned_eigenvector(p, j, spectra, analysis, reference)
                a = float(np.max(np.abs(phi))) or 1.0
                panel = panel_dir / f"{names[p]}_phi{j}.png"
                render_scalar(
                    mesh,
                    phi,
                    panel,
                    views=("front",),
                    equalize=False,
                    vmin=-a,
                    vmax=a,
                    colormap="RdBu_r",
                    label=f"φ{j}",
                    up=ups[p],  # type: ignore[arg-type]
                    size=eigen_px,
                )
                row.append(panel)
            grid.append(row)
        what = "sign aligned to the reference" if analysis is not None else "canonical sign"
        _compose(
            grid,
            fig_dir / "eigenfunctions.png",
            title=f"Laplace–Beltrami eigenfunctions on {len(meshes)} "
            f"pose{'s' if len(meshes) > 1 else ''} ({what})",
            column_titles=[f"φ{j}  (λ{j})" for j in idx],
            row_titles=list(names),
        )
        figures["eigenfunctions"] = "figures/eigenfunctions.png"
        for p in range(len(meshes)):
            for j in idx:
                figures[f"panel_{names[p]}_phi{j}"] = f"figures/panels/{names[p]}_phi{j}.png"

    # Figs. 4 and 8, and the coloured PLYs, through spectralpose.viz.render
    if analysis is not None:
        mesh_dir = out / "meshes"
        mesh_dir.mkdir(exist_ok=True)
        ref_up = ups[reference]
        for written in render_analysis(analysis, fig_dir, up=ref_up, size=PANEL_PX):  # type: ignore[arg-type]
            written = Path(written)
            if written.suffix == ".ply":
                _replace(written, mesh_dir / written.name)
                plys.append(f"meshes/{written.name}")
            else:
                figures[written.stem] = f"figures/{written.name}"
        row = []
        for p, mesh in enumerate(analysis.meshes):
            panel = panel_dir / f"{names[p]}_parts.png"
            render_parts(
                mesh,
                analysis.labels_on(p),
                panel,
                views=("front",),
                legend=True,
                up=ups[p],  # type: ignore[arg-type]
                size=EIGEN_PANEL_PX,
            )
            row.append(panel)
        wrapped = _wrap(row, MAX_WIDTH_PX)
        it = iter(names)
        _compose(
            wrapped,
            fig_dir / "parts_poses.png",
            title=f"{analysis.n_parts} rigid parts carried to every pose "
            "(articulated bands in grey; legends: share of each pose's area)",
            cell_titles=[[next(it) for _ in r] for r in wrapped],
        )
        figures["parts_poses"] = "figures/parts_poses.png"

    # Figs. 7 and 9: skeleton and joints
    if skeleton is not None:
        from .draw import draw_skeleton

        ref_mesh = meshes[reference]
        vert = ups[reference]
        mesh_up = Mesh.from_arrays(_rolled(ref_mesh.vertices, vert), ref_mesh.faces, name="view")
        skel_up = dataclasses.replace(skeleton, nodes=_rolled(skeleton.nodes, vert))
        joints_up = (
            None
            if joints is None
            else dataclasses.replace(joints, positions=_rolled(joints.positions, vert))
        )

        def view(azimuth: float) -> Path:
            def draw(tmp: Path) -> Path:
                return draw_skeleton(
                    mesh_up,
                    skel_up,
                    tmp,
                    joints=joints_up,
                    elevation=15.0,
                    azimuth=azimuth,
                    size=9.0,
                )

            return save_atomic(draw, panel_dir / f"skeleton_az{int(azimuth)}.png")

        views: list[Path | None] = [view(azimuth) for azimuth in (-60.0, 30.0)]
        n_j = 0 if joints is None else joints.n_joints
        _compose(
            [views],
            fig_dir / "skeleton.png",
            title=f"Skeleton ({skeleton.n_nodes} nodes, {len(skeleton.ends)} ends, "
            f"{len(skeleton.branches)} branch points) and {n_j} joints (green)",
            crop=True,
        )
        figures["skeleton"] = "figures/skeleton.png"
    return figures, plys


# --- HTML ---------------------------------------------------------------------------------------
_HEAD = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title></head>
<body style="font-family: sans-serif; max-width: 1400px; margin: 1em auto; padding: 0 1em">
"""


def _table(rows: Sequence[Sequence[object]], header: Sequence[object] | None = None) -> str:
    out = ['<table border="1" cellspacing="0" cellpadding="4" style="border-collapse: collapse">']
    if header:
        out.append("<tr>" + "".join(f"<th>{_e(h)}</th>" for h in header) + "</tr>")
    for r in rows:
        out.append("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _fmt(x: object, digits: int = 4) -> str:
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return _e(x)


def _write(path: Path, text: str) -> Path:
    return write_text_atomic(path, text)


def _file_links(out: Path, files: dict[str, Any]) -> list[str]:
    """Every existing file named in ``files`` (nested), as relative paths."""
    found: list[str] = []

    def walk(v: object) -> None:
        if isinstance(v, str):
            if (out / v).is_file() or v in ("result.json", "index.html"):
                found.append(v)
        elif isinstance(v, dict):
            for x in v.values():
                walk(x)
        elif isinstance(v, list | tuple):
            for x in v:
                walk(x)

    walk(files)
    return found


def _confidence_cell(summary: dict[str, Any], i: int) -> str:
    """The map confidence of pose ``i`` (result.json ``summary.map_confidence``), flagged in bold
    below ``summary.map_flag``; "—" in documents written before the confidence existed."""
    values = summary.get("map_confidence")
    if not values or values[i] is None:
        return "—"
    text = f"{float(values[i]):.3f}"
    if i == summary["reference"]:
        return f"{text} (reference)"
    if values[i] < summary.get("map_flag", 0.0):
        left_out = (summary.get("excluded") or [False] * len(values))[i]
        what = "left out of the statistics" if left_out else "unreliable map"
        return f"<b>{text} — {what}</b>"
    return text


def write_item_report(out: Path, doc: dict[str, Any]) -> Path:
    """``index.html`` of one result folder, from its ``result.json`` document."""
    s = doc["summary"]
    names = doc["shape_dna"]["names"]
    if doc["kind"] == "model":
        what = f"{doc['label']}, " if doc["label"] else ""
        title = f"spectralpose: {what}{len(names)} poses, reference {names[s['reference']]}"
    else:
        title = f"spectralpose: {names[0]}"
    parts = [_HEAD.format(title=_e(title)), f"<h1>{_e(title)}</h1>"]
    parts.append(
        f"<p>{_e(doc['kind'])} · {len(names)} mesh{'es' if len(names) > 1 else ''} · "
        f"spectralpose {_e(doc['spectralpose'])} · {_e(doc['created'])}</p>"
    )
    rows: list[list[object]] = []
    orient = s.get("orientation") or []
    for i, inp in enumerate(doc["inputs"]):
        row: list[object] = [
            _e(inp["name"]) + (" (reference)" if i == s["reference"] and len(names) > 1 else ""),
            _e(inp["path"]),
            inp["n_vertices"],
            inp["n_faces"],
        ]
        if doc["kind"] == "model":
            row.append(_fmt(s["shape_dna_distance"][i], 3))
            row.append(_confidence_cell(s, i))
        if orient:
            o = orient[i]
            row.append(f"<b>{_e(o['up'])}</b> ({_e(o['rule'])}: {_e(o['detail'])})")
        rows.append(row)
    header = ["pose", "file", "vertices", "faces"]
    if doc["kind"] == "model":
        header.append("Shape-DNA distance to reference (relative)")
        header.append("map confidence (0–1; flagged below the threshold)")
    if orient:
        header.append("up in the pictures (rule: evidence)")
    parts += ["<h2>Inputs</h2>", _table(rows, header)]

    summary_rows: list[list[object]] = []
    if doc["kind"] == "model":
        summary_rows += [
            ["articulation signal", _e(s["signal"])],
            ["threshold (Otsu)", _fmt(s["threshold"])],
            ["rigid parts", s["n_parts"]],
            [
                "articulated share of the area (legend: “articulated”)",
                f"{100 * s['articulated_fraction']:.1f} %",
            ],
        ]
        seg = s.get("segmentation")
        if seg:
            summary_rows.append(
                [
                    "ground truth (Princeton segmentation)",
                    f"Rand index {seg['rand_index_mean']:.3f} over {seg['n_poses']} poses",
                ]
            )
    sk = s.get("skeleton")
    summary_rows.append(
        [
            "skeleton",
            "not built (see warnings)"
            if sk is None
            else f"{sk['n_nodes']} nodes, {sk['n_ends']} ends, {sk['n_branches']} branch "
            f"points, {sk['n_cycles']} cycles",
        ]
    )
    jn = s.get("joints")
    summary_rows.append(["joints", "–" if jn is None else f"{jn['n_joints']} ({_e(jn['method'])})"])
    timings = doc.get("timings") or {}
    if timings:
        summary_rows.append(["time", ", ".join(f"{_e(k)} {v:.1f} s" for k, v in timings.items())])
    parts += ["<h2>Summary</h2>", _table(summary_rows)]

    dna = doc["shape_dna"]
    n = dna["n"]
    parts.append("<h2>Shape-DNA (λ<sub>i</sub> / λ<sub>1</sub>, paper Table 1)</h2>")
    parts.append(
        _table(
            [
                [_e(nm), *(f"{v:.3f}" for v in row)]
                for nm, row in zip(names, dna["lambda1"], strict=True)
            ],
            ["pose", *(f"λ{i}" for i in range(n))],
        )
    )
    figs = doc["files"].get("figures", {})
    captions = [
        ("eigenfunctions", "Eigenfunctions on every pose (paper Fig. 2)"),
        (
            "curvature",
            "Minimum, maximum and range of the mean curvature over the poses (paper Fig. 4)",
        ),
        ("rigidity_residual", "Rigid-fit residual"),
        ("parts", "Rigid parts on the reference pose (paper Fig. 8)"),
        ("parts_poses", "Parts carried to every pose"),
        ("skeleton", "Skeleton and joints (paper Figs. 7 and 9)"),
    ]
    shown = [(k, c) for k, c in captions if k in figs and (out / figs[k]).is_file()]
    if shown:
        parts.append("<h2>Figures</h2>")
        for key, caption in shown:
            src = _e(figs[key])
            parts.append(
                f'<figure style="margin: 1em 0"><a href="{src}"><img src="{src}" '
                f'alt="{_e(caption)}" style="max-width: 100%"></a>'
                f"<figcaption>{_e(caption)}</figcaption></figure>"
            )
    if doc.get("failed_inputs"):
        parts.append("<h2>Files left out</h2><ul>")
        parts += [
            f"<li>{_e(f['path'])}: {_e(f['type'])}: {_e(f['message'])}</li>"
            for f in doc["failed_inputs"]
        ]
        parts.append("</ul>")
    if doc.get("warnings"):
        parts.append("<h2>Warnings</h2><ul>")
        parts += [f"<li>{_e(w)}</li>" for w in doc["warnings"]]
        parts.append("</ul>")
    links = _file_links(out, doc["files"])
    links = [x for x in links if not x.startswith("figures/panels/")]
    parts.append("<h2>Files</h2><ul>")
    parts += [f'<li><a href="{_e(x)}">{_e(x)}</a></li>' for x in links]
    parts.append("</ul>")
    p = doc["parameters"]
    parts.append(
        "<h2>Parameters</h2>"
        + _table([[_e(k), _e(v)] for k, v in p.items()])
        + "<p>Versions: "
        + _e(", ".join(f"{k} {v}" for k, v in doc["versions"].items()))
        + "</p>"
    )
    parts.append("</body></html>\n")
    return _write(out / "index.html", "\n".join(parts))


def _file_counts(batch: dict[str, Any]) -> str:
    """``"30 (28 analysed, 2 not analysed: 1 in failed items, 1 left out of partial items)"``."""
    text = f"{batch['n_meshes']} ({batch.get('n_analysed', 0)} analysed"
    if batch.get("n_reused_files"):
        text += f", {batch['n_reused_files']} taken from an earlier run"
    if batch.get("n_failed_files"):
        text += (
            f", {batch['n_failed_files']} not analysed: {batch.get('n_files_in_failed_items', 0)}"
            f" in failed items, {batch.get('n_files_left_out', 0)} left out of partial items"
        )
    return text + ")"


def write_batch_report(
    out: Path,
    batch: dict[str, Any],
    records: Sequence[dict[str, Any]],
    retrieval: dict[str, Any],
) -> Path:
    """``index.html`` of a batch folder: counts, retrieval scores, a row per item."""
    title = f"spectralpose batch: {Path(batch['folder']).name}"
    parts = [_HEAD.format(title=_e(title)), f"<h1>{_e(title)}</h1>"]
    parts.append(
        _table(
            [
                ["folder", _e(batch["folder"])],
                ["grouping", _e(batch["group_by"] or "each file alone")],
                [
                    "items",
                    f"{batch['n_items']} ({batch['n_ok']} ok, {batch['n_partial']} partial, "
                    f"{batch['n_failed']} failed, "
                    f"{batch['n_items'] - batch['n_computed']} taken from an earlier run)",
                ],
                ["mesh files", _file_counts(batch)],
                ["wall time", f"{batch['wall_seconds']:.1f} s"],
                ["throughput", f"{batch['meshes_per_minute']:.1f} meshes per minute"],
                ["executor", _e(batch["scheduler"] or f"{batch['jobs']} local process(es)")],
            ]
        )
    )
    scores = retrieval.get("scores")
    if scores:
        parts.append("<h2>Shape-DNA retrieval (leave one out)</h2>")
        parts.append(
            _table(
                [
                    [
                        _e(norm),
                        f"{s['nearest_neighbor']:.3f}",
                        f"{s['first_tier']:.3f}",
                        f"{s['second_tier']:.3f}",
                        s["n_items"],
                    ]
                    for norm, s in scores.items()
                ],
                ["normalization", "nearest neighbour", "first tier", "second tier", "shapes"],
            )
        )
    if retrieval.get("nearest"):
        parts.append("<details><summary>Nearest neighbour of every shape</summary>")
        parts.append(
            _table(
                [
                    [
                        _e(r["name"]),
                        _e(r["label"] or "–"),
                        _e(r["nearest"]),
                        _e(r["nearest_label"] or "–"),
                        f"{r['distance']:.4g}",
                    ]
                    for r in retrieval["nearest"]
                ],
                ["shape", "label", "nearest", "its label", "distance"],
            )
        )
        parts.append("</details>")
    rows = []
    for r in records:
        folder = out / r["folder"]
        link = (
            f'<a href="{_e(r["folder"])}/index.html">{_e(r["item"])}</a>'
            if r["status"] != "failed" and (folder / "index.html").is_file()
            else _e(r["item"])
        )
        thumb = ""
        for fig in ("parts_poses.png", "skeleton.png"):
            if r["status"] != "failed" and (folder / "figures" / fig).is_file():
                src = _e(f"{r['folder']}/figures/{fig}")
                thumb = f'<img src="{src}" alt="{_e(fig)}" style="max-height: 90px">'
                break
        err = r.get("error")
        problems = [f"{err['type']}: {err['message']}"] if err else []
        problems += [
            f"{Path(f['path']).name}: {f['type']}: {f['message']}"
            for f in r.get("failed_inputs", [])
        ]
        rows.append(
            [
                link,
                _e(r["status"]) + ("" if r["computed"] else " (earlier run)"),
                _e(r.get("label") or "–"),
                r["n_meshes"],
                f"{r['seconds']:.1f}",
                "<br>".join(_e(x) for x in problems),
                thumb,
            ]
        )
    parts.append("<h2>Items</h2>")
    parts.append(_table(rows, ["item", "status", "label", "meshes", "seconds", "error", ""]))
    files = [
        f
        for f in (
            "summary.jsonl",
            "batch.json",
            "retrieval.json",
            "shape_dna.csv",
            "shape_dna_distances.npz",
        )
        if (out / f).is_file() or f == "batch.json"
    ]
    parts.append("<h2>Files</h2><ul>")
    parts += [f'<li><a href="{_e(f)}">{_e(f)}</a></li>' for f in files]
    parts.append("</ul></body></html>\n")
    return _write(out / "index.html", "\n".join(parts))
