"""`spectralpose analyze` through a subprocess on the procedural sample: outputs, schema, report."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spectralpose.mesh.io import save_mesh
from spectralpose.samples import figure_poses, torus

#: Coarse sample poses (~2.4k vertices): the whole pipeline in a few seconds.
RESOLUTION = 26
#: Low-pass size small enough for the coarse poses and fast.
K_SMOOTH = "30"

RESULT_KEYS = {
    "schema",
    "kind",
    "status",
    "label",
    "created",
    "versions",
    "spectralpose",
    "parameters",
    "params_hash",
    "inputs",
    "timings",
    "summary",
    "shape_dna",
    "files",
    "warnings",
    "failed_inputs",
}
MODEL_SUMMARY_KEYS = {
    "n_poses",
    "reference",
    "reference_name",
    "n_vertices",
    "signal",
    "threshold",
    "n_parts",
    "articulated_fraction",
    "shape_dna_distance",
    "segmentation",
    "skeleton",
    "joints",
}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run_cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "spectralpose.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def html_references(page: Path) -> list[str]:
    text = page.read_text(encoding="utf-8")
    return re.findall(r'(?:href|src)="([^"]*)"', text)


def assert_report_self_contained(folder: Path) -> None:
    """Every link of index.html is relative and names an existing file; no script, no network."""
    page = folder / "index.html"
    text = page.read_text(encoding="utf-8")
    assert "<script" not in text.lower() and "<link" not in text.lower()
    refs = html_references(page)
    assert refs, "the report links nothing"
    for ref in refs:
        assert not re.match(r"^[a-z]+:|^//|^/", ref), ref  # relative only: opens from disk
        assert (folder / ref).is_file(), f"{page} references missing {ref}"


def assert_png(path: Path) -> None:
    from matplotlib.image import imread

    assert path.read_bytes()[:8] == PNG_MAGIC, path
    img = imread(path)
    assert img.ndim == 3 and img.shape[0] >= 100 and img.shape[1] >= 100, (path, img.shape)
    assert np.ptp(img[..., :3]) > 0.2, f"{path} is blank"


@pytest.fixture(scope="module")
def sample_files(tmp_path_factory) -> list[str]:
    folder = tmp_path_factory.mktemp("sample")
    paths = []
    for i, fig in enumerate(figure_poses(3, kind="quadruped", seed=0, resolution=RESOLUTION)):
        paths.append(str(folder / f"quadruped-pose{i}.obj"))
        save_mesh(paths[-1], fig.mesh)
    return paths


@pytest.fixture(scope="module")
def analyzed(sample_files, tmp_path_factory) -> tuple[subprocess.CompletedProcess, Path]:
    out = tmp_path_factory.mktemp("analyze") / "out"
    proc = run_cli(
        "analyze",
        *sample_files,
        "-o",
        str(out),
        "--k-smooth",
        K_SMOOTH,
        "--json",
    )
    return proc, out


def test_analyze_exit_code_and_json(analyzed):
    proc, out = analyzed
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)  # exactly one JSON object on stdout
    assert RESULT_KEYS <= set(doc)
    assert doc["out"] == str(out) and doc["report"] == str(out / "index.html")
    on_disk = json.loads((out / "result.json").read_text())
    assert set(on_disk) == RESULT_KEYS
    assert on_disk["failed_inputs"] == []  # analyze never leaves a file out: it fails
    assert on_disk["params_hash"] == doc["params_hash"]
    assert "Traceback" not in proc.stderr


def test_analyze_result_schema(analyzed):
    _, out = analyzed
    doc = json.loads((out / "result.json").read_text())
    assert doc["schema"] == "spectralpose.result/1"
    assert doc["kind"] == "model" and doc["status"] == "ok"
    assert set(doc["versions"]) >= {"spectralpose", "numpy", "scipy", "igl"}
    assert doc["parameters"]["k_smooth"] == int(K_SMOOTH)
    assert doc["parameters"]["signal"] == doc["summary"]["signal"] == "curvature_range"
    assert doc["parameters"]["curvature_smoothing"] == "heat"
    assert MODEL_SUMMARY_KEYS <= set(doc["summary"])
    s = doc["summary"]
    assert s["n_poses"] == 3 and s["reference"] == 0
    assert s["n_parts"] >= 2  # body and at least one limb part
    assert 0.0 < s["articulated_fraction"] < 1.0
    assert s["shape_dna_distance"][0] == 0.0
    assert s["skeleton"]["n_ends"] >= 5  # four legs and the head (tail may merge)
    assert s["joints"]["method"] == "articulation"
    assert s["joints"]["signal"] == "bending"
    dna = doc["shape_dna"]
    lam = np.asarray(dna["lambda1"])
    assert lam.shape == (3, doc["parameters"]["n_dna"])
    assert np.all(lam[:, 0] == 0.0) and np.all(lam[:, 1] == 1.0)
    assert np.all(np.diff(lam, axis=1) >= 0)
    timings = doc["timings"]
    assert {"load", "spectra", "pose analysis", "skeleton", "figures", "total"} <= set(timings)
    assert timings["total"] >= max(v for k, v in timings.items() if k != "total")
    for inp in doc["inputs"]:
        assert set(inp) >= {"path", "name", "size", "blake2b", "n_vertices", "n_faces"}


def test_analyze_outputs_load_back(analyzed):
    from spectralpose import Joints, PoseAnalysis, Skeleton, Spectrum

    _, out = analyzed
    doc = json.loads((out / "result.json").read_text())
    a = PoseAnalysis.load(out / doc["files"]["analysis"])
    assert len(a.meshes) == 3 and a.n_parts == doc["summary"]["n_parts"]
    for rel in doc["files"]["spectra"]:
        s = Spectrum.load(out / rel)
        assert s.k == doc["parameters"]["k"]
    skel = Skeleton.load(out / "skeleton.npz")
    assert skel.n_nodes == doc["summary"]["skeleton"]["n_nodes"]
    sj = json.loads((out / "skeleton.json").read_text())
    assert len(sj["nodes"]) == skel.n_nodes
    obj = (out / "skeleton.obj").read_text().splitlines()
    assert sum(line.startswith("v ") for line in obj) == skel.n_nodes
    assert sum(line.startswith("l ") for line in obj) == skel.edges.shape[0]
    joints = Joints.load(out / "joints.npz")
    jj = json.loads((out / "joints.json").read_text())
    assert len(jj["positions"]) == joints.n_joints == doc["summary"]["joints"]["n_joints"]
    bones = np.load(out / doc["files"]["joints"]["bones"])
    assert bones.shape == (a.reference.n_vertices,) and bones.dtype == np.int64
    assert doc["summary"]["joints"]["n_bones"] == joints.bones.shape[0]
    assert bones.min() >= 0 and bones.max() < joints.bones.shape[0]
    np.testing.assert_array_equal(bones, joints.bone_of_vertex(skel))
    # coloured PLYs of the rigidity map and the parts on every pose
    plys = doc["files"]["meshes"]
    assert sorted(plys) == sorted(
        f"meshes/pose{p}_{what}.ply" for p in range(3) for what in ("range", "parts")
    )
    from spectralpose.mesh.io import load_mesh

    for p in range(3):
        m = load_mesh(out / f"meshes/pose{p}_parts.ply")
        assert m.n_vertices == a.meshes[p].n_vertices


def test_analyze_figures_decode(analyzed):
    _, out = analyzed
    doc = json.loads((out / "result.json").read_text())
    figs = doc["files"]["figures"]
    for key in ("eigenfunctions", "curvature", "parts", "parts_poses", "skeleton"):
        assert key in figs, key
        assert_png(out / figs[key])


def test_analyze_report_is_self_contained(analyzed):
    _, out = analyzed
    assert_report_self_contained(out)
    text = (out / "index.html").read_text()
    for needle in (
        "Shape-DNA",
        "figures/eigenfunctions.png",
        "figures/skeleton.png",
        "rigid parts",
    ):
        assert needle in text


def test_analyze_single_file_and_quiet(tmp_path):
    path = tmp_path / "torus.off"
    save_mesh(path, torus(30, 14))
    out = tmp_path / "single"
    proc = run_cli("analyze", str(path), "-o", str(out), "--k", "20", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""  # --quiet: no progress bar
    assert "report:" in proc.stdout
    doc = json.loads((out / "result.json").read_text())
    assert doc["kind"] == "single" and "analysis" not in doc["files"]
    assert doc["summary"]["skeleton"]["n_cycles"] == 1  # a torus skeleton is one loop
    assert_png(out / "figures" / "eigenfunctions.png")
    assert_report_self_contained(out)


def test_analyze_usage_errors(tmp_path, sample_files):
    out = str(tmp_path / "o")
    proc = run_cli("analyze", str(tmp_path / "missing.obj"), "-o", out)
    assert proc.returncode == 2 and "no such file" in proc.stderr
    proc = run_cli("analyze", *sample_files[:2], "-o", out, "--reference", "5")
    assert proc.returncode == 2 and "--reference" in proc.stderr
    proc = run_cli("analyze", *sample_files[:2], "-o", out, "--k", "4")
    assert proc.returncode == 2 and "k:" in proc.stderr
    assert run_cli("analyze", *sample_files[:2]).returncode == 2  # -o is required


def test_analyze_failure_is_one_line_and_debug_shows_traceback(tmp_path, sample_files):
    bad = tmp_path / "garbage.off"
    bad.write_bytes(b"OFF\n3 1 0\n0 0 0\n1 0 zero\n")
    proc = run_cli("analyze", sample_files[0], str(bad), "-o", str(tmp_path / "o"), "--quiet")
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: MeshFileError: "), proc.stderr
    assert "garbage.off" in lines[0]
    proc = run_cli(
        "analyze",
        sample_files[0],
        str(bad),
        "-o",
        str(tmp_path / "o"),
        "--quiet",
        "--debug",
        "--json",
    )
    assert proc.returncode == 1 and "Traceback (most recent call last)" in proc.stderr
    assert json.loads(proc.stdout)["error"]["type"] == "MeshFileError"


def test_analysis_options_reach_the_parameters(sample_files):
    from spectralpose.cli import _parameters, build_parser

    args = build_parser().parse_args(
        ["analyze", *sample_files, "-o", "out", "--signal", "rigidity_residual"]
        + ["--curvature-smoothing", "scalar", "--k-smooth", "0"]
    )
    params = _parameters(args)
    assert params.signal == "rigidity_residual" and params.curvature_smoothing == "scalar"
    assert params.k_smooth is None
    with pytest.raises(SystemExit):  # argparse: exit code 2 and the choices on stderr
        build_parser().parse_args(["analyze", *sample_files, "--signal", "range"])
