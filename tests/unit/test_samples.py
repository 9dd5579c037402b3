"""Procedural sample meshes: topology, areas, and the articulated figures' ground truth."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from spectralpose.mesh import Mesh, topology_numpy
from spectralpose.samples import (
    ArticulatedFigure,
    articulated_figure,
    capsule,
    double_torus,
    figure_joint_names,
    figure_pose_names,
    figure_poses,
    icosphere,
    open_tube,
    plane,
    torus,
)

KINDS = ("quadruped", "humanoid")

#: Unit-sphere vertices are normalized explicitly: only round-off remains.
SPHERE_ATOL = 1e-12
#: Inscribed polyhedra lose area to second order in the edge length; measured deficits at the
#: defaults: icosphere(3) 0.48%, torus() 0.46%, capsule() 0.48%. Allow 0.6%.
INSCRIBED_AREA_DEFICIT = 6e-3
#: Bending joints reshapes only the fillets: measured max/min area over the 5 standard poses
#: (10 grid seeds) is 1.7% (quadruped) and 2.1% (humanoid) at the default resolution.
POSE_AREA_SPREAD = 0.03
#: Smoothing plus Delaunay flips keep every corner angle above ~20 degrees on the figures and
#: the double torus (measured minimum 21.9 over 10 seeds); 10 degrees bounds cot by 5.7.
MIN_CORNER_ANGLE_DEG = 10.0
#: A rigid-part vertex moved back to the rest pose lies on the rest surface, so within the
#: rest mesh's chord error of a rest vertex: measured at most 0.96 mean edge lengths.
RIGID_TOLERANCE_EDGES = 1.5
#: Rigid transforms are products of a few rotations: round-off only.
TRANSFORM_ATOL = 1e-12


def corner_angles_deg(mesh: Mesh) -> np.ndarray:
    p = mesh.vertices[mesh.faces]
    out = []
    for j in range(3):
        u = p[:, (j + 1) % 3] - p[:, j]
        w = p[:, (j + 2) % 3] - p[:, j]
        cross = np.linalg.norm(np.cross(u, w), axis=1)
        out.append(np.degrees(np.arctan2(cross, np.einsum("ij,ij->i", u, w))))
    return np.stack(out, axis=1)


def signed_volume(mesh: Mesh) -> float:
    p0, p1, p2 = (mesh.vertices[mesh.faces[:, j]] for j in range(3))
    return float(np.einsum("ij,ij->i", p0, np.cross(p1, p2)).sum() / 6.0)


def assert_clean(mesh: Mesh) -> None:
    """The gate found nothing to warn about (pytest also turns warnings into errors)."""
    assert mesh.report.warnings == ()
    assert mesh.report.errors == ()


# --- primitives ------------------------------------------------------------------------------


def test_icosphere_is_a_closed_genus_0_sphere() -> None:
    mesh = icosphere(3)
    assert_clean(mesh)
    topo = topology_numpy(mesh.vertices, mesh.faces)
    assert (mesh.n_vertices, mesh.n_faces) == (642, 1280)
    assert topo.closed and topo.n_components == 1
    assert topo.euler_characteristic == 2 and topo.genus == 0
    np.testing.assert_allclose(np.linalg.norm(mesh.vertices, axis=1), 1.0, rtol=0, atol=SPHERE_ATOL)
    assert signed_volume(mesh) > 0  # outward


def test_icosphere_radius_and_area_converge() -> None:
    coarse, fine = icosphere(3, radius=2.0), icosphere(4, radius=2.0)
    np.testing.assert_allclose(np.linalg.norm(coarse.vertices, axis=1), 2.0, atol=2 * SPHERE_ATOL)
    exact = 4 * np.pi * 4.0
    deficit3, deficit4 = 1 - coarse.area / exact, 1 - fine.area / exact
    assert 0 < deficit3 < INSCRIBED_AREA_DEFICIT
    assert 0 < deficit4 < deficit3 / 3.5  # second order: a quarter per subdivision


def test_torus_has_euler_characteristic_0_and_its_area() -> None:
    mesh = torus()
    assert_clean(mesh)
    topo = topology_numpy(mesh.vertices, mesh.faces)
    assert topo.closed and topo.n_components == 1
    assert topo.euler_characteristic == 0 and topo.genus == 1
    exact = 4 * np.pi**2 * 1.0 * 0.35
    assert 0 < 1 - mesh.area / exact < INSCRIBED_AREA_DEFICIT
    assert signed_volume(mesh) > 0
    finer = torus(96, 48)
    assert 0 < 1 - finer.area / exact < (1 - mesh.area / exact) / 3.5


def test_capsule_is_genus_0_with_its_area() -> None:
    mesh = capsule(radius=0.5, length=1.0)
    assert_clean(mesh)
    topo = topology_numpy(mesh.vertices, mesh.faces)
    assert topo.closed and topo.n_components == 1 and topo.euler_characteristic == 2
    exact = 2 * np.pi * 0.5 * 1.0 + 4 * np.pi * 0.25
    assert 0 < 1 - mesh.area / exact < INSCRIBED_AREA_DEFICIT
    assert signed_volume(mesh) > 0


def test_open_tube_has_two_boundary_loops_and_prism_area() -> None:
    mesh = open_tube(32, 16, radius=0.5, length=2.0)
    assert_clean(mesh)
    topo = topology_numpy(mesh.vertices, mesh.faces)
    assert topo.n_components == 1 and topo.n_boundary_loops == 2
    assert topo.n_boundary_edges == 2 * 32
    assert topo.euler_characteristic == 0 and topo.genus == 0
    prism = 32 * 2 * 0.5 * np.sin(np.pi / 32) * 2.0  # the inscribed prism, exactly
    np.testing.assert_allclose(mesh.area, prism, rtol=1e-12)
    # outward: the normal of each face points away from the axis
    p0, p1, p2 = (mesh.vertices[mesh.faces[:, j]] for j in range(3))
    centre = (p0 + p1 + p2) / 3
    assert np.all(np.einsum("ij,ij->i", np.cross(p1 - p0, p2 - p0)[:, :2], centre[:, :2]) > 0)


def test_plane_is_a_disk_with_exact_area() -> None:
    mesh = plane(8, size=2.0)
    assert_clean(mesh)
    topo = topology_numpy(mesh.vertices, mesh.faces)
    assert topo.n_boundary_loops == 1 and topo.euler_characteristic == 1
    np.testing.assert_allclose(mesh.area, 4.0, rtol=1e-12)


def test_double_torus_is_closed_genus_2() -> None:
    mesh = double_torus()
    assert_clean(mesh)
    topo = topology_numpy(mesh.vertices, mesh.faces)
    assert topo.closed and topo.n_components == 1 and topo.n_nonmanifold_vertices == 0
    assert topo.euler_characteristic == -2 and topo.genus == 2
    assert corner_angles_deg(mesh).min() > MIN_CORNER_ANGLE_DEG
    assert signed_volume(mesh) > 0


def test_double_torus_seed_changes_only_the_triangulation() -> None:
    a, b, a_again = double_torus(24, seed=0), double_torus(24, seed=1), double_torus(24, seed=0)
    np.testing.assert_array_equal(a.vertices, a_again.vertices)
    np.testing.assert_array_equal(a.faces, a_again.faces)
    assert a.n_vertices != b.n_vertices or not np.array_equal(a.vertices, b.vertices)
    assert topology_numpy(b.vertices, b.faces).genus == 2


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: icosphere(-1), ValueError, "subdivisions: must be at least 0"),
        (lambda: icosphere(9), ValueError, "subdivisions: at most 8"),
        (lambda: icosphere(2.5), TypeError, "subdivisions: expected an integer"),
        (lambda: icosphere(radius=0.0), ValueError, "radius: must be a positive"),
        (lambda: torus(major=1.0, minor=1.5), ValueError, "minor: must be smaller than major"),
        (lambda: torus(2), ValueError, "n_major: must be at least 3"),
        (lambda: capsule(n_cap=1), ValueError, "n_cap: must be at least 2"),
        (lambda: capsule(length=-1.0), ValueError, "length: must be a positive"),
        (lambda: open_tube(n_length=0), ValueError, "n_length: must be at least 1"),
        (lambda: plane(0), ValueError, "n: must be at least 1"),
        (lambda: double_torus(minor=0.6), ValueError, "minor: must be below major / 2"),
        (lambda: double_torus(4), ValueError, "resolution: must be at least 8"),
    ],
)
def test_primitive_arguments_are_checked(call, error, match) -> None:
    with pytest.raises(error, match=match):
        call()


# --- articulated figures -----------------------------------------------------------------------


@pytest.fixture(scope="module", params=KINDS)
def poses(request: pytest.FixtureRequest) -> list[ArticulatedFigure]:
    return figure_poses(5, kind=request.param)


def test_figure_is_watertight_genus_0_and_clean(poses: list[ArticulatedFigure]) -> None:
    for fig in poses:
        assert_clean(fig.mesh)
        topo = topology_numpy(fig.mesh.vertices, fig.mesh.faces)
        assert topo.closed and topo.n_components == 1, fig.pose_name
        assert topo.genus == 0 and topo.euler_characteristic == 2, fig.pose_name
        assert topo.n_nonmanifold_vertices == 0 and topo.n_unreferenced_vertices == 0
        assert signed_volume(fig.mesh) > 0
        assert 3000 <= fig.mesh.n_vertices <= 6000  # the default resolution's size


def test_figure_triangles_keep_cotangent_weights_bounded(poses: list[ArticulatedFigure]) -> None:
    for fig in poses:
        assert corner_angles_deg(fig.mesh).min() > MIN_CORNER_ANGLE_DEG, fig.pose_name


def test_poses_are_meshed_independently(poses: list[ArticulatedFigure]) -> None:
    assert [fig.pose_name for fig in poses] == list(figure_pose_names(poses[0].kind))
    assert len({fig.mesh.n_vertices for fig in poses}) > 1
    rest, rest_again = poses[0], articulated_figure(kind=poses[0].kind, seed=7)
    assert rest_again.mesh.n_vertices != rest.mesh.n_vertices or not np.array_equal(
        rest_again.mesh.faces, rest.mesh.faces
    )
    # another grid, the same surface: areas agree to the meshing error (measured < 0.1%)
    np.testing.assert_allclose(rest_again.mesh.area, rest.mesh.area, rtol=5e-3)


def test_poses_are_near_isometric(poses: list[ArticulatedFigure]) -> None:
    areas = np.array([fig.mesh.area for fig in poses])
    assert areas.max() / areas.min() - 1 < POSE_AREA_SPREAD
    rest = poses[0]
    child = np.flatnonzero(rest.joint_parent >= 0)
    for fig in poses:  # bone lengths are kept exactly
        length = np.linalg.norm(fig.joint_positions - fig.bone_tails, axis=1)
        np.testing.assert_allclose(
            length, np.linalg.norm(rest.joint_positions - rest.bone_tails, axis=1), atol=1e-12
        )
        offset = fig.joint_positions[child] - fig.joint_positions[fig.joint_parent[child]]
        rest_offset = rest.joint_positions[child] - rest.joint_positions[rest.joint_parent[child]]
        np.testing.assert_allclose(
            np.linalg.norm(offset, axis=1), np.linalg.norm(rest_offset, axis=1), atol=1e-12
        )


def test_figure_arrays_have_documented_shapes(poses: list[ArticulatedFigure]) -> None:
    for fig in poses:
        b, n = fig.n_bones, fig.mesh.n_vertices
        assert fig.joint_names == figure_joint_names(fig.kind) and fig.joint_names[0] == "spine"
        assert fig.joint_parent.shape == (b,) and fig.joint_parent.dtype == np.int64
        assert fig.joint_parent[0] == -1
        assert np.all(fig.joint_parent[1:] >= 0)
        assert np.all(fig.joint_parent[1:] < np.arange(1, b))  # parents first
        for name in ("joint_positions", "rest_joint_positions", "bone_tails", "angles"):
            assert getattr(fig, name).shape == (b, 3) and getattr(fig, name).dtype == np.float64
        assert fig.bone_transforms.shape == (b, 4, 4)
        assert fig.joint_radii.shape == (b,) and np.all(fig.joint_radii > 0)
        assert fig.bone_of_vertex.shape == (n,) and fig.bone_of_vertex.dtype == np.int64
        assert fig.articulated.shape == (n,) and fig.articulated.dtype == np.bool_
        for name in ArticulatedFigure._ARRAYS:
            assert not getattr(fig, name).flags.writeable


def test_every_bone_owns_vertices(poses: list[ArticulatedFigure]) -> None:
    for fig in poses:
        assert fig.bone_of_vertex.min() >= 0 and fig.bone_of_vertex.max() < fig.n_bones
        assert np.all(np.bincount(fig.bone_of_vertex, minlength=fig.n_bones) > 0), fig.pose_name


def test_bone_transforms_map_rest_joints_to_posed_joints(poses: list[ArticulatedFigure]) -> None:
    for fig in poses:
        t = fig.bone_transforms
        rot = t[:, :3, :3]
        np.testing.assert_allclose(
            rot @ rot.transpose(0, 2, 1), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12
        )
        np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=TRANSFORM_ATOL)
        np.testing.assert_array_equal(t[:, 3], np.broadcast_to([0, 0, 0, 1], (fig.n_bones, 4)))
        rest_h = np.concatenate([fig.rest_joint_positions, np.ones((fig.n_bones, 1))], axis=1)
        own = np.einsum("bij,bj->bi", t, rest_h)[:, :3]
        np.testing.assert_allclose(own, fig.joint_positions, atol=TRANSFORM_ATOL)
        child = np.flatnonzero(fig.joint_parent >= 0)  # a joint moves with its parent, too
        by_parent = np.einsum("bij,bj->bi", t[fig.joint_parent[child]], rest_h[child])[:, :3]
        np.testing.assert_allclose(by_parent, fig.joint_positions[child], atol=TRANSFORM_ATOL)
    np.testing.assert_allclose(
        poses[0].bone_transforms, np.broadcast_to(np.eye(4), poses[0].bone_transforms.shape)
    )


def test_articulated_band_surrounds_the_bending_joints(poses: list[ArticulatedFigure]) -> None:
    for fig in poses:
        bending = np.flatnonzero(fig.joint_parent >= 0)
        dist = np.linalg.norm(
            fig.mesh.vertices[:, None, :] - fig.joint_positions[None, bending, :], axis=2
        )
        within = dist < fig.band * fig.joint_radii[bending]
        np.testing.assert_array_equal(fig.articulated, within.any(axis=1))
        assert np.all(within.any(axis=0)), fig.pose_name  # every bending joint has a band
        assert 0.3 < fig.articulated.mean() < 0.7, fig.pose_name  # rigid parts remain
        for i, name in enumerate(fig.joint_names):  # every limb segment keeps a rigid part
            if name.split("_")[0] in {"shoulder", "elbow", "hip", "knee"}:
                assert np.any((fig.bone_of_vertex == i) & ~fig.articulated), (fig.pose_name, name)


def test_rigid_vertices_move_with_their_bone(poses: list[ArticulatedFigure]) -> None:
    rest = poses[0].mesh
    tree = cKDTree(rest.vertices)
    edges = rest.vertices[rest.faces] - rest.vertices[np.roll(rest.faces, 1, axis=1)]
    tolerance = RIGID_TOLERANCE_EDGES * np.linalg.norm(edges, axis=2).mean()
    for fig in poses[1:]:
        rigid = ~fig.articulated
        inverse = np.linalg.inv(fig.bone_transforms[fig.bone_of_vertex[rigid]])
        back = np.einsum("nij,nj->ni", inverse[:, :3, :3], fig.mesh.vertices[rigid])
        back += inverse[:, :3, 3]
        distance, _ = tree.query(back)
        assert distance.max() < tolerance, fig.pose_name


def test_figure_is_deterministic() -> None:
    a = articulated_figure("walk", kind="humanoid", seed=3)
    b = articulated_figure("walk", kind="humanoid", seed=3)
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(a.mesh.faces, b.mesh.faces)
    np.testing.assert_array_equal(a.bone_of_vertex, b.bone_of_vertex)
    np.testing.assert_array_equal(a.articulated, b.articulated)
    np.testing.assert_array_equal(a.bone_transforms, b.bone_transforms)
    grid_free = articulated_figure("walk", kind="humanoid", seed=None)
    assert grid_free.mesh.n_vertices != a.mesh.n_vertices


def test_pose_can_be_given_by_mapping_or_array() -> None:
    names = figure_joint_names("quadruped")
    mapping = {"neck": (0.0, 0.0, 0.5), "knee_hl": (0.0, -0.4, 0.0)}
    by_map = articulated_figure(mapping, resolution=32)
    array = np.zeros((len(names), 3))
    array[names.index("neck")] = mapping["neck"]
    array[names.index("knee_hl")] = mapping["knee_hl"]
    by_array = articulated_figure(array, resolution=32)
    assert by_map.pose_name == by_array.pose_name == "custom"
    np.testing.assert_array_equal(by_map.mesh.vertices, by_array.mesh.vertices)
    np.testing.assert_array_equal(by_map.angles, array)


def test_figure_resolution_scales_the_vertex_count() -> None:
    coarse = articulated_figure(kind="humanoid", resolution=30)
    fine = articulated_figure(kind="humanoid", resolution=60)
    assert 3.5 < fine.mesh.n_vertices / coarse.mesh.n_vertices < 4.5  # ~ resolution²
    # 0.7% before the feet and nose (radius 0.05-0.065, under a cell at 30): 1.0% with them
    np.testing.assert_allclose(fine.mesh.area, coarse.mesh.area, rtol=0.015)


def test_figure_save_load_round_trip(tmp_path) -> None:
    fig = articulated_figure("look", resolution=32)
    path = tmp_path / "look.npz"
    fig.save(path)
    back = ArticulatedFigure.load(path)
    assert (back.kind, back.pose_name, back.joint_names, back.band) == (
        fig.kind,
        fig.pose_name,
        fig.joint_names,
        fig.band,
    )
    np.testing.assert_array_equal(back.mesh.vertices, fig.mesh.vertices)
    np.testing.assert_array_equal(back.mesh.faces, fig.mesh.faces)
    assert back.mesh.name == fig.mesh.name
    for name in ArticulatedFigure._ARRAYS:
        np.testing.assert_array_equal(getattr(back, name), getattr(fig, name))
        assert getattr(back, name).dtype == getattr(fig, name).dtype


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kind": "octopus"}, "kind: unknown figure kind"),
        ({"pose": "dance"}, "pose: unknown quadruped pose"),
        ({"pose": {"wing": (0, 0, 1)}}, "pose: unknown quadruped joint"),
        ({"pose": {"neck": (0, 1)}}, "pose: rotation of 'neck' must be"),
        ({"pose": np.zeros((3, 3))}, r"pose: expected a finite \(13, 3\) array"),
        ({"resolution": 8}, "resolution: must be at least 16"),
        ({"band": 0.0}, "band: must be a positive"),
        ({"kind": "humanoid", "resolution": 16}, "resolution: the humanoid .* did not mesh"),
    ],
)
def test_figure_arguments_are_checked(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        articulated_figure(**kwargs)


def test_figure_poses_count_is_checked() -> None:
    with pytest.raises(ValueError, match="n: only 5 standard humanoid poses"):
        figure_poses(6, kind="humanoid")


def test_edge_flips_refuse_an_open_mesh() -> None:
    from spectralpose.samples import _delaunay_flips

    sheet = plane(4)
    with pytest.raises(RuntimeError, match="faces: internal error, the implicit mesh is not"):
        _delaunay_flips(sheet.vertices, sheet.faces)


def test_humanoid_has_only_a_left_right_mirror() -> None:
    """Feet and nose point forward: reflected front to back, the rest pose no longer fits
    itself (without them it did, to the grid's accuracy), while left/right still does."""
    from scipy.spatial import cKDTree

    x = articulated_figure(kind="humanoid").mesh.vertices
    tree = cKDTree(x)
    left_right = tree.query(x * [1.0, -1.0, 1.0])[0]
    front_back = tree.query(x * [-1.0, 1.0, 1.0])[0]
    assert np.median(left_right) < 0.02
    assert np.quantile(front_back, 0.98) > 0.1  # the feet and the nose (~5% of the area)
