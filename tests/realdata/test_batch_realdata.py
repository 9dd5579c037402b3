"""`spectralpose batch` over the SHREC 2007 / Princeton folder (30 meshes in 5 classes), with
injected bad files: grouping, ground truth, retrieval, kill -9 and resume, jobs 1 vs 2 vs Dask.

The throughput of each run (meshes analysed per minute) is printed; benchmarks/RESULTS.md
("## Batch") records the figures measured with this file.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spectralpose.batch.run import KILL_AFTER_ENV
from tests.conftest import require_data

pytestmark = [pytest.mark.realdata, pytest.mark.slow]

#: A cheaper curvature low-pass than the paper's 130 (the runs stay at minutes, not tens).
ARGS = ["--group-by", "shrec07", "--k-smooth", "30", "--up", "auto", "--quiet"]
#: Classes of the 30 models present (SHREC07 class (N - 1) // 20 + 1, named as in the
#: Princeton README: 1 human, 7 octopus, 9 teddy, 10 hand, 11 plier).
CLASSES = {"human": 10, "octopus": 5, "teddy": 5, "hand": 5, "plier": 5}
#: Bad files injected next to the humans (class 1 holds ids 1-20) and the error each reports.
BAD_IN_CLASS = {
    "11.off": "MeshFileError",  # empty
    "12.off": "MeshFileError",  # garbage bytes
    "13.off": "InvalidMeshError",  # non-manifold edge
    "14.off": "InvalidMeshError",  # NaN coordinate
}
#: Princeton score (Rand index of the rig's bones, or of the rigid parts where no rig is built)
#: per class: measured with this file (2026-12-21: human 0.876, octopus 0.747, teddy 0.823,
#: hand 0.785, plier 0.927; benchmarks/RESULTS.md, "## Batch") minus 0.03. Session 16, the
#: maps polished to 120 eigenfunctions (the same batch command): human 0.876, octopus 0.790,
#: teddy 0.823, hand 0.791, plier 0.887 (the class mean 0.832 -> 0.833); the plier's floor
#: follows it.
RAND_FLOOR = {"human": 0.846, "octopus": 0.717, "teddy": 0.793, "hand": 0.755, "plier": 0.857}
#: A class made of one garbage file only (381-400: fourleg): its item fails.
BAD_ALONE = "381.off"


def run_cli(*args: str, timeout: float = 1800) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "spectralpose.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope="module")
def shrec_folder(tmp_path_factory) -> Path:
    """The 30 OFF files (symlinked), the segmentation folder beside them, and bad files."""
    root = require_data("psb_shrec07/off/1.off", "psb_shrec07/seg/1")
    src = root / "psb_shrec07"
    work = tmp_path_factory.mktemp("shrec07")
    off = work / "off"
    off.mkdir()
    for f in sorted((src / "off").glob("*.off")):
        (off / f.name).symlink_to(f.resolve())
    (work / "seg").symlink_to((src / "seg").resolve())
    (off / "11.off").write_text("")
    (off / "12.off").write_bytes(bytes(range(256)) * 8)
    (off / "13.off").write_text(
        "OFF\n5 3 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n0 0 -1\n3 0 1 2\n3 0 1 3\n3 0 1 4\n"
    )
    (off / "14.off").write_text(
        "OFF\n4 4 0\n0 0 0\n1 0 0\nnan 1 0\n0 0 1\n3 0 1 2\n3 0 2 3\n3 0 3 1\n3 1 3 2\n"
    )
    (off / BAD_ALONE).write_bytes(b"\x7fELF" + bytes(200))
    return off


#: The classes the executor comparisons (--jobs 1, Dask) run on: three of the five, so that
#: each comparison costs about a third of a full run (the human class alone, 10 meshes and
#: the bad files, takes as long as the other four at --jobs 1). Items are independent, so
#: their results must equal the full reference run's byte for byte.
SUBSET = ("octopus", "hand", "plier")

#: The classes of the --jobs 1 and Dask comparisons: two of the subset's (the octopus class,
#: with two poses of other models by Shape-DNA, costs as much as the other two together since
#: the descriptor maps and near-symmetries; the reference run and the kill-and-resume test
#: keep it). Executor independence is the same claim on any class.
PAIR = ("hand", "plier")

#: SHREC07 file ids of the classes above.
CLASS_IDS = {"octopus": range(121, 141), "hand": range(181, 201), "plier": range(201, 221)}


def _classes(folder: Path, classes: tuple[str, ...], dest: Path) -> Path:
    """The files of ``classes`` and the class made of one bad file, symlinked from ``folder``
    into ``dest/off`` (with the ground truth beside it)."""
    off = dest / "off"
    off.mkdir()
    ids = {n for c in classes for n in CLASS_IDS[c]}
    for f in sorted(folder.glob("*.off")):
        if f.name == BAD_ALONE or (f.stem.isdigit() and int(f.stem) in ids):
            (off / f.name).symlink_to(f.resolve())
    (dest / "seg").symlink_to((folder.parent / "seg").resolve())
    return off


@pytest.fixture(scope="module")
def shrec_subset(shrec_folder, tmp_path_factory) -> Path:
    return _classes(shrec_folder, SUBSET, tmp_path_factory.mktemp("shrec07_subset"))


@pytest.fixture(scope="module")
def shrec_pair(shrec_folder, tmp_path_factory) -> Path:
    return _classes(shrec_folder, PAIR, tmp_path_factory.mktemp("shrec07_pair"))


def records(out: Path) -> dict[str, dict]:
    return {
        (r := json.loads(line))["item"]: r
        for line in (out / "summary.jsonl").read_text().splitlines()
    }


def batch_doc(out: Path) -> dict:
    return json.loads((out / "batch.json").read_text())


def report_throughput(label: str, out: Path) -> None:
    b = batch_doc(out)
    print(
        f"\n[batch throughput] {label}: {b['n_analysed']} meshes in {b['wall_seconds']:.1f} s "
        f"= {b['meshes_per_minute']:.1f} meshes/min"
    )


def assert_same_results(a: Path, b: Path, items: tuple[str, ...] = tuple(CLASSES)) -> None:
    for item in items:
        da = json.loads((a / "items" / item / "result.json").read_text())
        db = json.loads((b / "items" / item / "result.json").read_text())
        assert da["params_hash"] == db["params_hash"]
        assert da["shape_dna"] == db["shape_dna"], item
        for key in ("n_parts", "threshold", "skeleton", "joints", "segmentation"):
            assert da["summary"][key] == db["summary"][key], (item, key)
        for rel in ("analysis.npz", "skeleton.npz", "joints.npz"):
            with np.load(a / "items" / item / rel) as x, np.load(b / "items" / item / rel) as y:
                for k in x.files:
                    if k not in ("meta", "info"):
                        assert np.array_equal(x[k], y[k]), (item, rel, k)


@pytest.fixture(scope="module")
def reference_run(shrec_folder, tmp_path_factory) -> tuple[subprocess.CompletedProcess, Path]:
    out = tmp_path_factory.mktemp("runs") / "jobs2"
    proc = run_cli("batch", str(shrec_folder), "-o", str(out), "--jobs", "2", "--json", *ARGS)
    return proc, out


def test_shrec07_batch_items_bad_files_and_ground_truth(reference_run):
    proc, out = reference_run
    assert proc.returncode == 1, proc.stderr  # bad files were injected
    report_throughput("--jobs 2", out)
    recs = records(out)
    assert set(recs) == {*CLASSES, "fourleg"}
    assert list(recs) == ["human", "octopus", "teddy", "hand", "plier", "fourleg"]  # class order
    human = recs["human"]
    assert human["status"] == "partial"
    reasons = {Path(f["path"]).name: f["type"] for f in human["failed_inputs"]}
    assert reasons == BAD_IN_CLASS
    assert recs["fourleg"]["status"] == "failed"
    assert recs["fourleg"]["error"]["type"] == "MeshFileError"
    # the wording matches the status, and names the files
    for name, kind in BAD_IN_CLASS.items():
        assert f"partial: human: {name} skipped ({kind}: " in proc.stderr
    assert "failed: fourleg: MeshFileError: " in proc.stderr
    for item, n in CLASSES.items():
        doc = json.loads((out / "items" / item / "result.json").read_text())
        assert doc["kind"] == "model" and len(doc["inputs"]) == n
        seg = doc["summary"]["segmentation"]
        assert seg is not None and seg["n_poses"] == n  # Princeton ground truth picked up
        print(f"Rand index {item}: {seg['rand_index_mean']:.3f}")
        assert seg["rand_index_mean"] >= RAND_FLOOR[item], (item, seg["rand_index_mean"])
        assert doc["summary"]["skeleton"] is not None
        # a class holds different models: each file's up is decided alone, never shared
        assert len(doc["summary"]["orientation"]) == n
        assert not any("model's pose" in o["detail"] for o in doc["summary"]["orientation"])
        for fig in ("eigenfunctions", "curvature", "parts", "skeleton"):
            path = out / "items" / item / doc["files"]["figures"][fig]
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        page = (out / "items" / item / "index.html").read_text()
        for ref in re.findall(r'(?:href|src)="([^"]*)"', page):
            assert (out / "items" / item / ref).is_file(), (item, ref)
    b = json.loads(proc.stdout)
    assert (b["n_ok"], b["n_partial"], b["n_failed"], b["n_failed_files"]) == (4, 1, 1, 5)
    assert b["n_analysed"] == 30
    # Shape-DNA retrieval over the 30 files, classes as labels (measured NN 0.93, FT 0.89)
    area = b["retrieval"]["area"]
    assert area["n_items"] == 30
    assert area["nearest_neighbor"] >= 0.85 and area["first_tier"] >= 0.8
    for ref in re.findall(r'(?:href|src)="([^"]*)"', (out / "index.html").read_text()):
        assert (out / ref).is_file(), ref


def test_shrec07_jobs1_same_results(shrec_pair, reference_run, tmp_path):
    _, ref = reference_run
    out = tmp_path / "jobs1"
    proc = run_cli("batch", str(shrec_pair), "-o", str(out), "--jobs", "1", *ARGS)
    assert proc.returncode == 1, proc.stderr  # the class made of one bad file fails
    assert set(records(out)) == {*PAIR, "fourleg"}
    report_throughput("--jobs 1 (2 classes)", out)
    assert_same_results(ref, out, PAIR)


def test_shrec07_dask_localcluster_same_results(shrec_pair, reference_run, tmp_path):
    pytest.importorskip("distributed")
    _, ref = reference_run
    out = tmp_path / "dask"
    proc = run_cli(
        "batch",
        str(shrec_pair),
        "-o",
        str(out),
        "--scheduler",
        "dask-local",
        "--jobs",
        "2",
        *ARGS,
    )
    assert proc.returncode == 1, proc.stderr
    assert set(records(out)) == {*PAIR, "fourleg"}
    report_throughput("--scheduler dask-local (2 workers, 2 classes)", out)
    assert_same_results(ref, out, PAIR)


def test_shrec07_kill9_and_resume(shrec_subset, reference_run, tmp_path):
    _, ref = reference_run
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "spectralpose.cli",
        "batch",
        str(shrec_subset),
        "-o",
        str(out),
        "--jobs",
        "2",
        *ARGS,
    ]
    # the batch kills itself (SIGKILL) right after its 2nd summary line is on disk (the test
    # hook of spectralpose.batch.run); its worker processes follow it, and the process group
    # is killed after it as a scheduler would
    proc = subprocess.Popen(
        cmd,
        env={**os.environ, KILL_AFTER_ENV: "2"},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    assert proc.wait(timeout=1800) == -signal.SIGKILL
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    items = out / "items"
    visible = [p for p in items.iterdir() if not p.name.startswith(".")]
    assert all((p / "result.json").is_file() for p in visible)  # no half-written item folder
    assert 2 <= len(visible) < len(SUBSET) + 1  # items: SUBSET and the bad class
    done = {p.name: (p / "result.json").stat().st_mtime_ns for p in visible}

    resumed = run_cli(
        "batch", str(shrec_subset), "-o", str(out), "--jobs", "2", "--resume", "--json", *ARGS
    )
    assert resumed.returncode == 1, resumed.stderr  # the bad files still fail
    recs = records(out)
    reused = {i for i, r in recs.items() if not r["computed"]}
    assert reused == set(done)  # nothing complete was recomputed ...
    for item, mtime in done.items():
        assert (items / item / "result.json").stat().st_mtime_ns == mtime
    assert_same_results(ref, out, SUBSET)  # ... and the results equal an uninterrupted run
