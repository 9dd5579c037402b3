"""`spectralpose transfer` on procedural quadrupeds of two builds (fast)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from spectralpose import cli
from spectralpose.mesh.io import load_mesh, save_mesh
from spectralpose.rig import read_glb
from spectralpose.samples import FigureProportions, articulated_figure, figure_poses

#: Small spectra (as in test_rig_cli).
FAST_ARGS = ["--k", "20", "--n-dna", "8", "--k-smooth", "30", "--jobs", "1", "-q"]


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> tuple[list[str], str]:
    folder = tmp_path_factory.mktemp("transfer")
    sources = []
    for i, fig in enumerate(figure_poses(3, kind="quadruped", seed=0)):
        sources.append(str(folder / f"pose{i}.obj"))
        save_mesh(sources[-1], fig.mesh)
    other = FigureProportions(body=1.2, limbs=1.25, neck=0.8, girth=1.15)
    target = str(folder / "other.ply")
    save_mesh(target, articulated_figure(seed=7, proportions=other).mesh)
    return sources, target


@pytest.fixture(scope="module")
def out(files, tmp_path_factory) -> Path:
    sources, target = files
    out = tmp_path_factory.mktemp("t") / "out"
    code = cli.main(
        ["transfer", "--source", *sources, "--target", target, "-o", str(out)] + FAST_ARGS
    )
    assert code == 0
    return out


def test_cli_transfer_writes_poses_glb_json_and_report(out, files):
    doc = json.loads((out / "transfer.json").read_text())
    assert doc["n_poses"] == 3 and len(doc["poses"]) == 3
    target = load_mesh(files[1])
    for name in doc["poses"]:
        assert name.endswith(".ply")  # the target's own format
        posed = load_mesh(out / name)
        assert posed.n_vertices == target.n_vertices
        assert np.array_equal(posed.faces, target.faces)
    # the rest pose goes to the target's rest pose (to the rig's round-off)
    np.testing.assert_allclose(
        load_mesh(out / doc["poses"][0]).vertices, target.vertices, atol=1e-3
    )
    m = doc["match"]
    assert len(m["source_limbs"]) >= 4 and 0 < m["score"] <= 1
    glb = read_glb(out / "transfer.glb")
    assert glb is not None
    page = (out / "index.html").read_text()
    assert "Joint matching" in page and "transfer_match.png" in page
    for f in ("figures/transfer_match.png", "figures/transfer_poses.png"):
        assert (out / f).stat().st_size > 10_000


def test_cli_transfer_refuses_one_source_pose(files, tmp_path, capsys):
    sources, target = files
    code = cli.main(["transfer", "--source", sources[0], "--target", target, "-o", str(tmp_path)])
    assert code == 2
    assert "at least 2" in capsys.readouterr().err
