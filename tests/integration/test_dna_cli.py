"""The `spectralpose dna` and `demo` commands, and the README quickstart run as it stands
(Shape-DNA functions: tests/unit/test_dna.py)."""

from __future__ import annotations

import contextlib
import io
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from spectralpose import (
    laplace_spectrum,
    shape_dna,
    shape_dna_distance,
)
from spectralpose.mesh.io import save_mesh
from spectralpose.samples import icosphere, torus

REPO = Path(__file__).resolve().parents[2]

#: Recall minus false-positive rate of the quickstart's articulated map against the figure's
#: true articulated bands: measured 0.30 (0.51 - 0.21), floor a third under it.
QUICKSTART_ARTICULATED_MARGIN = 0.2


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "spectralpose.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
    )


def test_cli_dna_folder_with_labels_and_bad_file(tmp_path):
    for label, meshes in {
        "sphere": [icosphere(3), icosphere(4)],
        "torus": [torus(30, 15), torus(36, 18)],
    }.items():
        (tmp_path / label).mkdir()
        for i, m in enumerate(meshes):
            save_mesh(tmp_path / label / f"{label}{i}.off", m)
    (tmp_path / "torus" / "broken.obj").write_text("v 0 0 0\nf 1 2 3\n")
    csv_path = tmp_path / "dna.csv"
    proc = run_cli("dna", str(tmp_path), "--n", "6", "--csv", str(csv_path))
    assert proc.returncode == 1, proc.stderr  # the broken file fails alone
    assert "broken.obj" in proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("Shape-DNA (lambda1")
    rows = [line for line in lines if line.startswith(("sphere", "torus"))]
    assert len(rows) == 8  # 4 table rows + 4 distance rows
    assert re.search(r"area\s+NN 1\.000", proc.stdout), proc.stdout
    csv_lines = csv_path.read_text().splitlines()
    assert csv_lines[0].startswith("shape,label,n_vertices,lambda0")
    assert len(csv_lines) == 5


def test_cli_usage_errors(tmp_path):
    assert run_cli().returncode == 2
    assert run_cli("dna", str(tmp_path)).returncode == 2  # no mesh files
    assert run_cli("dna", "--n", "1", str(tmp_path)).returncode == 2


def test_cli_demo(tmp_path):
    proc = run_cli("demo", "-o", str(tmp_path / "out"))
    assert proc.returncode == 0, proc.stderr
    assert "models told apart" in proc.stdout
    assert len(list((tmp_path / "out" / "sample").glob("*.obj"))) == 6
    assert (tmp_path / "out" / "report" / "index.html").is_file()


def test_readme_quickstart_runs_and_its_values_hold():
    """The README's Python block, run as it stands; its results checked against what the
    procedural figure is (a closed genus-0 quadruped whose skeleton has one end per limb
    extremity, and known articulated bands)."""
    text = (REPO / "README.md").read_text()
    block = re.search(r"## Python quickstart\s+```python\n(.*?)```", text, re.S)
    assert block, "README lost its Python quickstart"
    ns: dict = {}
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        exec(compile(block.group(1), "README.md", "exec"), ns)
    assert printed.getvalue().strip(), "the quickstart prints its results"
    poses, dna, mesh = ns["poses"], ns["dna"], ns["mesh"]
    analysis, skel, joints = ns["analysis"], ns["skel"], ns["joints"]
    figure = poses[0]
    # Shape-DNA in the paper's form: λ_0/λ_1 = 0, λ_1/λ_1 = 1, ascending; poses of one shape
    for d in dna:
        assert d[0] == 0.0 and d[1] == 1.0 and np.all(np.diff(d) >= 0)
    assert shape_dna_distance(dna[0], dna[1]) < 0.5 * shape_dna_distance(
        dna[0], shape_dna(laplace_spectrum(torus(40, 20), 20), len(dna[0]))
    )
    # the gate's topology of the figure: one closed genus-0 surface
    t = mesh.topology
    assert (t.n_components, t.euler_characteristic, t.n_boundary_edges) == (1, 2, 0)
    assert mesh.n_vertices == figure.mesh.n_vertices
    # one skeleton end per limb extremity of the figure's rig (joints without a child)
    leaves = set(range(len(figure.joint_names))) - set(np.asarray(figure.joint_parent).tolist())
    assert len(skel.ends) == len(leaves)
    # the articulated map finds the figure's true articulated bands better than chance:
    # measured recall 0.51 against a false-positive rate 0.21 (difference 0.30), floor 0.2
    truth, got = figure.articulated, analysis.articulated
    assert got[truth].mean() - got[~truth].mean() >= QUICKSTART_ARTICULATED_MARGIN
    # joints: 3-D positions; every vertex of the one-component figure on one of the bones
    assert joints.positions.ndim == 2 and joints.positions.shape[1] == 3
    bones = joints.bone_of_vertex(skel)
    assert bones.shape == (mesh.n_vertices,)
    assert bones.min() >= 0 and bones.max() < len(joints.bones)
