"""spectralpose.viz.orientation: the rules on procedural figures, the sharing over a model's poses,
the errors; and spectralpose.render drawing a negative up the right way round."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread

from spectralpose.mesh import Mesh
from spectralpose.samples import figure_poses
from spectralpose.viz.orientation import detect_up, detect_ups
from spectralpose.viz.render import SIDE_PX, render_scalar

RESOLUTION = 26


@pytest.fixture(scope="module")
def quadruped() -> Mesh:
    return figure_poses(1, kind="quadruped", seed=0, resolution=RESOLUTION)[0].mesh


@pytest.fixture(scope="module")
def humanoid() -> Mesh:
    return figure_poses(1, kind="humanoid", seed=1, resolution=RESOLUTION)[0].mesh


def _turned(mesh: Mesh, rows: np.ndarray) -> Mesh:
    """The mesh under the proper rotation ``v -> rows @ v`` (faces unchanged)."""
    assert np.isclose(np.linalg.det(rows), 1.0)
    return Mesh.from_arrays(mesh.vertices @ rows.T, mesh.faces)


#: z up -> y up (a quarter turn about x), and z up -> -z up (a half turn about x).
Z_TO_Y = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
Z_TO_MINUS_Z = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])


def test_four_legs_find_up_and_its_sign(quadruped):
    d = detect_up(quadruped)
    assert (d.up, d.rule) == ("+z", "four legs")
    assert (d.axis, d.sign) == ("z", 1)
    assert "4 separate pieces" in d.detail or "separate pieces" in d.detail
    assert detect_up(_turned(quadruped, Z_TO_Y)).up == "+y"
    flipped = detect_up(_turned(quadruped, Z_TO_MINUS_Z))
    assert (flipped.up, flipped.rule) == ("-z", "four legs")


def test_a_standing_biped_falls_to_the_longest_axis(humanoid):
    d = detect_up(humanoid)
    assert (d.up, d.rule) == ("+z", "longest axis")
    assert detect_up(_turned(humanoid, Z_TO_Y)).up == "+y"


def test_obj_files_follow_the_format_convention(quadruped, tmp_path):
    d = detect_up(quadruped, path=tmp_path / "pose.OBJ")
    assert (d.up, d.rule) == ("+y", "format convention")
    assert detect_up(quadruped, path="pose.off").rule == "four legs"  # OFF: no convention
    assert detect_up(quadruped, path="pose.ply").rule == "four legs"


def test_a_model_shares_its_four_legs_evidence(quadruped, humanoid):
    ds = detect_ups([quadruped, humanoid])  # the second "pose" shows no legs of its own
    assert [d.up for d in ds] == ["+z", "+z"]
    assert ds[1].rule == "four legs" and "pose 0" in ds[1].detail
    # evidence that disagrees is not shared: each pose keeps its own decision
    ds = detect_ups([quadruped, _turned(quadruped, Z_TO_Y), humanoid])
    assert [d.up for d in ds] == ["+z", "+y", "+z"]
    assert ds[2].rule == "longest axis"
    # the format convention is never overridden
    ds = detect_ups([quadruped, humanoid], paths=["a.off", "b.obj"])
    assert [(d.up, d.rule) for d in ds] == [("+z", "four legs"), ("+y", "format convention")]


def test_decision_to_json(quadruped):
    j = detect_up(quadruped).to_json()
    assert j["up"] == "+z" and j["rule"] == "four legs" and isinstance(j["detail"], str)


def test_errors(quadruped):
    with pytest.raises(TypeError, match=r"mesh: expected a Mesh \(got ndarray\)"):
        detect_up(quadruped.vertices)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"meshes\[1\]: expected a Mesh \(got str\)"):
        detect_ups([quadruped, "b.off"])  # type: ignore[list-item]
    with pytest.raises(ValueError, match=r"paths: one path per mesh expected \(got 1 for 2"):
        detect_ups([quadruped, quadruped], paths=["a.off"])


def test_render_draws_a_negative_up_upside_up(quadruped, tmp_path):
    """The mesh turned upside down, drawn with up="-z", looks like the original with "+z":
    height coloured (warm on top) and its top rows warm in both pictures."""
    flipped = _turned(quadruped, Z_TO_MINUS_Z)
    a = imread(
        render_scalar(
            quadruped,
            quadruped.vertices[:, 2],
            tmp_path / "a.png",
            views=("front",),
            up="z",
            size=120,
            equalize=False,
        )
    )
    b = imread(
        render_scalar(
            flipped,
            -flipped.vertices[:, 2],
            tmp_path / "b.png",
            views=("front",),
            up="-z",
            size=120,
            equalize=False,
        )
    )
    for img in (a, b):
        rgb = img[:, : img.shape[1] - SIDE_PX, :3]  # the panel, without the colour bar strip
        ink = np.any(rgb < 0.95, axis=2)
        rows = np.flatnonzero(ink.any(axis=1))
        top, bottom = rows[: len(rows) // 4], rows[-(len(rows) // 4) :]
        warmth = rgb[..., 0] - rgb[..., 2]
        warm_top = float(warmth[top][ink[top]].mean())
        warm_bottom = float(warmth[bottom][ink[bottom]].mean())
        assert warm_top > 0.1 and warm_bottom < -0.1, (warm_top, warm_bottom)
    with pytest.raises(ValueError, match="up: unknown axis '\\+w'"):
        render_scalar(quadruped, quadruped.vertices[:, 2], tmp_path / "c.png", up="+w")  # type: ignore[arg-type]
