"""Pictures and page of a pose transfer (``spectralpose transfer``).

In ``figures/``, PNG:

* ``transfer_match.png``: the two skeletons side by side inside their translucent rest meshes,
  each matched limb pair in one colour on both, unmatched bones grey.
* ``transfer_poses.png``: one row per source pose, the source rig in the pose (left) and the
  target in the transferred pose (right).
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._files import save_atomic, write_text_atomic

__all__ = ["write_transfer_figures", "write_transfer_page"]

#: Height of a pose row (pixels at 100 dpi).
ROW_PX = 260


def _axes_mesh(ax: Any, v: np.ndarray, faces: np.ndarray, colour: tuple) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from .draw import MAX_DRAWN_FACES

    if faces.shape[0] > MAX_DRAWN_FACES:
        keep = np.random.default_rng(0).choice(faces.shape[0], MAX_DRAWN_FACES, replace=False)
        faces = faces[np.sort(keep)]
    ax.add_collection3d(Poly3DCollection(v[faces], facecolor=colour, edgecolor=(0, 0, 0, 0.02)))
    lo, hi = v.min(axis=0), v.max(axis=0)
    mid, r = 0.5 * (lo + hi), 0.5 * float((hi - lo).max())
    ax.set_xlim(mid[0] - r, mid[0] + r)
    ax.set_ylim(mid[1] - r, mid[1] + r)
    ax.set_zlim(mid[2] - r, mid[2] + r)
    ax.set_axis_off()


def _match_colours(match: Any) -> tuple[np.ndarray, np.ndarray]:
    """(Js, 4), (Jt, 4) RGBA per joint: one colour per matched chain pair, grey otherwise."""
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    grey = np.array([0.55, 0.55, 0.55, 1.0])
    cs = np.tile(grey, (len(match.source_names), 1))
    ct = np.tile(grey, (len(match.target_names), 1))
    for i, (a, b) in enumerate(match.chain_pairs):
        col = np.array(cmap(i % 10))
        cs[list(match.source_chains[int(a)])] = col
        ct[list(match.target_chains[int(b)])] = col
    return cs, ct


def write_transfer_figures(
    out: Path,
    source_rig: Any,
    target_rig: Any,
    match: Any,
    source_poses: Sequence[Any],
    target_poses: Sequence[Any],
    *,
    names: Sequence[str],
    up: str | tuple[str, str] = "z",
) -> dict[str, str]:
    """Write the two pictures (module docstring) into ``out/figures``; returns their paths
    relative to ``out``. ``up``: the vertical axis of both characters, or (source's,
    target's) when their files differ (an OBJ's +y, a TOSCA OFF's +z)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    from .report import _rolled

    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    ups = (up, up) if isinstance(up, str) else up
    cs, ct = _match_colours(match)
    fig = Figure(figsize=(12, 6), dpi=100, facecolor="white")
    FigureCanvasAgg(fig)
    for i, (rig, col, title) in enumerate(((source_rig, cs, "source"), (target_rig, ct, "target"))):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        v = _rolled(rig.rest_vertices, ups[i])
        _axes_mesh(ax, v, rig.faces, (0.6, 0.7, 0.9, 0.06))
        seg = np.stack(
            [_rolled(rig.joint_positions, ups[i]), _rolled(rig.bone_tails, ups[i])], axis=1
        )
        ax.add_collection3d(Line3DCollection(seg, colors=col, linewidths=3.0))
        ax.view_init(elev=10, azim=-60)
        ax.set_title(f"{title}: {rig.n_joints} joints", fontsize=11)
    match_png = figs / "transfer_match.png"
    save_atomic(lambda tmp: fig.savefig(tmp, dpi=100, facecolor="white"), match_png)
    n = len(names)
    fig = Figure(figsize=(8, max(1, n) * ROW_PX / 100), dpi=100, facecolor="white")
    FigureCanvasAgg(fig)
    for r, (name, ps, pt) in enumerate(zip(names, source_poses, target_poses, strict=True)):
        for c, (rig, pose, colour) in enumerate(
            ((source_rig, ps, (0.85, 0.55, 0.35, 0.9)), (target_rig, pt, (0.35, 0.55, 0.85, 0.9)))
        ):
            ax = fig.add_subplot(n, 2, 2 * r + c + 1, projection="3d")
            _axes_mesh(ax, _rolled(rig.deform(pose), ups[c]), rig.faces, colour)
            ax.view_init(elev=10, azim=-60)
            ax.set_title(f"{name}: {'source' if c == 0 else 'target'}", fontsize=9)
    poses_png = figs / "transfer_poses.png"
    save_atomic(lambda tmp: fig.savefig(tmp, dpi=100, facecolor="white"), poses_png)
    return {"match": "figures/transfer_match.png", "poses": "figures/transfer_poses.png"}


def write_transfer_page(out: Path, summary: dict[str, Any], figures: dict[str, str]) -> Path:
    """``out/index.html``: the matching (pairs, unmatched limbs, score), the pictures and the
    files."""
    m = summary["match"]
    rows = "".join(
        f"<tr><td>{html.escape(a)}</td><td>{html.escape(b)}</td><td>{c:.3f}</td></tr>"
        for a, b, c in zip(m["source_limbs"], m["target_limbs"], m["costs"], strict=True)
    )
    unmatched = html.escape(
        f"source: {', '.join(m['unmatched_source_limbs']) or 'none'}; "
        f"target: {', '.join(m['unmatched_target_limbs']) or 'none'}"
    )
    files = "".join(
        f'<li><a href="{html.escape(f)}">{html.escape(f)}</a></li>' for f in summary["poses"]
    )
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>spectralpose transfer</title>
<style>body{{font-family:sans-serif;margin:2em}}img{{max-width:100%}}
td,th{{padding:2px 10px;text-align:left}}</style></head><body>
<h1>Pose transfer</h1>
<p>{html.escape(summary["source"])} &rarr; {html.escape(summary["target"])}:
{summary["n_poses"]} poses; match score {m["score"]:.3f}.</p>
<h2>Joint matching</h2>
<p>Matched limbs share a colour on both skeletons; grey bones have no counterpart (they keep
their rest rotation). Unmatched limbs: {unmatched}.</p>
<img src="{html.escape(figures["match"])}" alt="matched skeletons">
<table><tr><th>source limb</th><th>target limb</th><th>cost</th></tr>{rows}</table>
<h2>Poses</h2>
<img src="{html.escape(figures["poses"])}" alt="source and target in every pose">
<h2>Files</h2><ul><li><a href="transfer.glb">transfer.glb</a> (the target rig animated,
one key pose per second)</li>{files}<li><a href="transfer.json">transfer.json</a></li></ul>
</body></html>
"""
    path = out / "index.html"
    write_text_atomic(path, page)
    return path
