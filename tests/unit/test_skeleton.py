"""Skeleton: iso-contours, shrinking, Reeb graph, extraction, joints, export (procedural meshes)."""

from __future__ import annotations

import functools
import json
import warnings

import numpy as np
import pytest

from spectralpose import (
    Joints,
    Mesh,
    MeshQualityWarning,
    Skeleton,
    detect_joints,
    draw_skeleton,
    extract_skeleton,
    iso_contours,
    laplace_spectrum,
    reeb_graph,
    samples,
    skeleton_bending,
)
from spectralpose.skeleton import iso_contour_levels, shrink
from spectralpose.skeleton.isocontour import halfedges_of

#: Latitude circles of the geodesic sphere are inscribed polygons: the length error is second
#: order in the edge length, about 1e-2 relative at 642 vertices.
CIRCLE_RTOL = {3: 2e-2, 4: 5e-3, 5: 1.5e-3}


@functools.cache
def _figure(kind: str, pose: str):
    fig = samples.articulated_figure(pose, kind=kind)
    skel = extract_skeleton(fig.mesh, spectrum=laplace_spectrum(fig.mesh, 40))
    return fig, skel


def _leaf_bones(parent: np.ndarray) -> list[int]:
    return [b for b in range(parent.size) if b not in set(parent.tolist())]


# --- iso-contours -----------------------------------------------------------------------------


@pytest.mark.parametrize("subdivisions", [3, 4, 5])
def test_latitude_circle_length_converges(subdivisions) -> None:
    sphere = samples.icosphere(subdivisions)
    c = iso_contours(sphere, sphere.vertices[:, 2], 0.3)
    assert c.n_polylines == 1 and c.closed.all()
    want = 2 * np.pi * np.sqrt(1 - 0.3**2)
    np.testing.assert_allclose(c.lengths[0], want, rtol=CIRCLE_RTOL[subdivisions])
    np.testing.assert_allclose(c.centroids[0], [0, 0, 0.3], atol=1e-3)
    np.testing.assert_allclose(c.points[:, 2], 0.3, rtol=0, atol=1e-12)


def test_contour_on_an_open_tube_is_two_chains_across() -> None:
    tube = samples.open_tube()
    c = iso_contours(tube, tube.vertices[:, 0], 0.1)
    assert c.n_polylines == 2 and not c.closed.any()
    # each chain starts and ends on a rim
    for i in range(2):
        p = c.polyline(i)
        np.testing.assert_allclose(np.abs(p[[0, -1], 2]), 1.0, atol=1e-12)


def test_vertex_exactly_at_the_level_counts_as_above() -> None:
    sheet = samples.plane(4)
    f = np.round(sheet.vertices[:, 0] * 4)  # levels exactly at vertex columns
    c = iso_contours(sheet, f, 0.0)
    assert np.all(f[c.edges[:, 0]] < 0) and np.all(f[c.edges[:, 1]] >= 0)
    np.testing.assert_allclose(c.t, 1.0)  # the crossing sits on the vertex at the level


def test_flat_field_has_no_contour() -> None:
    sphere = samples.icosphere(1)
    c = iso_contours(sphere, np.zeros(sphere.n_vertices), 0.0)
    assert c.n_polylines == 0 and c.points.shape == (0, 3)


def test_contour_levels_equal_single_levels() -> None:
    sphere = samples.icosphere(3)
    f = sphere.vertices[:, 2] + 0.3 * sphere.vertices[:, 0] ** 2
    levels = [-0.5, 0.0, 0.25, 0.9]
    for c, level in zip(iso_contour_levels(sphere, f, levels), levels, strict=True):
        one = iso_contours(sphere, f, level)
        assert c.level == level
        for name in ("edges", "t", "points", "offsets", "closed"):
            np.testing.assert_array_equal(getattr(c, name), getattr(one, name))
    with pytest.raises(ValueError, match="levels: 1 levels are not finite"):
        iso_contour_levels(sphere, f, [0.0, np.nan])


def test_halfedges_are_built_once_per_mesh() -> None:
    sphere = samples.icosphere(2)
    assert halfedges_of(sphere) is halfedges_of(sphere)
    assert halfedges_of(sphere).n_vertices == sphere.n_vertices
    assert halfedges_of(samples.icosphere(2)) is not halfedges_of(sphere)  # keyed by identity


# --- shrinking and Reeb graph -------------------------------------------------------------------


def test_shrinking_moves_a_capsule_onto_its_axis() -> None:
    cap = samples.capsule()
    s = shrink(cap, cap.vertices[:, 2], iterations=1)
    np.testing.assert_allclose(s[:, :2], 0.0, atol=1e-12)  # symmetric rings: exact centres
    np.testing.assert_array_equal(s[np.argmax(cap.vertices[:, 2])], cap.vertices[-1])  # max stays


def test_shrinking_does_not_depend_on_the_threads() -> None:
    cap = samples.capsule(64, 16, 125)  # ~10k vertices: up to 2 threads of >= 4096 vertices
    f = cap.vertices[:, 2] + 0.05 * np.sin(3 * cap.vertices[:, 0])
    one = shrink(cap, f, iterations=2, threads=1)
    np.testing.assert_array_equal(shrink(cap, f, iterations=2, threads=4), one)
    np.testing.assert_array_equal(shrink(cap, f, iterations=2), one)
    with pytest.raises(ValueError, match="threads: expected a positive int"):
        shrink(cap, f, threads=0)


@pytest.mark.parametrize(
    ("mesh", "cycles"),
    [
        (samples.icosphere(2), 0),
        (samples.torus(), 1),
        (samples.double_torus(), 2),
        (samples.capsule(), 0),
    ],
    ids=["sphere", "torus", "double-torus", "capsule"],
)
def test_reeb_cycles_equal_genus(mesh, cycles) -> None:
    rng = np.random.default_rng(0)
    for f in (mesh.vertices @ rng.normal(size=3), rng.normal(size=mesh.n_vertices)):
        assert reeb_graph(mesh, f).betti_number == cycles


# --- skeletons --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("mesh", "cycles", "ends"),
    [
        (samples.icosphere(3), 0, 2),
        (samples.capsule(), 0, 2),
        (samples.torus(), 1, None),
        (samples.double_torus(), 2, None),
        (samples.open_tube(), 0, 2),
    ],
    ids=["sphere", "capsule", "torus", "double-torus", "open-tube"],
)
def test_skeleton_topology(mesh, cycles, ends) -> None:
    skel = extract_skeleton(mesh)
    assert skel.n_cycles == cycles
    assert skel.info["reeb_betti"] == cycles
    if ends is not None:  # a path
        assert len(skel.ends) == ends and len(skel.branches) == 0
    assert skel.node_of_vertex.min() >= 0 and skel.node_of_vertex.max() < skel.n_nodes
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    assert np.all(skel.nodes >= lo - 1e-9) and np.all(skel.nodes <= hi + 1e-9)


def test_capsule_skeleton_lies_on_the_axis() -> None:
    skel = extract_skeleton(samples.capsule())
    # the capsule is rotationally symmetric about z: the skeleton is its axis
    np.testing.assert_allclose(skel.nodes[:, :2], 0.0, atol=0.02)


def test_open_tube_path_ends_at_the_rims() -> None:
    tube = samples.open_tube()
    skel = extract_skeleton(tube, field=tube.vertices[:, 2])
    assert len(skel.ends) == 2 and skel.n_cycles == 0
    np.testing.assert_allclose(np.sort(np.abs(skel.nodes[skel.ends, 2])), 1.0, atol=0.1)


@pytest.mark.parametrize(
    ("kind", "pose"),
    [("quadruped", "rest"), ("quadruped", "walk"), ("humanoid", "rest"), ("humanoid", "wave")],
)
def test_figure_leaves_are_the_limbs(kind, pose) -> None:
    fig, skel = _figure(kind, pose)
    leaves = _leaf_bones(fig.joint_parent)
    assert len(skel.ends) == len(leaves)  # 4 legs + head + tail; 4 limbs + head
    tips = fig.bone_tails[leaves]
    d = np.linalg.norm(skel.nodes[skel.ends][:, None] - tips[None], axis=2)
    assert len(set(d.argmin(axis=1).tolist())) == len(leaves)  # one end per limb
    # within the limb's thickness of its tip (measured <= 0.05 on these figures, units ~2)
    assert d.min(axis=1).max() < 0.08
    assert skel.n_cycles == 0


@pytest.mark.parametrize(("kind", "pose"), [("quadruped", "rest"), ("humanoid", "wave")])
def test_centre_field_spreads_its_source_region(kind, pose) -> None:
    """The centre field's source spur is pruned and its vertices join the arc they meet, beyond
    that arc's field range: they once all fell into its first node (29% of the quadruped's
    vertices, 25% of the waving humanoid's); now each joins the nearest of the arc's evenly
    spaced nodes (largest node measured 0.060 and 0.044)."""
    fig, _ = _figure(kind, pose)
    skel = extract_skeleton(
        fig.mesh, field="biharmonic-centre", spectrum=laplace_spectrum(fig.mesh, 40)
    )
    assert len(skel.ends) == len(_leaf_bones(fig.joint_parent))
    assert skel.node_of_vertex.min() >= 0
    assert np.bincount(skel.node_of_vertex).max() < 0.1 * fig.mesh.n_vertices


def test_fiedler_field_is_the_papers_choice() -> None:
    fig, _ = _figure("humanoid", "rest")
    skel = extract_skeleton(fig.mesh, field="fiedler", spectrum=laplace_spectrum(fig.mesh, 8))
    assert skel.info["field"] == "fiedler" and skel.n_cycles == 0


def test_pruning_removes_branches() -> None:
    fig, skel = _figure("quadruped", "rest")
    coarse = extract_skeleton(fig.mesh, field=skel.field, prune=0.9)
    assert len(coarse.ends) < len(skel.ends)
    assert coarse.info["pruned_branches"] > 0


# --- joints -----------------------------------------------------------------------------------


def test_fallback_joints_are_branch_points_and_ends() -> None:
    _, skel = _figure("quadruped", "rest")
    j = detect_joints(skel)
    assert j.method == "skeleton-only"
    assert set(j.kind.tolist()) == {"branch", "end"}
    assert j.n_joints == len(skel.ends) + len(skel.branches)
    assert j.parent[0] == -1 and np.all(j.parent[1:] >= 0)  # one tree rooted at joint 0
    assert j.bones.shape == (j.n_joints - 1, 2)


@pytest.mark.parametrize(("kind", "pose"), [("quadruped", "walk"), ("humanoid", "wave")])
def test_articulation_peaks_find_the_true_joints(kind, pose) -> None:
    """The hook the pose analysis plugs into: an articulation signal that peaks at the true
    joints (here the ground truth's proximity to them) yields joints next to the true ones."""
    fig, skel = _figure(kind, pose)
    bending = fig.joint_parent >= 0
    dist = (
        np.linalg.norm(fig.mesh.vertices[:, None] - fig.joint_positions[bending][None], axis=2)
        / fig.joint_radii[bending]
    )
    j = detect_joints(skel, articulation=np.exp(-(dist.min(axis=1) ** 2)))
    assert j.method == "articulation"
    d = np.linalg.norm(j.positions[:, None] - fig.joint_positions[None], axis=2)
    art = j.kind == "articulation"
    assert art.sum() >= 6
    assert d[art].min(axis=1).max() < 0.2  # every peak joint next to a true joint (units ~2)
    recall = np.mean(d.min(axis=0) < 2 * fig.joint_radii)
    assert recall >= 0.8  # measured 0.85-1.0


def _bent_bar(angle: float, z0: float = 0.4):
    """A long capsule (along z) and its vertices with everything above ``z0`` turned by
    ``angle`` about the x axis through (0, 0, z0): a hinge at z0, rigid on both sides."""
    bar = samples.capsule(24, 6, 40, radius=0.25, length=4.0)
    v = bar.vertices
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    above = v[:, 2] > z0
    bent = v.copy()
    bent[above] = (v[above] - [0.0, 0.0, z0]) @ rot.T + [0.0, 0.0, z0]
    return bar, bent


def test_skeleton_bending_peaks_at_a_hinge_with_its_angle() -> None:
    """A hinge of 40° at z = 0.4: the bending peaks at the node next to it and reads the hinge's
    angle there; far from it (rigid on both sides) it reads ~0."""
    bar, bent = _bent_bar(np.radians(40.0))
    skel = extract_skeleton(bar)
    sig = skeleton_bending(skel, [bar.vertices, bent])
    assert sig.shape == (skel.n_nodes,)
    assert np.all(np.isnan(sig[skel.ends])) and np.isfinite(sig).sum() >= skel.n_nodes - 2
    peak = int(np.nanargmax(sig))
    diag = float(np.linalg.norm(np.ptp(skel.nodes, axis=0)))
    assert abs(skel.nodes[peak, 2] - 0.4) < 0.06 * diag
    assert np.degrees(sig[peak]) == pytest.approx(40.0, abs=6.0)
    far = np.abs(skel.nodes[:, 2] - 0.4) > 2.5 * 0.06 * diag  # beyond both chords' reach
    assert np.nanmax(sig[far]) < np.radians(1.0)


def test_skeleton_bending_is_rigid_invariant_and_zero_without_motion() -> None:
    from scipy.spatial.transform import Rotation

    bar, bent = _bent_bar(np.radians(25.0))
    skel = extract_skeleton(bar)
    sig = skeleton_bending(skel, [bar.vertices, bent])
    rot = Rotation.random(random_state=5).as_matrix()
    moved = bent @ rot.T + [3.0, -1.0, 2.0]
    np.testing.assert_allclose(
        skeleton_bending(skel, [bar.vertices, moved]), sig, atol=1e-9, equal_nan=True
    )
    still = skeleton_bending(skel, [bar.vertices, bar.vertices.copy(), 2.0 * bar.vertices])
    assert np.nanmax(still) < 1e-6  # a copy and a scaled copy do not bend
    # the largest change over the poses: adding a still pose changes nothing
    both = skeleton_bending(skel, [bar.vertices, bar.vertices, bent])
    np.testing.assert_allclose(both, sig, atol=1e-12, equal_nan=True)
    # a loop (the torus' skeleton: every node of degree 2) and a window longer than the loop
    torus = samples.torus(32, 12)
    ring = extract_skeleton(torus)
    assert ring.n_cycles == 1
    for window in (0.06, 1.0):
        flat = skeleton_bending(ring, [torus.vertices, torus.vertices * 1.5], window=window)
        assert np.nanmax(flat) < 1e-6


def test_bending_joints_at_the_hinge() -> None:
    """``detect_joints`` with the bending signal (through a stand-in analysis that gives the
    exact positions): one articulation joint, at the hinge; below ``min_bend`` none."""

    bar, bent = _bent_bar(np.radians(40.0))
    skel = extract_skeleton(bar)

    class Exact:  # what detect_joints reads of a PoseAnalysis, the positions exact here
        reference = bar
        signal = np.exp(-((bar.vertices[:, 2] - 0.4) ** 2) / 0.02)  # a surface signal at z0

        def matched_positions(self):
            return [bar.vertices, bent]

    j = detect_joints(skel, Exact())
    assert j.method == "articulation" and j.signal == "bending"
    art = j.positions[j.kind == "articulation"]
    assert art.shape == (1, 3)
    assert abs(art[0, 2] - 0.4) < 0.15 and np.hypot(art[0, 0], art[0, 1]) < 0.05
    assert not np.any(detect_joints(skel, Exact(), min_bend=50.0).kind == "articulation")
    surface = detect_joints(skel, Exact(), signal="surface")
    assert surface.signal == "surface"
    peaks = surface.positions[surface.kind == "articulation"]
    assert peaks.shape == (1, 3) and abs(peaks[0, 2] - 0.4) < 0.15
    # the root is the joint in the largest rigid part (part 0: the upper bar), bones follow
    z = bar.vertices[:, 2]
    Exact.parts = np.where(z > 1.0, 0, np.where(z < -0.2, 1, -1))
    j = detect_joints(skel, Exact())
    assert j.kind[0] == "end" and j.positions[0, 2] == skel.nodes[:, 2].max()
    hinge = int(np.flatnonzero(j.kind == "articulation")[0])
    assert j.parent[hinge] == 0
    assert j.parent[np.argmin(j.positions[:, 2])] == hinge
    # two bones, the upper bar (root -> hinge) and the lower one (hinge -> lower end)
    bone = j.bone_of_vertex(skel)
    assert bone.shape == (bar.n_vertices,) and set(bone.tolist()) == {0, 1}
    upper = int(np.flatnonzero(j.bones[:, 1] == hinge)[0])
    away = np.abs(z - 0.4) > 0.3
    assert np.mean((bone == upper)[away] == (z > 0.4)[away]) >= 0.97
    ball = samples.icosphere(1)
    with pytest.raises(ValueError, match="not detected on this skeleton"):
        j.bone_of_vertex(extract_skeleton(ball, field=ball.vertices[:, 0]))
    Exact.parts = np.where(z < -0.2, 0, np.where(z > 1.0, 1, -1))  # now the lower bar
    assert detect_joints(skel, Exact()).positions[0, 2] == skel.nodes[:, 2].min()


# --- errors -----------------------------------------------------------------------------------


def test_bad_arguments_raise() -> None:
    sphere = samples.icosphere(1)
    n = sphere.n_vertices
    with pytest.raises(ValueError, match=r"field: expected shape \(42,\)"):
        iso_contours(sphere, np.zeros(n + 1), 0.0)
    with pytest.raises(ValueError, match=r"field: 1 values are NaN"):
        reeb_graph(sphere, np.r_[np.nan, np.zeros(n - 1)])
    with pytest.raises(ValueError, match="level: must be finite"):
        iso_contours(sphere, np.zeros(n), np.inf)
    with pytest.raises(ValueError, match="iterations: expected 0 to 1000"):
        shrink(sphere, np.zeros(n), iterations=-1)
    with pytest.raises(TypeError, match="iterations: expected an int"):
        shrink(sphere, np.zeros(n), iterations=1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="prune: expected a fraction"):
        extract_skeleton(sphere, field=sphere.vertices[:, 0], prune=1.5)
    with pytest.raises(ValueError, match="spacing: expected a fraction"):
        extract_skeleton(sphere, field=sphere.vertices[:, 0], spacing=0)
    with pytest.raises(TypeError, match=r"mesh: expected a spectralpose\.Mesh"):
        extract_skeleton(sphere.vertices)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="field: unknown field kind"):
        extract_skeleton(sphere, field="geodesic")  # type: ignore[arg-type]
    skel = extract_skeleton(sphere, field=sphere.vertices[:, 0])
    with pytest.raises(ValueError, match=r"articulation: expected shape \(42,\)"):
        detect_joints(skel, articulation=np.zeros(3))
    with pytest.raises(ValueError, match="analysis: expected a PoseAnalysis"):
        detect_joints(skel, object())
    with pytest.raises(ValueError, match="analysis: pass either"):
        detect_joints(skel, object(), articulation=np.zeros(n))
    with pytest.raises(ValueError, match="signal: 'bending' needs the poses"):
        detect_joints(skel, articulation=np.zeros(n), signal="bending")
    with pytest.raises(ValueError, match="signal: pass analysis="):
        detect_joints(skel, signal="surface")
    with pytest.raises(ValueError, match="signal: expected 'bending' or 'surface'"):
        detect_joints(skel, signal="curvature")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="min_bend: expected an angle"):
        detect_joints(skel, articulation=np.zeros(n), min_bend=-1.0)

    class Other:  # a PoseAnalysis of another mesh
        reference = samples.icosphere(2)
        signal = np.zeros(reference.n_vertices)

        def matched_positions(self):
            return [self.reference.vertices] * 2

    with pytest.raises(ValueError, match=r"build the skeleton on analysis\.reference"):
        detect_joints(skel, Other())
    with pytest.raises(ValueError, match=r"positions\[1\]: expected finite \(42, 3\)"):
        skeleton_bending(skel, [sphere.vertices, sphere.vertices[:-1]])
    with pytest.raises(ValueError, match="positions: pass the reference"):
        skeleton_bending(skel, [sphere.vertices])
    with pytest.raises(ValueError, match="window: expected a fraction"):
        skeleton_bending(skel, [sphere.vertices] * 2, window=0.0)


def test_kernels_refuse_a_bowtie_vertex() -> None:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], dtype=float)
    f = np.array([[0, 1, 2], [0, 3, 4]])
    with pytest.warns(MeshQualityWarning):
        bowtie = Mesh.from_arrays(v, f)
    with pytest.raises(ValueError, match="vertex 0 is non-manifold"):
        iso_contours(bowtie, v[:, 0], 0.5)


def test_largest_component_with_a_warning() -> None:
    a, b = samples.icosphere(2), samples.icosphere(1, radius=0.3)
    v = np.concatenate([a.vertices, b.vertices + np.array([3.0, 0.0, 0.0])])
    f = np.concatenate([a.faces, b.faces + a.n_vertices])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        two = Mesh.from_arrays(v, f)
    with pytest.warns(MeshQualityWarning, match="2 connected components"):
        skel = extract_skeleton(two, field=v[:, 2])
    assert np.all(skel.node_of_vertex[: a.n_vertices] >= 0)
    assert np.all(skel.node_of_vertex[a.n_vertices :] == -1)


# --- export -----------------------------------------------------------------------------------


def test_save_load_and_exports(tmp_path) -> None:
    fig, skel = _figure("humanoid", "rest")
    back = Skeleton.load(skel.save(tmp_path / "skel"))
    for name in ("nodes", "edges", "node_of_vertex", "node_kind", "node_value"):
        np.testing.assert_array_equal(getattr(back, name), getattr(skel, name))
    assert back.info == skel.info
    doc = json.loads(skel.to_json())
    assert len(doc["nodes"]) == skel.n_nodes and len(doc["edges"]) == skel.edges.shape[0]
    text = skel.to_obj(tmp_path / "skel.obj").read_text()
    assert text.count("\nv ") == skel.n_nodes and text.count("\nl ") == skel.edges.shape[0]
    j = detect_joints(skel)
    jb = Joints.load(j.save(tmp_path / "joints"))
    np.testing.assert_array_equal(jb.parent, j.parent)
    assert jb.method == j.method and json.loads(j.to_json())["method"] == "skeleton-only"
    assert jb.signal == j.signal == "" and json.loads(j.to_json())["signal"] == ""
    with np.load(tmp_path / "joints.npz") as d:  # a file written before ``signal`` existed
        np.savez(tmp_path / "old.npz", **{k: d[k] for k in d.files if k != "signal"})
    assert Joints.load(tmp_path / "old.npz").signal == ""
    assert (tmp_path / "j.obj").exists() is False
    j.to_obj(tmp_path / "j.obj")
    png = draw_skeleton(fig.mesh, skel, tmp_path / "skel.png", joints=j)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    g = skel.graph
    assert g.number_of_nodes() == skel.n_nodes
    assert {g.nodes[i]["kind"] for i in g.nodes} <= {"end", "branch", "regular"}
