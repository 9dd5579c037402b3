"""Batch items without running a batch: grouping, label tables, parameters and their hash, the
Rand index, and the errors run_batch raises before any item runs."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from spectralpose.batch import (
    BatchError,
    BatchParameters,
    collect_items,
    params_hash,
    rand_index,
    run_batch,
)
from spectralpose.batch.run import KILL_AFTER_ENV
from spectralpose.mesh.io import save_mesh
from spectralpose.samples import icosphere, torus

#: Small spectra keep every item well under a second (meshes of 160-600 vertices).
FAST = BatchParameters(k=20, n_dna=8, k_smooth=10)
FAST_ARGS = ["--k", "20", "--n-dna", "8", "--k-smooth", "10"]


def good_meshes(folder: Path) -> list[str]:
    """Two labelled classes of small closed meshes, one sub-folder each."""
    shapes = {
        "sphere": [icosphere(2), icosphere(3), icosphere(2, radius=2.0)],
        "torus": [torus(24, 12), torus(30, 14), torus(28, 12, major=2.0, minor=0.7)],
    }
    names = []
    for label, meshes in shapes.items():
        (folder / label).mkdir(parents=True, exist_ok=True)
        for i, m in enumerate(meshes):
            save_mesh(folder / label / f"{label}{i}.off", m)
            names.append(f"{label}_{label}{i}")
    return names


def test_collect_items_groupings(tmp_path):
    good_meshes(tmp_path)
    alone = collect_items(tmp_path)
    assert [it.id for it in alone] == [f"sphere_sphere{i}" for i in range(3)] + [
        f"torus_torus{i}" for i in range(3)
    ]
    assert all(it.kind == "single" for it in alone)
    assert [it.label for it in alone] == ["sphere"] * 3 + ["torus"] * 3  # sub-folders label

    by_folder = collect_items(tmp_path, group_by="folder")
    assert [(it.id, it.kind, len(it.paths)) for it in by_folder] == [
        ("sphere", "model", 3),
        ("torus", "model", 3),
    ]
    by_pattern = collect_items(tmp_path, group_by=r"pattern:(?P<model>[a-z]+)[02]\.off$")
    assert [(it.id, len(it.paths)) for it in by_pattern] == [("sphere", 2), ("torus", 2)]

    tsv = tmp_path / "groups.tsv"
    tsv.write_text("path\tlabel\nsphere/sphere0.off\tround\nsphere1.off\tround\ntorus0\tring\n")
    ignored: list[str] = []
    by_tsv = collect_items(tmp_path, group_by=f"tsv:{tsv}", on_ignored=ignored.append)
    assert [(it.id, len(it.paths)) for it in by_tsv] == [("ring", 1), ("round", 2)]
    assert len(ignored) == 3 and all("not listed" in m for m in ignored)


def test_collect_items_shrec07_classes_and_segmentations(tmp_path):
    off = tmp_path / "off"
    off.mkdir()
    for n in (1, 2, 21, 40, 41, 126, 401):
        save_mesh(off / f"{n}.off", icosphere(1))
    save_mesh(off / "notes.off", icosphere(1))
    (tmp_path / "seg" / "1").mkdir(parents=True)
    for k in (0, 1):
        (tmp_path / "seg" / "1" / f"1_{k}.seg").write_text("0\n" * 80)
    ignored: list[str] = []
    items = collect_items(off, group_by="shrec07", on_ignored=ignored.append)
    # named by SHREC07 class (the Princeton README's numbering), in class order
    assert [(it.id, it.label, [Path(p).name for p in it.paths]) for it in items] == [
        ("human", "human", ["1.off", "2.off"]),
        ("cup", "cup", ["21.off", "40.off"]),
        ("glasses", "glasses", ["41.off"]),
        ("octopus", "octopus", ["126.off"]),
        ("class21", "class21", ["401.off"]),  # beyond the track's 400 models
    ]
    assert [len(s) for s in items[0].segmentations] == [2, 0]
    # a class holds different models (the pictures' up is decided per file); folders hold poses
    assert not any(it.same_model for it in items)
    assert all(it.same_model for it in collect_items(off, group_by="folder"))
    assert ignored == ["notes.off: not a SHREC07 'N.off' file; ignored"]


def test_collect_items_errors(tmp_path):
    with pytest.raises(BatchError, match="DIR: not a folder"):
        collect_items(tmp_path / "missing")
    with pytest.raises(BatchError, match="DIR: no mesh files"):
        collect_items(tmp_path)
    save_mesh(tmp_path / "a.off", icosphere(1))
    with pytest.raises(BatchError, match="unknown grouping 'colour'"):
        collect_items(tmp_path, group_by="colour")
    with pytest.raises(BatchError, match="bad regular expression"):
        collect_items(tmp_path, group_by="pattern:(")
    with pytest.raises(BatchError, match="needs a capture group"):
        collect_items(tmp_path, group_by="pattern:a")
    with pytest.raises(BatchError, match="--jobs: must be at least 1"):
        run_batch(tmp_path, tmp_path / "out", jobs=0)


def test_rand_index():
    a = np.array([0, 0, 1, 1, 2])
    assert rand_index(a, a) == 1.0
    assert rand_index(a, a + 7) == 1.0  # label names do not matter
    assert rand_index(a, np.zeros(5)) == pytest.approx(1 - 8 / 10)  # 8 of 10 pairs disagree


def test_params_hash_depends_on_parameters_and_inputs():
    h = params_hash(FAST, ["abc"], "single")
    assert h == params_hash(BatchParameters(k=20, n_dna=8, k_smooth=10), ["abc"], "single")
    assert h != params_hash(BatchParameters(k=21, n_dna=8, k_smooth=10), ["abc"], "single")
    assert h != params_hash(FAST, ["abd"], "single")


def test_parameters_validation():
    with pytest.raises(ValueError, match="k: must be at least n_dna"):
        BatchParameters(k=5, n_dna=10)
    with pytest.raises(ValueError, match="n_dna: needs at least 2"):
        BatchParameters(n_dna=1)
    with pytest.raises(ValueError, match="up: unknown axis"):
        BatchParameters(up="w")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"curvature_smoothing: unknown 'gauss'; use 'heat' or"):
        BatchParameters(curvature_smoothing="gauss")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="signal: unknown"):
        BatchParameters(signal="range")  # type: ignore[arg-type]


def test_kill_hook_value_is_checked(tmp_path, monkeypatch):
    good_meshes(tmp_path / "in")
    monkeypatch.setenv(KILL_AFTER_ENV, "two")
    with pytest.raises(BatchError, match=rf"{KILL_AFTER_ENV}: must be an integer \('two'\)"):
        run_batch(tmp_path / "in", tmp_path / "out", parameters=FAST)


def test_scheduler_without_dask_is_a_clear_error(tmp_path, monkeypatch):
    good_meshes(tmp_path / "in")
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed → ImportError
    with pytest.raises(BatchError, match=r"needs dask.distributed.*spectralpose\[dask\]"):
        run_batch(tmp_path / "in", tmp_path / "out", scheduler="dask-local", parameters=FAST)
