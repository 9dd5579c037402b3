"""Pictures and page of a rig (``spectralpose rig``, the batch's rig stage).

In ``figures/``, all PNG and at most :data:`MAX_WIDTH_PX` wide:

* ``rig_skeleton.png``: the rig's bones (joint to bone end, green; joints black, the root red)
  inside the translucent rest mesh, two views.
* ``rig_weights.png``: one panel per bone, the rest mesh coloured by that bone's skin weight
  (linear, 0 to 1, colour bar per panel), a grid.
* ``rig_error.png``: one row per input pose, the rig deformed into its fitted pose coloured by
  the reconstruction error (% of the rest bounding-box diagonal; one linear scale for all
  poses, from 0 to the 99th percentile of all errors).
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._files import save_atomic, write_text_atomic

__all__ = ["MAX_WIDTH_PX", "write_rig_figures", "write_rig_page"]

#: Widest picture (pixels).
MAX_WIDTH_PX = 2000
#: Panel height of a weight picture (pixels).
WEIGHT_PANEL_PX = 150
#: Panel height of an error row (pixels).
ERROR_PANEL_PX = 220


def _draw_bones(rig: Any, path: Path, *, up: str) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    from .draw import MAX_DRAWN_FACES
    from .report import _rolled

    v = _rolled(rig.rest_vertices, up)
    c, tails = _rolled(rig.joint_positions, up), _rolled(rig.bone_tails, up)
    faces = rig.faces
    if faces.shape[0] > MAX_DRAWN_FACES:
        keep = np.random.default_rng(0).choice(faces.shape[0], MAX_DRAWN_FACES, replace=False)
        faces = faces[np.sort(keep)]
    fig = Figure(figsize=(12, 6), dpi=100, facecolor="white")
    FigureCanvasAgg(fig)
    lo, hi = v.min(axis=0), v.max(axis=0)
    mid, r = 0.5 * (lo + hi), 0.5 * float((hi - lo).max())
    for i, azim in enumerate((-90.0, 0.0)):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        ax.add_collection3d(
            Poly3DCollection(v[faces], facecolor=(0.6, 0.7, 0.9, 0.06), edgecolor=(0, 0, 0, 0.015))
        )
        ax.add_collection3d(
            Line3DCollection(np.stack([c, tails], axis=1), colors="tab:green", linewidths=2.0)
        )
        ax.scatter(*c.T, color="black", s=14, depthshade=False)
        root = c[rig.parents < 0]
        ax.scatter(*root.T, color="tab:red", s=60, depthshade=False)
        ax.set_xlim(mid[0] - r, mid[0] + r)
        ax.set_ylim(mid[1] - r, mid[1] + r)
        ax.set_zlim(mid[2] - r, mid[2] + r)
        ax.view_init(elev=10.0, azim=azim)
        ax.set_axis_off()
    fig.suptitle(f"rig: {rig.n_joints} joints (root red), bones green", fontsize=13)
    return save_atomic(lambda tmp: fig.savefig(tmp, dpi=100, facecolor="white"), path)


def write_rig_figures(
    out: Path,
    rig: Any,
    poses: Sequence[Any],
    errors: np.ndarray,
    *,
    names: Sequence[str],
    up: str = "z",
) -> dict[str, str]:
    """Write the three rig pictures (module docstring) into ``out/figures``; returns key ->
    path relative to ``out``. ``errors`` is (P, n), fractions of the diagonal."""
    from ..mesh.gate import Mesh
    from .render import render_scalar
    from .report import _compose

    fig_dir = out / "figures"
    panels = fig_dir / "panels"
    panels.mkdir(parents=True, exist_ok=True)
    figs = {"rig_skeleton": "figures/rig_skeleton.png"}
    _draw_bones(rig, out / figs["rig_skeleton"], up=up)

    rest = Mesh(rig.rest_vertices, rig.faces)
    w = rig.weights.tocsc()
    cells: list[Path] = []
    for j, name in enumerate(rig.joint_names):
        col = np.asarray(w[:, j].toarray()).ravel()
        cells.append(
            render_scalar(
                rest,
                col,
                panels / f"rig_weight_{j:03d}.png",
                colormap="viridis",
                views=("front",),
                title=name,
                equalize=False,
                vmin=0.0,
                vmax=1.0,
                label="weight",
                up=up,  # type: ignore[arg-type]
                size=WEIGHT_PANEL_PX,
            )
        )
    from matplotlib.image import imread

    cell_w = max(imread(p).shape[1] for p in cells)
    n_cols = max(1, min(len(cells), (MAX_WIDTH_PX - 40) // cell_w))
    grid = [cells[i : i + n_cols] for i in range(0, len(cells), n_cols)]
    figs["rig_weights"] = "figures/rig_weights.png"
    _compose(grid, out / figs["rig_weights"], title="skin weight of each bone", crop=True)

    pct = 100.0 * np.asarray(errors)
    vmax = max(float(np.quantile(pct, 0.99)), 1e-6)
    rows: list[list[Path | None]] = []
    titles = []
    for p, pose in enumerate(poses):
        posed = Mesh(rig.deform(pose), rig.faces)
        rows.append(
            [
                render_scalar(
                    posed,
                    np.minimum(pct[p], vmax),
                    panels / f"rig_error_{p:03d}.png",
                    colormap="magma_r",
                    views=("front", "side"),
                    equalize=False,
                    vmin=0.0,
                    vmax=vmax,
                    label="% of diagonal",
                    up=up,  # type: ignore[arg-type]
                    size=ERROR_PANEL_PX,
                )
            ]
        )
        titles.append(f"{names[p]}\nmean {pct[p].mean():.2f} %")
    figs["rig_error"] = "figures/rig_error.png"
    _compose(
        rows,
        out / figs["rig_error"],
        title="reconstruction error: rig fitted to each pose vs the pose's surface",
        row_titles=titles,
        crop=True,
    )
    return figs


def write_rig_page(out: Path, summary: dict[str, Any], figures: dict[str, str]) -> Path:
    """``out/rig.html``: the rig's figures, its error table and links to its files."""
    e = summary["reconstruction"]
    rows = "\n".join(
        f"<tr><td>{html.escape(r['name'])}</td><td>{r['frame']}</td>"
        f"<td>{100 * r['mean']:.2f}</td><td>{100 * r['p95']:.2f}</td>"
        f"<td>{100 * r['max']:.2f}</td></tr>"
        for r in e["per_pose"]
    )
    imgs = "\n".join(
        f'<p><img src="{html.escape(p)}" alt="{html.escape(k)}" style="max-width:100%"></p>'
        for k, p in figures.items()
    )
    text = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>rig</title></head><body>
<h1>Rig learnt from the poses</h1>
<p>{summary["n_joints"]} joints, weights "{html.escape(summary["method"])}", at most
{summary["max_influences"]} influences per vertex. Files:
<a href="rig.glb">rig.glb</a> (glTF 2.0: mesh, skin, the poses as key frames at
{summary["animation"]["fps"]:g} fps), <a href="rig.bvh">rig.bvh</a>,
<a href="rig.json">rig.json</a>.</p>
<h2>Reconstruction error</h2>
<p>{html.escape(e["measure"])}: mean {100 * e["mean"]:.2f} %, 95th percentile
{100 * e["p95"]:.2f} %.</p>
<table border="1" cellspacing="0" cellpadding="4" style="border-collapse: collapse">
<tr><th>pose</th><th>frame</th><th>mean %</th><th>p95 %</th><th>max %</th></tr>
{rows}
</table>
<h2>Pictures</h2>
{imgs}
</body></html>
"""
    return write_text_atomic(out / "rig.html", text)
