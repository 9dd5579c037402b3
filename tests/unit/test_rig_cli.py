"""`spectralpose rig` and the batch's rig stage, on the procedural quadruped (fast)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from spectralpose import cli
from spectralpose.batch import BatchParameters, run_batch
from spectralpose.errors import RigError
from spectralpose.mesh.io import save_mesh
from spectralpose.pipeline import rig as rig_pipeline
from spectralpose.rig import read_glb
from spectralpose.samples import figure_poses
from spectralpose.viz.rig import MAX_WIDTH_PX

#: Small spectra: the analysis of three 1.4k-vertex poses takes a few seconds.
FAST_ARGS = ["--k", "20", "--n-dna", "8", "--k-smooth", "30", "--jobs", "1", "-q"]


@pytest.fixture(scope="module")
def poses(tmp_path_factory) -> list[str]:
    folder = tmp_path_factory.mktemp("quadruped")
    paths = []
    for i, fig in enumerate(figure_poses(3, kind="quadruped", seed=0)):
        paths.append(str(folder / f"pose{i}.obj"))
        save_mesh(paths[-1], fig.mesh)
    return paths


@pytest.fixture(scope="module")
def rig_out(poses, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("rig") / "out"
    assert cli.main(["rig", *poses, "-o", str(out), *FAST_ARGS]) == 0
    return out


def test_cli_rig_writes_glb_bvh_json_and_report(rig_out):
    for name in ("rig.glb", "rig.bvh", "rig.json", "rig.html", "index.html"):
        assert (rig_out / name).is_file(), name
    doc = json.loads((rig_out / "rig.json").read_text())
    nj = doc["n_joints"]
    assert nj >= 5 and len(doc["parents"]) == nj and doc["parents"].count(-1) == 1
    assert len(doc["poses"]) == 3 and doc["max_influences"] <= 4
    # the unregistered poses are reproduced: measured mean 0.09 %, p95 0.39 % of the diagonal
    rec = doc["reconstruction"]
    assert rec["mean"] < 0.005 and rec["p95"] < 0.015
    assert [r["frame"] for r in rec["per_pose"]] == [0, 30, 60]
    gltf, _ = read_glb(rig_out / "rig.glb")
    assert len(gltf["skins"][0]["joints"]) == nj
    (anim,) = gltf["animations"]
    assert len(anim["channels"]) == nj + 1  # a rotation per joint + the root's translation
    assert "HIERARCHY" in (rig_out / "rig.bvh").read_text().split("\n", 1)[0]


def test_cli_rig_pictures_fit_the_width(rig_out):
    from matplotlib.image import imread

    doc = json.loads((rig_out / "rig.json").read_text())
    figs = doc["files"]["figures"]
    assert set(figs) == {"rig_skeleton", "rig_weights", "rig_error"}
    for rel in figs.values():
        image = imread(rig_out / rel)
        assert image.shape[1] <= MAX_WIDTH_PX and image.shape[0] > 100
    html = (rig_out / "index.html").read_text()
    assert all(rel in html for rel in figs.values())


def test_cli_rig_json_output(poses, tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["rig", *poses[:2], "-o", str(out), "--json", "--no-figures", *FAST_ARGS]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["files"]["glb"] == "rig.glb" and "figures" not in doc["files"]
    assert not (out / "rig.html").exists() and (out / "rig.glb").is_file()


def test_cli_rig_usage_errors(poses, tmp_path, capsys):
    assert cli.main(["rig", poses[0], "-o", str(tmp_path / "a")]) == 2
    assert "at least 2 poses" in capsys.readouterr().err
    assert cli.main(["rig", poses[0], str(tmp_path / "nope.obj"), "-o", str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err
    assert cli.main(["rig", *poses, "-o", str(tmp_path / "b"), "--reference", "7"]) == 2


def test_rig_files_needs_two_poses(poses, tmp_path):
    with pytest.raises(ValueError, match="paths: a rig learnt from poses needs at least 2"):
        rig_pipeline.rig_files(poses[:1], tmp_path)


def _batch_input(folder: Path) -> None:
    (folder / "quadruped").mkdir(parents=True)
    for i, fig in enumerate(figure_poses(3, kind="quadruped", seed=0)):
        save_mesh(folder / "quadruped" / f"pose{i}.obj", fig.mesh)


FAST = BatchParameters(k=20, n_dna=8, k_smooth=30, figures=False)


def test_batch_writes_a_rig_per_model(tmp_path):
    _batch_input(tmp_path / "in")
    res = run_batch(tmp_path / "in", tmp_path / "out", parameters=FAST, group_by="folder")
    (rec,) = res.records
    assert rec["status"] == "ok", rec
    item = tmp_path / "out" / rec["folder"]
    assert (item / "rig.glb").is_file() and (item / "rig.bvh").is_file()
    doc = json.loads((item / "result.json").read_text())
    assert doc["files"]["rig"]["glb"] == "rig.glb"
    assert doc["summary"]["rig"]["reconstruction"]["mean"] < 0.005
    # --no-rig (BatchParameters.rig False): none
    off = run_batch(
        tmp_path / "in",
        tmp_path / "off",
        parameters=BatchParameters(k=20, n_dna=8, k_smooth=30, figures=False, rig=False),
        group_by="folder",
    )
    assert not (tmp_path / "off" / off.records[0]["folder"] / "rig.glb").exists()


def test_batch_rig_failure_makes_the_item_partial(tmp_path, monkeypatch):
    def broken(out, *args, **kwargs):
        (out / "rig.glb").write_bytes(b"half")  # a half-written file must not survive
        raise RigError("rig: injected failure")

    monkeypatch.setattr(rig_pipeline, "rig_stage", broken)
    _batch_input(tmp_path / "in")
    res = run_batch(tmp_path / "in", tmp_path / "out", parameters=FAST, group_by="folder")
    (rec,) = res.records
    assert rec["status"] == "partial"
    assert rec["error"] == {"type": "RigError", "message": "rig: injected failure", "stage": "rig"}
    item = tmp_path / "out" / rec["folder"]
    assert not (item / "rig.glb").exists()
    for kept in ("result.json", "analysis.npz", "skeleton.npz", "joints.npz", "bones.npy"):
        assert (item / kept).is_file(), kept
    doc = json.loads((item / "result.json").read_text())
    assert doc["summary"]["rig"] == {
        "failure": {"type": "RigError", "message": rec["error"]["message"]}
    }
    assert any("rig: not built" in w for w in doc["warnings"])
    assert np.isfinite(doc["summary"]["articulated_fraction"])


def test_batch_segmentation_score_uses_the_rig_bones(tmp_path):
    """With ground truth (the procedural figure's bones as Princeton face labels), the item's
    Rand index is the rig's bones' one; the rigid parts' score is kept beside it."""
    from spectralpose.pipeline import analyze_files

    paths, segs = [], []
    for i, fig in enumerate(figure_poses(3, kind="quadruped", seed=0)):
        paths.append(str(tmp_path / f"pose{i}.obj"))
        save_mesh(paths[-1], fig.mesh)
        seg = tmp_path / f"pose{i}.seg"
        np.savetxt(seg, fig.bone_of_vertex[fig.mesh.faces[:, 0]], fmt="%d")
        segs.append([str(seg)])
    doc = analyze_files(paths, tmp_path / "out", parameters=FAST, segmentations=segs)
    s = doc["summary"]
    bones, parts = s["segmentation"], s["segmentation_parts"]
    assert "rig's bones" in bones["metric"] and "rigid parts" in parts["metric"]
    assert bones == s["rig"]["segmentation"] and bones["n_poses"] == 3
    print(
        f"\nRand index: bones {bones['rand_index_mean']:.3f}, parts {parts['rand_index_mean']:.3f}"
    )
    # measured: bones 0.810, parts 0.504
    assert bones["rand_index_mean"] >= 0.75 and bones["rand_index_mean"] > parts["rand_index_mean"]


def test_batch_skips_the_rig_of_a_handle_only(tmp_path):
    """A torus (genus 1) gets no rig and says why; the check reads the surface's genus, so a
    skeleton's loop round open holes would go on to build_rig (test_rig: holed capsule)."""
    import types
    import warnings

    from spectralpose.samples import torus
    from spectralpose.skeleton import extract_skeleton

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh = torus(48, 24)
        skel = extract_skeleton(mesh)
    assert skel.n_cycles == 1
    summary: dict = {}
    out = rig_pipeline.item_rig_stage(
        tmp_path, types.SimpleNamespace(reference=mesh), skel, None, None, None, summary
    )
    assert out is None
    assert summary["rig"] == {
        "skipped": "the skeleton has 1 cycle(s) and the surface genus 1; a rig needs a tree"
    }
