"""What a reader of a result folder sees: labels inside the pictures, a colour bar or legend on
every colour map, the per-pose figure wrapped to at most 2,000 px, one definition of the shares
(legend text = ``result.json`` = report = Python attribute), the up axis and its rule printed."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.image import imread
from matplotlib.text import Text

from spectralpose.mesh.io import save_mesh
from spectralpose.pipeline import BatchParameters, analyze_files
from spectralpose.pose.analysis import PoseAnalysis
from spectralpose.samples import figure_poses
from spectralpose.viz.report import MAX_WIDTH_PX

#: Coarse poses (~2.4k vertices), five of them so that the per-pose figure needs two rows.
RESOLUTION, N_POSES = 26, 5
#: A text may overhang the figure by this many pixels (Agg's antialiasing of the glyphs).
OVERHANG_PX = 1.0


class _Recorder:
    """Wraps ``Figure.savefig``: before each save, the visible texts of the figure, those
    outside it, and whether a mesh picture in it carries a colour bar or a legend."""

    def __init__(self) -> None:
        self.texts: dict[str, list[str]] = {}
        self.outside: list[str] = []
        self.unexplained: list[str] = []

    def wrap(self, original):
        rec = self

        def savefig(fig: Figure, fname, *args, **kwargs):
            name = re.sub(r"^\.(.*)\.[0-9a-f]{8}\.tmp\.png$", r"\1.png", Path(str(fname)).name)
            fig.canvas.draw()
            renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
            w, h = fig.bbox.width, fig.bbox.height
            rec.texts[name] = [
                t.get_text() for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()
            ]
            # what is drawn: the figure's texts and legends, and each axes with the tick labels
            # and axis labels it draws (ticks outside the view are not drawn, nor counted)
            drawn = [(repr(t.get_text()), t.get_window_extent(renderer)) for t in fig.texts]
            drawn += [
                (f"legend {i}", lg.get_window_extent(renderer)) for i, lg in enumerate(fig.legends)
            ]
            drawn += [
                (f"axes {i} ({ax.get_ylabel() or ax.get_xlabel() or 'no label'})", bb)
                for i, ax in enumerate(fig.axes)
                if (bb := ax.get_tightbbox(renderer)) is not None
            ]
            o = OVERHANG_PX
            for what, bb in drawn:
                if bb.x0 < -o or bb.y0 < -o or bb.x1 > w + o or bb.y1 > h + o:
                    rec.outside.append(f"{name}: {what} at {np.round(bb.bounds, 1)} in {w}x{h}")
            meshes = any(isinstance(c, PolyCollection) for ax in fig.axes for c in ax.collections)
            keyed = bool(fig.legends) or any(hasattr(ax, "_colorbar") for ax in fig.axes)
            if meshes and not keyed and "skeleton" not in name:
                rec.unexplained.append(name)
            return original(fig, fname, *args, **kwargs)

        return savefig


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    folder = tmp_path_factory.mktemp("poses")
    paths = []
    for i, fig in enumerate(figure_poses(N_POSES, kind="quadruped", seed=0, resolution=RESOLUTION)):
        paths.append(folder / f"pose{i}.off")  # OFF: no format convention, the legs decide
        save_mesh(paths[-1], fig.mesh)
    out = tmp_path_factory.mktemp("result") / "out"
    rec = _Recorder()
    mp = pytest.MonkeyPatch()
    mp.setattr(Figure, "savefig", rec.wrap(Figure.savefig))
    try:
        doc = analyze_files(paths, out, parameters=BatchParameters(k_smooth=30))
    finally:
        mp.undo()
    return out, doc, rec


def test_no_text_outside_its_figure(result):
    _, _, rec = result
    assert rec.texts, "no figure was recorded"
    assert rec.outside == []


def test_every_colour_map_has_a_colour_bar_or_a_legend(result):
    _, _, rec = result
    assert rec.unexplained == []


def test_per_pose_figure_wraps_under_the_width_limit(result):
    out, doc, _ = result
    files = doc["files"]["figures"]
    for key in ("parts_poses", "eigenfunctions", "curvature", "parts", "skeleton"):
        img = imread(out / files[key])
        assert img.shape[1] <= MAX_WIDTH_PX, (key, img.shape)
    panel = imread(out / files[f"panel_{doc['shape_dna']['names'][0]}_phi3"])
    poses = imread(out / files["parts_poses"])
    assert poses.shape[0] > 2 * 0.8 * panel.shape[0]  # five poses: two rows at least


def test_legend_text_agrees_with_result_json_report_and_python(result):
    out, doc, rec = result
    s = doc["summary"]
    legend = [t for t in rec.texts["parts.png"] if re.match(r"(articulated|part \d+)  ", t)]
    want = [f"articulated  {100 * s['articulated_fraction']:.1f} %"] + [
        f"part {k}  {100 * f:.1f} %" for k, f in enumerate(s["part_area_fractions"])
    ]
    assert legend == want
    assert "share of the area" in rec.texts["parts.png"]
    # the shares are of the area: they sum to one, and differ from the vertex share
    assert s["articulated_fraction"] + sum(s["part_area_fractions"]) == pytest.approx(1.0)
    assert s["articulated_vertex_fraction"] != pytest.approx(s["articulated_fraction"], abs=1e-4)
    html = (out / "index.html").read_text(encoding="utf-8")
    assert f"{100 * s['articulated_fraction']:.1f} %" in html
    assert "share of the area" in html
    analysis = PoseAnalysis.load(out / "analysis.npz")
    assert analysis.articulated_area_fraction == pytest.approx(s["articulated_fraction"])
    assert np.allclose(analysis.part_area_fractions, s["part_area_fractions"])
    assert float(analysis.articulated.mean()) == pytest.approx(s["articulated_vertex_fraction"])


def test_up_axis_and_rule_are_in_result_json_and_report(result):
    out, doc, _ = result
    orientation = doc["summary"]["orientation"]
    assert [o["name"] for o in orientation] == doc["shape_dna"]["names"]
    # the procedural quadruped stands on four legs along +z (samples are z up)
    assert {(o["up"], o["rule"]) for o in orientation} == {("+z", "four legs")}
    on_disk = json.loads((out / "result.json").read_text())
    assert on_disk["summary"]["orientation"] == orientation
    html = (out / "index.html").read_text(encoding="utf-8")
    assert "up in the pictures" in html and "<b>+z</b> (four legs:" in html
