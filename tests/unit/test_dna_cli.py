"""Shape-DNA functions, the `spectralpose` command line and the README quickstart."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spectralpose import (
    Mesh,
    laplace_spectrum,
    retrieval_scores,
    shape_dna,
    shape_dna_distance,
    shape_dna_distances,
)
from spectralpose.mesh.io import save_mesh
from spectralpose.samples import icosphere, torus

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def torus_spectrum():
    return laplace_spectrum(torus(40, 20), 12)


def test_shape_dna_forms(torus_spectrum):
    d = shape_dna(torus_spectrum, 10)
    assert d.shape == (10,) and d[0] == 0.0 and d[1] == 1.0
    assert np.all(np.diff(d) >= 0)
    a = shape_dna(torus_spectrum, 10, normalization="area")
    np.testing.assert_allclose(a, torus_spectrum.eigenvalues[:10] * torus_spectrum.area)
    assert a[0] == 0.0


def test_area_form_is_scale_invariant(torus_spectrum):
    big = torus(40, 20, major=3.0, minor=1.05)  # the same torus scaled by 3
    b = shape_dna(laplace_spectrum(big, 12), 10, normalization="area")
    a = shape_dna(torus_spectrum, 10, normalization="area")
    np.testing.assert_allclose(b, a, rtol=1e-8, atol=1e-9)


def test_shape_dna_errors(torus_spectrum):
    with pytest.raises(ValueError, match="has 12"):
        shape_dna(torus_spectrum, 20)
    with pytest.raises(ValueError, match="positive int"):
        shape_dna(torus_spectrum, 0)
    with pytest.raises(ValueError, match="normalization: unknown"):
        shape_dna(torus_spectrum, 5, normalization="max")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="equal length"):
        shape_dna_distance(np.zeros(3), np.zeros(4))


def test_distance_is_a_metric():
    rng = np.random.default_rng(0)
    x = np.sort(rng.random((6, 8)), axis=1)
    d = shape_dna_distances(x)
    assert np.all(np.diag(d) == 0) and np.allclose(d, d.T)
    assert d[0, 1] == pytest.approx(shape_dna_distance(x[0], x[1]))
    assert np.all(d[:, :, None] <= d[:, None, :] + d.T[None, :, :] + 1e-12)  # triangle


def test_retrieval_scores_toy():
    d = np.array([[0, 1, 5, 5], [1, 0, 5, 5], [5, 5, 0, 1], [5, 5, 1, 0]], dtype=float)
    s = retrieval_scores(d, ["a", "a", "b", "b"])
    assert (s.nearest_neighbor, s.first_tier, s.second_tier) == (1.0, 1.0, 1.0)
    s = retrieval_scores(d, ["a", "b", "a", "b"])
    assert s.nearest_neighbor == 0.0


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


def test_readme_quickstart_runs():
    text = (REPO / "README.md").read_text()
    block = re.search(r"## Python quickstart\s+```python\n(.*?)```", text, re.S)
    assert block, "README lost its Python quickstart"
    namespace: dict = {}
    exec(compile(block.group(1), "README.md", "exec"), namespace)
    assert isinstance(namespace["mesh"], Mesh)
