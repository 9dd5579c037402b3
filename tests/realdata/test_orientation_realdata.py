"""The up axis detected for every development family against a table judged by eye.

The table was built by looking at each mesh drawn with x, y and z up (front and side views) and
writing down the direction in which a person sees it the right way up: standing on its feet,
sitting, a face looking ahead. It is kept here, never in the library (the library has one set of
rules: :mod:`spectralpose.viz.orientation`). Left out, because they have no up a person agrees on:
SHREC 2007's octopuses (121-125; their tentacles spread every way), pliers (201-205) and hands
(181-185; a hand lies or is raised). CraGL's cube and cylinder are bars lying down: y or z up
are both right (their rig bends them in the x-y and x-z planes), x (the bar on its end) is not.

The detection runs as the batch runs it: :func:`~spectralpose.viz.orientation.detect_ups` over the
files of one item (a model's poses; a SHREC 2007 class), each file's suffix given.
"""

from __future__ import annotations

import warnings

import pytest

from spectralpose.mesh.io import load_mesh
from spectralpose.viz.orientation import detect_ups
from spectralpose.viz.render import render_parts
from tests.conftest import require_data

#: Direction (or accepted directions) in which each family stands, by eye.
SHREC = "psb_shrec07/off"
TABLE: dict[str, dict[str, str | set[str]]] = {
    "sumner-horse": {
        f"sumner_deftransfer/horse-poses/horse-{p}.obj": "+y"
        for p in [f"{i:02d}" for i in range(1, 11)] + ["reference"]
    },
    "sumner-cat": {
        f"sumner_deftransfer/cat-poses/cat-{p}.obj": "+y"
        for p in [f"{i:02d}" for i in range(1, 10)] + ["reference"]
    },
    "tosca-cat": {f"tosca/cat/cat{i}.off": "+z" for i in range(6)},
    "tosca-centaur": {f"tosca/centaur/centaur{i}.off": "+z" for i in range(6)},
    "tosca-horse": {f"tosca/horse/horse{i}.off": "+z" for i in (0, 5, 7, 10, 14, 15)},
    # victoria2 lies on the floor (on her side, head on her arm): +z, not her long axis
    "tosca-victoria": {f"tosca/victoria/victoria{i}.off": "+z" for i in (0, 1, 2, 4)},
    "cragl-cheburashka": {"cragl_skinning/cheburashka/cheburashka.obj": "+y"}
    | {f"cragl_skinning/cheburashka/poses/cheburashka-0{i}.obj": "+y" for i in range(1, 7)},
    "cragl-cube": {"cragl_skinning/cube/cube.obj": {"+y", "+z"}}
    | {f"cragl_skinning/cube/poses/cube-{i}.obj": {"+y", "+z"} for i in range(1, 5)},
    "cragl-cylinder": {"cragl_skinning/cylinder/cylinder.obj": {"+y", "+z"}}
    | {f"cragl_skinning/cylinder/poses/cylinder-{i}.obj": {"+y", "+z"} for i in range(1, 5)},
    "sumner-face": {f"cragl_skinning/face-poses/face-{i}.obj": "+y" for i in range(1, 5)},
    # humans standing: 1, 7, 8, 9 along +z, the others along +y
    "shrec07-human": {
        f"{SHREC}/{i}.off": "+z" if i in (1, 7, 8, 9) else "+y" for i in range(1, 11)
    },
    "shrec07-teddy": {f"{SHREC}/{i}.off": "+y" for i in range(161, 166)},  # sitting
}
#: Files the rules get wrong, with the reason; the test checks they are still wrong, so that
#: this list (and the closing notes) stay true. victoria2 lies along x on the floor: only her
#: model's other poses (or a floor) would say so, and the longest-axis rule stands her up.
KNOWN_MISSES = {"tosca/victoria/victoria2.off": "+x"}


@pytest.mark.realdata
@pytest.mark.parametrize("family", sorted(TABLE))
def test_detected_up_matches_the_table(family, tmp_path):
    root = require_data(*TABLE[family])
    files = sorted(TABLE[family])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # several components etc.: not what is tested here
        meshes = [load_mesh(root / f) for f in files]
    decisions = detect_ups(meshes, paths=[root / f for f in files])
    wrong = []
    for f, d in zip(files, decisions, strict=True):
        want = TABLE[family][f]
        ok = d.up in want if isinstance(want, set) else d.up == want
        if f in KNOWN_MISSES:
            assert d.up == KNOWN_MISSES[f], f"{f} is now {d.up} ({d.rule}): update KNOWN_MISSES"
            continue
        if not ok:
            wrong.append(f"{f}: {d.up} by {d.rule} ({d.detail}), table {want}")
    print(
        f"{family}: "
        + ", ".join(
            f"{f.rsplit('/', 1)[1]} {d.up} ({d.rule})"
            for f, d in zip(files, decisions, strict=True)
        )
    )
    assert wrong == []
    # the reference of the family, drawn the way up it was detected (a picture to look at)
    out = render_parts(
        meshes[0],
        (meshes[0].vertices[:, 0] > meshes[0].vertices[:, 0].mean()).astype(int),
        tmp_path / f"{family}.png",
        views=("front", "side"),
        up=decisions[0].up,  # type: ignore[arg-type]
        size=160,
    )
    assert out.stat().st_size > 0


@pytest.mark.realdata
@pytest.mark.parametrize("family", ["sumner-horse", "sumner-cat"])
def test_four_legs_alone_agrees_with_the_obj_convention(family):
    """Without the file suffix (as if the OBJ poses were OFF), the physical rule finds the same
    +y on every Sumner quadruped pose, galloping and lying ones included."""
    root = require_data(*TABLE[family])
    meshes = [load_mesh(root / f) for f in sorted(TABLE[family])]
    decisions = detect_ups(meshes)
    assert {(d.up, d.rule) for d in decisions} == {("+y", "four legs")}
