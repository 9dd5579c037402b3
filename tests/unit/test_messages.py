"""Issue 15, item 5: messages name what the user passed (files, not ``meshes[1]``), say what
was skipped and why, match the batch's statuses and counts; progress bars only on a terminal.

The command line runs in this process through :func:`spectralpose.cli.main` (stderr captured)."""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import pytest

from spectralpose import cli
from spectralpose.errors import InvalidMeshError, MeshQualityWarning
from spectralpose.mesh.io import load_mesh, save_mesh
from spectralpose.pipeline import BatchParameters, analyze_files
from spectralpose.pose.analysis import DifferentModelWarning, MapQualityWarning, analyze_poses
from spectralpose.samples import capsule, figure_poses, icosphere, torus
from spectralpose.viz.orientation import detect_up

#: Small spectra: each analysis takes a second or two on meshes of a few hundred vertices.
FAST_ARGS = ["--k", "12", "--n-dna", "6", "--k-smooth", "10", "--jobs", "1"]
FAST = BatchParameters(k=12, n_dna=6, k_smooth=10, figures=False)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A ring and a ball (two different models), a two-piece mesh, a NaN file."""
    folder = tmp_path_factory.mktemp("inputs")
    paths = {"ring": folder / "ring.off", "ball": folder / "ball.off"}
    save_mesh(paths["ring"], torus(24, 12))
    save_mesh(paths["ball"], icosphere(2))
    pill, ring = capsule(), torus(24, 12)
    two = folder / "two.off"
    faces = [*pill.faces.tolist(), *(ring.faces + pill.n_vertices).tolist()]
    two.write_text(
        f"OFF\n{pill.n_vertices + ring.n_vertices} {len(faces)} 0\n"
        + "".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in pill.vertices.tolist())
        + "".join(f"{x + 5!r} {y!r} {z!r}\n" for x, y, z in ring.vertices.tolist())
        + "".join(f"3 {a} {b} {c}\n" for a, b, c in faces)
    )
    paths["two"] = two
    paths["nan"] = folder / "nan.off"
    paths["nan"].write_text("OFF\n4 2 0\n0 0 0\n1 0 0\nnan 1 0\n0 0 1\n3 0 1 2\n3 0 2 3\n")
    return paths


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = cli.main(list(argv))
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


# --- file names, not indices ---------------------------------------------------------------------
def test_cli_warnings_name_the_files(files, tmp_path, capsys) -> None:
    ring, ball = str(files["ring"]), str(files["ball"])
    rc, _, err = run(capsys, "analyze", ring, ball, "-o", str(tmp_path / "o"), "--no-figures",
                     *FAST_ARGS)  # fmt: skip
    assert rc == 0, err
    assert f"warning: DifferentModelWarning: {ball}: Shape-DNA differs" in err
    assert "meshes[" not in err
    doc = json.loads((tmp_path / "o" / "result.json").read_text())
    assert any(w.startswith(f"DifferentModelWarning: {ball}: ") for w in doc["warnings"])


def test_a_file_of_several_pieces_is_named_in_each_warning(files, tmp_path) -> None:
    two, ring = str(files["two"]), str(files["ring"])
    doc = analyze_files([two, ring], tmp_path / "o", parameters=FAST, jobs=1)
    pieces = [w for w in doc["warnings"] if w.startswith("MeshQualityWarning")]
    assert pieces and all(w.startswith(f"MeshQualityWarning: {two}: ") for w in pieces), pieces
    assert f"MeshQualityWarning: {two}: 2 components; analysing the largest" in doc["warnings"]


def test_python_api_names_loaded_meshes_by_file_stem_and_index(files) -> None:
    from spectralpose.mesh import Mesh

    ring, ball = load_mesh(files["ring"]), load_mesh(files["ball"])
    kwargs = {"k_smooth": 10, "jobs": 1}
    # a ball is not a pose of a ring: its Shape-DNA differs and its map is flagged, both warnings
    # naming it
    for names, label in (
        (None, r"ball \(meshes\[1\]\)"),
        (["rings/a.off", "balls/b.off"], r"balls/b\.off"),
    ):
        with (
            pytest.warns(MapQualityWarning, match=rf"^{label}: its map to the reference"),
            pytest.warns(DifferentModelWarning, match=rf"^{label}: Shape-DNA differs"),
        ):
            analyze_poses([ring, ball], names=names, **kwargs)
    nameless = [Mesh.from_arrays(m.vertices, m.faces) for m in (torus(24, 12), icosphere(2))]
    with (
        pytest.warns(MapQualityWarning, match=r"^meshes\[1\]: its map to the reference"),
        pytest.warns(DifferentModelWarning, match=r"^meshes\[1\]: Shape-DNA differs"),
    ):
        analyze_poses(nameless, **kwargs)
    with pytest.raises(ValueError, match=r"names: 1 names for 2 poses; pass one name per pose"):
        analyze_poses([ring, ball], names=["a.off"], **kwargs)


def test_skeleton_warning_names_the_reference_file(files, monkeypatch) -> None:
    from spectralpose.pipeline import stages

    def refuse(mesh, *, spectrum):
        raise ValueError("field: flat")

    monkeypatch.setattr("spectralpose.skeleton.extract_skeleton", refuse)
    ring = str(files["ring"])
    with pytest.warns(UserWarning, match=rf"^skeleton: not built on {re.escape(ring)} \(Value"):
        assert stages.skeleton_stage(load_mesh(ring), None, ring) is None  # type: ignore[arg-type]


def test_too_few_vertices_names_the_smallest_file(files, tmp_path) -> None:
    ring, ball = str(files["ring"]), str(files["ball"])
    with pytest.raises(ValueError, match=rf"^k: 400 eigenpairs need more vertices than {ball}"):
        analyze_files([ring, ball], tmp_path / "o", parameters=BatchParameters(k=400))


def test_nan_error_names_the_file_once(files, tmp_path, capsys) -> None:
    nan = str(files["nan"])
    rc, _, err = run(capsys, "analyze", nan, "-o", str(tmp_path / "o"), *FAST_ARGS)
    assert rc == 1
    assert err == (
        f"error: InvalidMeshError: {nan}: vertices: 1 vertices have NaN or infinite coordinates "
        "(rows 2); remove or repair them before building the mesh\n"
    )
    with pytest.raises(InvalidMeshError, match=r"^mesh 'nan': vertices: 1 vertices have NaN"):
        from spectralpose.mesh import Mesh

        Mesh.from_arrays([[0, 0, 0], [1, 0, 0], [float("nan"), 1, 0]], [[0, 1, 2]], name="nan")


def test_gate_warnings_of_named_meshes_lead_with_the_name() -> None:
    from spectralpose.mesh import Mesh

    v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]]
    with pytest.warns(MeshQualityWarning, match=r"^mesh 'p': .*belong to no face"):
        Mesh.from_arrays(v, [[0, 1, 2]], name="p")


def test_dna_names_each_bad_file_once(files, tmp_path, capsys) -> None:
    empty = tmp_path / "empty.off"
    empty.write_text("")
    rc, out, err = run(capsys, "dna", str(files["ring"]), str(files["two"]), str(empty), "--n", "4")
    assert rc == 1  # the bad file fails alone
    lines = err.splitlines()
    assert f"error: MeshFileError: {empty}: file is empty (0 bytes, byte 0); the file was not " \
        "written completely or is not a mesh" in lines  # fmt: skip
    assert all(line.count(str(empty)) <= 1 for line in lines)
    two = str(files["two"])
    assert f"warning: {two}: 2 components; analysing the largest" in lines
    assert "ring" in out and "two" in out


# --- one pose: what was skipped and why ----------------------------------------------------------
def test_analyze_one_pose_says_what_it_skipped(files, tmp_path, capsys) -> None:
    ring = str(files["ring"])
    rc, out, err = run(capsys, "analyze", ring, "-o", str(tmp_path / "o"), "--no-figures",
                       *FAST_ARGS)  # fmt: skip
    assert rc == 0, err
    assert f"note: one pose given ({ring}): the rigidity analysis" in err
    assert "needs 2 or more poses of one model and was skipped" in err
    assert "skeleton:" in out  # what was computed is printed as usual
    rc, _, err = run(capsys, "analyze", ring, "-o", str(tmp_path / "q"), "--no-figures", "-q",
                     *FAST_ARGS)  # fmt: skip
    assert rc == 0 and err == ""  # --quiet: nothing on stderr


def test_a_model_left_with_one_readable_file_says_so(files, tmp_path) -> None:
    bad = tmp_path / "bad.off"
    bad.write_text("")
    doc = analyze_files([files["ring"], bad], tmp_path / "o", parameters=FAST, skip_bad=True)
    assert doc["kind"] == "single"
    assert (
        f"UserWarning: pose analysis: skipped: {files['ring']} is the only one of the 2 files "
        "that could be read" in " ".join(doc["warnings"])
    )


# --- batch wording and counts --------------------------------------------------------------------
def test_batch_lines_match_the_status_and_the_counts_add_up(tmp_path, capsys) -> None:
    inp = tmp_path / "in"
    for folder in ("ring", "junk", "ball"):
        (inp / folder).mkdir(parents=True)
    save_mesh(inp / "ring" / "a.off", torus(24, 12))
    save_mesh(inp / "ring" / "b.off", torus(30, 14))
    (inp / "ring" / "c.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n")  # truncated
    (inp / "junk" / "x.obj").write_text("")
    (inp / "junk" / "y.obj").write_text("hello\n")
    save_mesh(inp / "ball" / "s.off", icosphere(2))
    out = tmp_path / "out"
    argv = ["batch", str(inp), "-o", str(out), "--group-by", "folder", "--no-figures", *FAST_ARGS]
    rc, stdout, err = run(capsys, *argv)
    assert rc == 1
    lines = err.splitlines()
    assert (
        "partial: ring: ring/c.off skipped (MeshFileError: file ends before all vertices (2 of "
        "the 3 vertices declared in the header, line 4); the file is truncated or the header "
        "vertex count is wrong)"
    ) in lines
    junk = [line for line in lines if line.startswith("failed: junk: ValueError: ")]
    assert len(junk) == 1 and "x.obj" in junk[0] and "y.obj" in junk[0]  # every file's reason
    assert not any(line.startswith("failed: ring") for line in lines)
    assert stdout.splitlines()[0].startswith(
        "3 items: 1 ok, 1 partial, 1 failed; 6 files: 3 analysed, 3 not analysed "
        "(2 in failed items, 1 left out of partial items); "
    )
    b = json.loads((out / "batch.json").read_text())
    assert b["n_items"] == b["n_ok"] + b["n_partial"] + b["n_failed"] == 3
    assert b["n_meshes"] == b["n_analysed"] + b["n_reused_files"] + b["n_failed_files"] == 6
    assert b["n_failed_files"] == b["n_files_in_failed_items"] + b["n_files_left_out"]
    page = (out / "index.html").read_text()
    assert "6 (3 analysed, 3 not analysed: 2 in failed items, 1 left out of partial items)" in page
    # resumed: the ok and partial items come from the earlier run, counted as such
    rc, stdout, _ = run(capsys, *argv, "--resume")
    assert rc == 1
    assert stdout.splitlines()[0].startswith(
        "3 items: 1 ok, 1 partial, 1 failed (2 from an earlier run); 6 files: 0 analysed, "
        "3 from an earlier run, 3 not analysed (2 in failed items, 1 left out of partial items)"
    )
    b = json.loads((out / "batch.json").read_text())
    assert b["n_meshes"] == b["n_analysed"] + b["n_reused_files"] + b["n_failed_files"]


# --- SHREC07 classes hold different models: up per file --------------------------------------
def test_shrec07_items_decide_up_per_file(tmp_path, monkeypatch) -> None:
    """A four-legged model next to a lying biped: as poses of one model the biped would take the
    legs' direction; in a SHREC07 class (different models) it keeps its own longest axis."""
    import numpy as np

    from spectralpose.batch import collect_items, run_item
    from spectralpose.mesh import Mesh
    from spectralpose.viz import report

    quadruped = figure_poses(1, kind="quadruped", seed=0, resolution=22)[0].mesh
    biped = figure_poses(1, kind="humanoid", seed=0, resolution=22)[0].mesh  # seed 1 loses a hand
    lying = Mesh.from_arrays(biped.vertices @ np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]).T,
                             biped.faces)  # fmt: skip
    assert detect_up(lying).up == "+y" and detect_up(quadruped).up == "+z"
    off = tmp_path / "off"
    off.mkdir()
    save_mesh(off / "381.off", quadruped)
    save_mesh(off / "382.off", lying)
    drawn: list[list[str]] = []

    def write_figures(out, **kw):  # the pictures themselves are tested elsewhere
        drawn.append(kw["up"])
        return {}, []

    monkeypatch.setattr(report, "write_figures", write_figures)
    (item,) = collect_items(off, group_by="shrec07")
    assert item.id == "fourleg" and not item.same_model
    params = BatchParameters(k=12, n_dna=6, k_smooth=10)
    rec = run_item(item, tmp_path / "out", params)
    assert rec["status"] == "ok", rec["error"]
    doc = json.loads((tmp_path / "out" / "items" / "fourleg" / "result.json").read_text())
    rules = [(o["up"], o["rule"]) for o in doc["summary"]["orientation"]]
    assert rules == [("+z", "four legs"), ("+y", "longest axis")] and drawn == [["+z", "+y"]]
    # the same two files as poses of one model share the legs' evidence
    shared = report.orientations([quadruped, lying], None, "auto")
    assert [d.up for d in shared] == ["+z", "+z"]


# --- progress bars only on a terminal ------------------------------------------------------------
class _Terminal:
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize(
    ("argv", "tty", "shown"),
    [
        ([], False, False),
        ([], True, True),
        (["--progress"], False, True),
        (["--no-progress"], True, False),
        (["--progress", "-q"], True, False),
    ],
)
def test_progress_default_follows_the_terminal(argv, tty, shown, monkeypatch) -> None:
    args = cli.build_parser().parse_args(["analyze", "a.off", "-o", "o", *argv])
    monkeypatch.setattr(cli.sys, "stderr", _Terminal() if tty else argparse.Namespace())
    assert cli._wants_progress(args) is shown


def test_no_bar_in_a_log_unless_asked(files, tmp_path, capsys) -> None:
    ring = str(files["ring"])
    base = ["analyze", ring, "-o", str(tmp_path / "o"), "--no-figures", *FAST_ARGS]
    rc, _, err = run(capsys, *base)
    assert rc == 0 and "step" not in err and "\r" not in err
    rc, _, err = run(capsys, *base, "--progress")
    assert rc == 0 and "step" in err  # tqdm's bar, when asked for
