"""Batch runs: bad files failing alone, atomic item folders, resume after SIGKILL, and the same
results on a Dask LocalCluster (grouping and parameters: tests/unit/test_batch_items.py)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from spectralpose.batch import run_batch
from spectralpose.batch.run import KILL_AFTER_ENV
from spectralpose.mesh.io import save_mesh
from spectralpose.pose.analysis import PoseAnalysis
from spectralpose.samples import capsule, torus
from tests.unit.test_batch_items import FAST, FAST_ARGS, good_meshes


def run_cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "spectralpose.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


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
    # the wording matches the status; the file is named relative to the batch folder
    assert proc.stderr.count("failed: ") == 1  # the junk group
    assert "partial: ring: ring/c.off skipped (MeshFileError: file ends before" in proc.stderr
    batch = json.loads((out / "batch.json").read_text())
    assert (batch["n_ok"], batch["n_partial"], batch["n_failed"]) == (0, 1, 1)
    # files: 2 analysed + 1 left out of ring + 2 in the failed junk group = the 5 found
    assert (batch["n_meshes"], batch["n_analysed"], batch["n_reused_files"]) == (5, 2, 0)
    assert (batch["n_files_left_out"], batch["n_files_in_failed_items"]) == (1, 2)
    assert batch["n_failed_files"] == 3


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
    """The batch dies by SIGKILL right after its 2nd item's summary line is on disk (the
    KILL_AFTER_ENV hook, in the process that runs the items: jobs 1); --resume then computes
    only the rest and the results equal a clean run's."""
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
    proc = subprocess.run(
        cmd,
        env={**os.environ, KILL_AFTER_ENV: "2"},
        capture_output=True,
        timeout=300,
        start_new_session=True,
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    before = complete_items(out)
    assert len(before) == 2
    killed_summary = [json.loads(line) for line in (out / "summary.jsonl").read_text().splitlines()]
    assert {r["item"] for r in killed_summary} == set(before)  # the lines survived the kill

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
def _local_cluster(distributed):
    """A LocalCluster of 2 single-thread worker processes on the loopback, no dashboard."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        )


@pytest.mark.filterwarnings("ignore")
def test_dask_localcluster_matches_local_run(tmp_path):
    distributed = pytest.importorskip("distributed")
    inp = tmp_path / "in"
    names = good_meshes(inp)
    local = tmp_path / "local"
    assert run_cli("batch", str(inp), "-o", str(local), "--quiet", *FAST_ARGS).returncode == 0
    cluster = _local_cluster(distributed)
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
        # every item ran in one of the cluster's worker processes (host:pid of the process
        # that ran it), not in the CLI process nor anywhere else
        with distributed.Client(address, timeout="20s") as client:
            pids = set(client.run(os.getpid).values())
            addresses = set(client.scheduler_info()["workers"])
        assert len(pids) == 2
        host = socket.gethostname()
        workers = {r["worker"] for r in records(remote).values()}
        assert workers and workers <= {f"{host}:{pid}" for pid in pids}, (workers, pids)
        # and each record names the Dask worker (its address) that produced it
        dask_workers = {r["dask_worker"] for r in records(remote).values()}
        assert dask_workers and dask_workers <= addresses, (dask_workers, addresses)
        assert_same_results(local, remote, names)
        assert (local / "shape_dna.csv").read_text() == (remote / "shape_dna.csv").read_text()
    finally:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cluster.close()


def _kill_first_item_in_progress(items: Path, stop: threading.Event, killed: dict) -> None:
    """SIGKILL the worker process of the first item seen in progress (its hidden temporary
    folder ``.<id>.tmp-<pid>-<hex>`` names the process), once."""
    while not stop.is_set():
        for p in items.glob(".*.tmp-*") if items.is_dir() else ():
            item, rest = p.name[1:].rsplit(".tmp-", 1)
            pid = int(rest.split("-")[0])
            if pid == os.getpid():
                continue
            os.kill(pid, signal.SIGKILL)
            killed.update(item=item, pid=pid, folder=p.name)
            return
        time.sleep(0.005)


@pytest.mark.filterwarnings("ignore")
def test_dask_worker_killed_mid_item_costs_only_that_item_a_retry(tmp_path):
    """A worker process killed while it holds an item: the item runs again on a worker, every
    item ends "ok" with the in-process run's results, and nothing half-written is left."""
    distributed = pytest.importorskip("distributed")
    inp = tmp_path / "in"
    names = good_meshes(inp)
    local = tmp_path / "local"
    assert run_batch(inp, local, parameters=FAST).ok
    cluster = _local_cluster(distributed)
    out = tmp_path / "dask"
    killed: dict = {}
    stop = threading.Event()
    killer = threading.Thread(
        target=_kill_first_item_in_progress, args=(out / "items", stop, killed), daemon=True
    )
    killer.start()
    try:
        result = run_batch(inp, out, parameters=FAST, scheduler=cluster.scheduler_address)
    finally:
        stop.set()
        killer.join()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cluster.close()
    assert killed, "no item was caught in progress"
    assert result.ok and len(result.records) == len(names)
    recs = records(out)
    assert set(recs) == set(names)
    again = recs[killed["item"]]
    assert again["status"] == "ok" and again["computed"]
    assert again["worker"] != f"{socket.gethostname()}:{killed['pid']}"  # ran again elsewhere
    assert all(r["dask_worker"] for r in recs.values())
    # complete item folders only: no temporary (half-written) folder is left behind
    assert sorted(p.name for p in (out / "items").iterdir()) == sorted(names)
    assert_same_results(local, out, names)
