"""Batch runs: grouping, bad files failing alone, atomic item folders, resume after SIGKILL, and
the same results on a Dask LocalCluster."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import warnings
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
from spectralpose.mesh.io import save_mesh
from spectralpose.pose.analysis import PoseAnalysis
from spectralpose.samples import capsule, icosphere, torus

#: Small spectra keep every item well under a second (meshes of 160-600 vertices).
FAST = BatchParameters(k=20, n_dna=8, k_smooth=10)
FAST_ARGS = ["--k", "20", "--n-dna", "8", "--k-smooth", "10"]


def run_cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "spectralpose.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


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


def bad_meshes(folder: Path) -> dict[str, str]:
    """Injected bad files and the error type each must report."""
    (folder / "bad").mkdir(parents=True, exist_ok=True)
    (folder / "bad" / "empty.off").write_text("")
    (folder / "bad" / "garbage.ply").write_bytes(bytes(range(256)) * 4)
    (folder / "bad" / "nan.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv nan 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n"
    )
    (folder / "bad" / "nonmanifold.obj").write_text(  # three faces on one edge
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 0 0 -1\nf 1 2 3\nf 1 2 4\nf 1 2 5\n"
    )
    return {
        "bad_empty": "MeshFileError",
        "bad_garbage": "MeshFileError",
        "bad_nan": "InvalidMeshError",
        "bad_nonmanifold": "InvalidMeshError",
    }


def records(out: Path) -> dict[str, dict]:
    lines = (out / "summary.jsonl").read_text().splitlines()
    recs = [json.loads(line) for line in lines]
    assert len({r["item"] for r in recs}) == len(recs), "one summary line per item"
    return {r["item"]: r for r in recs}


def npz_equal(a: Path, b: Path, skip: tuple[str, ...] = ("info", "meta")) -> bool:
    with np.load(a) as x, np.load(b) as y:
        if set(x.files) != set(y.files):
            return False
        return all(np.array_equal(x[k], y[k]) for k in x.files if k not in skip)


def assert_same_results(out_a: Path, out_b: Path, items: list[str]) -> None:
    """Bit-identical arrays and equal documents (timings and dates aside) item by item."""
    for item in items:
        a, b = out_a / "items" / item, out_b / "items" / item
        da = json.loads((a / "result.json").read_text())
        db = json.loads((b / "result.json").read_text())
        for key in ("params_hash", "shape_dna", "inputs", "parameters", "kind"):
            assert da[key] == db[key], (item, key)
        sa = {k: v for k, v in da["summary"].items() if k != "analysis_timings"}
        sb = {k: v for k, v in db["summary"].items() if k != "analysis_timings"}
        assert sa == sb, item
        for rel in [*da["files"]["spectra"], "skeleton.npz", "joints.npz"]:
            assert npz_equal(a / rel, b / rel), (item, rel)


# --- grouping -------------------------------------------------------------------------------------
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
    for n in (1, 2, 21, 40, 41):
        save_mesh(off / f"{n}.off", icosphere(1))
    save_mesh(off / "notes.off", icosphere(1))
    (tmp_path / "seg" / "1").mkdir(parents=True)
    for k in (0, 1):
        (tmp_path / "seg" / "1" / f"1_{k}.seg").write_text("0\n" * 80)
    ignored: list[str] = []
    items = collect_items(off, group_by="shrec07", on_ignored=ignored.append)
    assert [(it.id, [Path(p).name for p in it.paths]) for it in items] == [
        ("class01", ["1.off", "2.off"]),
        ("class02", ["21.off", "40.off"]),
        ("class03", ["41.off"]),
    ]
    assert [len(s) for s in items[0].segmentations] == [2, 0]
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


# --- bad files fail alone ----------------------------------------------------------------------
def test_bad_files_fail_alone_in_process(tmp_path):
    good = good_meshes(tmp_path / "in")
    bad = bad_meshes(tmp_path / "in")
    result = run_batch(tmp_path / "in", tmp_path / "out", parameters=FAST)
    assert not result.ok and result.n_failed == len(bad)
    recs = records(tmp_path / "out")
    assert set(recs) == set(good) | set(bad)
    for item in good:
        assert recs[item]["status"] == "ok" and recs[item]["error"] is None
        folder = tmp_path / "out" / "items" / item
        assert (folder / "result.json").is_file() and (folder / "index.html").is_file()
    for item, kind in bad.items():
        r = recs[item]
        assert r["status"] == "failed" and r["error"]["type"] == kind, r
        assert Path(r["inputs"][0]).stem in r["error"]["message"]  # the message names the file
        assert not (tmp_path / "out" / "items" / item).exists()  # nothing half-written
    assert not [p for p in (tmp_path / "out" / "items").iterdir() if p.name.startswith(".")]
    # the retrieval table over the good files: sub-folder labels, spheres vs tori
    retrieval = json.loads((tmp_path / "out" / "retrieval.json").read_text())
    assert retrieval["scores"]["area"]["nearest_neighbor"] == 1.0
    assert retrieval["scores"]["area"]["n_items"] == len(good)
    assert result.retrieval.nearest_neighbor == 1.0
    batch = json.loads((tmp_path / "out" / "batch.json").read_text())
    assert (batch["n_ok"], batch["n_failed"]) == (len(good), len(bad))
    page = (tmp_path / "out" / "index.html").read_text()
    for item in bad:
        assert item in page
    import re

    for ref in re.findall(r'(?:href|src)="([^"]*)"', page):
        assert (tmp_path / "out" / ref).is_file(), ref


def test_bad_pose_of_a_model_fails_alone(tmp_path):
    """A bad pose is left out of its model (status "partial", reason recorded); a group of bad
    files fails; exit code 1 all the same."""
    inp = tmp_path / "in"
    (inp / "ring").mkdir(parents=True)
    save_mesh(inp / "ring" / "a.off", torus(24, 12))
    save_mesh(inp / "ring" / "b.off", torus(30, 14))
    (inp / "ring" / "c.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n")  # truncated
    (inp / "junk").mkdir()
    (inp / "junk" / "x.obj").write_text("")
    (inp / "junk" / "y.obj").write_text("hello\n")
    out = tmp_path / "out"
    proc = run_cli(
        "batch",
        str(inp),
        "-o",
        str(out),
        "--group-by",
        "folder",
        "--quiet",
        "--curvature-smoothing",
        "scalar",
        *FAST_ARGS,
    )
    assert proc.returncode == 1, proc.stderr
    recs = records(out)
    ring, junk = recs["ring"], recs["junk"]
    assert ring["status"] == "partial" and ring["kind"] == "model"
    assert [Path(f["path"]).name for f in ring["failed_inputs"]] == ["c.off"]
    assert ring["failed_inputs"][0]["type"] == "MeshFileError"
    doc = json.loads((out / "items" / "ring" / "result.json").read_text())
    assert doc["kind"] == "model" and [i["name"] for i in doc["inputs"]] == ["a", "b"]
    saved = PoseAnalysis.load(out / "items" / "ring" / "analysis.npz")
    assert saved.parameters.curvature_smoothing == "scalar"  # the option reached the analysis
    assert junk["status"] == "failed" and "none of the 2 files" in junk["error"]["message"]
    assert proc.stderr.count("failed: ") == 2  # c.off, and the junk group
    batch = json.loads((out / "batch.json").read_text())
    assert (batch["n_ok"], batch["n_partial"], batch["n_failed"]) == (0, 1, 1)
    assert batch["n_failed_files"] == 2 and batch["n_analysed"] == 2


def test_cli_batch_exit_code_and_json(tmp_path):
    good = good_meshes(tmp_path / "in")
    bad = bad_meshes(tmp_path / "in")
    proc = run_cli(
        "batch",
        str(tmp_path / "in"),
        "-o",
        str(tmp_path / "out"),
        "--jobs",
        "2",
        "--json",
        "--quiet",
        *FAST_ARGS,
    )
    assert proc.returncode == 1, proc.stderr
    doc = json.loads(proc.stdout)
    assert (doc["n_ok"], doc["n_failed"], doc["n_items"]) == (len(good), len(bad), 10)
    failed_lines = [line for line in proc.stderr.splitlines() if line.startswith("failed: ")]
    assert len(failed_lines) == len(bad)  # every bad file reported on one line with its reason
    assert run_cli("batch", str(tmp_path / "nope"), "-o", str(tmp_path / "o")).returncode == 2
    proc = run_cli("batch", str(tmp_path / "in"), "-o", str(tmp_path / "o"), "--group-by", "x")
    assert proc.returncode == 1 and "unknown grouping" in proc.stderr


# --- resume -----------------------------------------------------------------------------------
def complete_items(out: Path) -> dict[str, float]:
    """Visible item folders (each must be complete) and the mtime of their result.json."""
    items = out / "items"
    if not items.is_dir():
        return {}
    done = {}
    for p in items.iterdir():
        if p.name.startswith("."):
            continue
        assert (p / "result.json").is_file(), f"{p} is visible but incomplete"
        done[p.name] = (p / "result.json").stat().st_mtime_ns
    return done


def test_resume_after_sigkill(tmp_path):
    inp = tmp_path / "in"
    names = good_meshes(inp)
    (inp / "capsule").mkdir()
    save_mesh(inp / "capsule" / "capsule0.off", capsule(24, 6, 6))
    names.append("capsule_capsule0")
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "spectralpose.cli",
        "batch",
        str(inp),
        "-o",
        str(out),
        "--quiet",
        *FAST_ARGS,
    ]
    proc = subprocess.Popen(
        cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if len(complete_items(out)) >= 2:
            break
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)  # the whole process group, as a scheduler would
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, "the batch finished before it could be killed"
    before = complete_items(out)
    assert 2 <= len(before) < len(names)
    killed_summary = (out / "summary.jsonl").read_text().splitlines()
    assert len(killed_summary) >= len(before) - 1  # lines of finished items survived the kill

    resumed = run_cli("batch", str(inp), "-o", str(out), "--resume", "--quiet", *FAST_ARGS)
    assert resumed.returncode == 0, resumed.stderr
    after = complete_items(out)
    assert set(after) == set(names)
    for item, mtime in before.items():
        assert after[item] == mtime, f"{item} was recomputed"
    recs = records(out)
    assert {i for i, r in recs.items() if not r["computed"]} == set(before)
    assert all(r["status"] == "ok" for r in recs.values())
    assert not [p for p in (out / "items").iterdir() if p.name.startswith(".")]

    clean = tmp_path / "clean"
    assert run_cli("batch", str(inp), "-o", str(clean), "--quiet", *FAST_ARGS).returncode == 0
    assert_same_results(out, clean, names)
    for name in ("shape_dna.csv",):
        assert (out / name).read_text() == (clean / name).read_text()

    # changed parameters: nothing is reused
    again = run_cli(
        "batch",
        str(inp),
        "-o",
        str(out),
        "--resume",
        "--quiet",
        "--json",
        "--k",
        "21",
        "--n-dna",
        "8",
        "--k-smooth",
        "10",
        "--no-figures",
    )
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["n_computed"] == len(names)


# --- Dask -------------------------------------------------------------------------------------
@pytest.mark.filterwarnings("ignore")
def test_dask_localcluster_matches_local_run(tmp_path):
    distributed = pytest.importorskip("distributed")
    inp = tmp_path / "in"
    names = good_meshes(inp)
    local = tmp_path / "local"
    assert run_cli("batch", str(inp), "-o", str(local), "--quiet", *FAST_ARGS).returncode == 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cluster = distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        )
    try:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        remote = tmp_path / "dask"
        proc = run_cli(
            "batch",
            str(inp),
            "-o",
            str(remote),
            "--scheduler",
            address,
            "--quiet",
            "--json",
            *FAST_ARGS,
        )
        assert proc.returncode == 0, proc.stderr
        doc = json.loads(proc.stdout)
        assert doc["scheduler"] == address and doc["n_ok"] == len(names)
        workers = {r["worker"] for r in records(remote).values()}
        assert all(w and w.split(":")[0] for w in workers)
        assert_same_results(local, remote, names)
        assert (local / "shape_dna.csv").read_text() == (remote / "shape_dna.csv").read_text()
    finally:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cluster.close()


def test_scheduler_without_dask_is_a_clear_error(tmp_path, monkeypatch):
    good_meshes(tmp_path / "in")
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed → ImportError
    with pytest.raises(BatchError, match=r"needs dask.distributed.*spectralpose\[dask\]"):
        run_batch(tmp_path / "in", tmp_path / "out", scheduler="dask-local", parameters=FAST)
