"""The map confidence on synthetic broken maps, and what the analysis does with a flagged pose."""

from __future__ import annotations

import numpy as np
import pytest

from spectralpose import Mesh, laplace_spectrum
from spectralpose.pose.analysis import (
    MAP_CONFIDENCE_FLAG,
    DifferentModelWarning,
    MapQualityError,
    MapQualityWarning,
    PoseAnalysis,
    analyze_poses,
)
from spectralpose.pose.correspondence import (
    geodesic_landmarks,
    map_confidence,
    map_orientation,
    nearest_neighbors,
)
from spectralpose.samples import figure_poses, icosphere
from spectralpose.spectral.embedding import unit_area_basis


@pytest.fixture(scope="module")
def rest() -> Mesh:
    return figure_poses(1, kind="quadruped", seed=0, resolution=32)[0].mesh


@pytest.fixture(scope="module")
def landmarks(rest):
    return geodesic_landmarks(rest)


def mirror_of(mesh: Mesh) -> np.ndarray:
    """The figure's left/right mirror (it is symmetric in y by construction)."""
    return nearest_neighbors(mesh.vertices * [1.0, -1.0, 1.0], mesh.vertices)[0]


def within(mesh: Mesh, match: np.ndarray, truth: np.ndarray) -> float:
    """Fraction of vertices matched within 0.05·√area of ``truth`` (a self-map's true image)."""
    err = np.linalg.norm(mesh.vertices[match] - mesh.vertices[truth], axis=1)
    return float(np.mean(err < 0.05 * np.sqrt(mesh.area)))


def test_landmarks_are_spread_and_checked(rest, landmarks):
    assert landmarks.sources.shape == (24,) and len(set(landmarks.sources.tolist())) == 24
    assert landmarks.distances.shape == (24, rest.n_vertices)
    np.testing.assert_allclose(landmarks.distances[np.arange(24), landmarks.sources], 0.0)
    with pytest.raises(ValueError, match="n: at least one landmark"):
        geodesic_landmarks(rest, 0)


def test_identity_and_an_exact_mirror_are_trusted(rest, landmarks):
    """An exact mirror counts as a correct map in the accuracy figures: it must not be flagged."""
    identity = np.arange(rest.n_vertices)
    assert map_confidence(rest, rest, identity, landmarks) == pytest.approx(1.0)
    mirror = mirror_of(rest)
    assert map_orientation(rest, rest, mirror) < -0.5
    assert map_confidence(rest, rest, mirror, landmarks) > 0.95
    # a scaled copy: the confidence is scale-free
    big = Mesh.from_arrays(rest.vertices * 3.0, rest.faces)
    assert map_confidence(rest, big, mirror, landmarks) > 0.95


def test_a_permuted_limb_loses_its_area(rest, landmarks):
    """Scrambling the matches of the vertices near the first landmarks (the ends of the legs,
    the head, the tail) leaves them out of the confidence, which follows the true fraction
    matched from below (measured: 0.939 for 0.944 matched, 0.643 for 0.720: the vertices next
    to a scrambled part lose their nearest landmarks)."""
    rng = np.random.default_rng(0)
    identity = np.arange(rest.n_vertices)
    for n, radius, flagged in ((4, 0.1, False), (8, 0.15, True)):
        region = np.flatnonzero((landmarks.distances[:n] < radius).any(axis=0))
        match = identity.copy()
        match[region] = rng.permutation(region)
        truth = within(rest, match, identity)
        conf = map_confidence(rest, rest, match, landmarks)
        assert truth - 0.12 < conf < truth + 0.03  # it estimates the fraction matched
        assert (conf < MAP_CONFIDENCE_FLAG) == flagged


def test_a_rotated_eigenfunction_pair_is_flagged(rest, landmarks):
    """A self-map through the embedding with two eigenfunctions rotated by 45°: the broken
    maps the sign search must avoid (a pose can mix a near-degenerate pair by any angle)."""
    spec = laplace_spectrum(rest, 8)
    phi = unit_area_basis(spec, 8)[:, 1:4]
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    rotated = phi.copy()
    rotated[:, 0], rotated[:, 1] = c * phi[:, 0] - s * phi[:, 1], s * phi[:, 0] + c * phi[:, 1]
    match = nearest_neighbors(phi, rotated)[0]
    identity = np.arange(rest.n_vertices)
    true = max(within(rest, match, identity), within(rest, match, mirror_of(rest)))
    assert true < 0.5
    assert map_confidence(rest, rest, match, landmarks) < MAP_CONFIDENCE_FLAG


#: Small bases keep the analyses of this file quick (the ellipsoid's map is retried and routed).
QUICK = dict(k_smooth=20, schedules=((20, 4),), jobs=1)


@pytest.fixture(scope="module")
def with_a_wrong_model():
    """Two quadruped poses and an ellipsoid: the ellipsoid's map cannot be right."""
    figs = figure_poses(2, kind="quadruped", seed=0, resolution=32)
    ball = icosphere(4)
    return [
        figs[0].mesh,
        figs[1].mesh,
        Mesh.from_arrays(ball.vertices * [2.0, 1.0, 0.6], ball.faces),
    ]


def test_on_bad_map_warn_drop_raise(with_a_wrong_model, tmp_path):
    meshes = with_a_wrong_model
    with pytest.warns(DifferentModelWarning), pytest.warns(MapQualityWarning, match=r"meshes\[2\]"):
        warned = analyze_poses(meshes, **QUICK)
    assert warned.map_confidence[0] == 1.0 and warned.map_confidence[1] > MAP_CONFIDENCE_FLAG
    assert warned.map_confidence[2] < MAP_CONFIDENCE_FLAG
    assert not warned.excluded.any()
    with (
        pytest.warns(DifferentModelWarning),
        pytest.warns(MapQualityWarning, match=r"meshes\[2\].*left out"),
    ):
        dropped = analyze_poses(meshes, **QUICK, on_bad_map="drop")
    np.testing.assert_array_equal(dropped.excluded, [False, False, True])
    carried = np.stack([dropped.mean_curvature[p][dropped.correspondence[p]] for p in (0, 1)])
    np.testing.assert_allclose(dropped.curvature_range, np.ptp(carried, axis=0))
    with pytest.warns(DifferentModelWarning), pytest.raises(MapQualityError, match=r"meshes\[2\]"):
        analyze_poses(meshes, **QUICK, on_bad_map="raise")
    with pytest.raises(ValueError, match="on_bad_map: unknown"):
        analyze_poses(meshes, on_bad_map="ignore")  # type: ignore[arg-type]
    with pytest.warns(DifferentModelWarning), pytest.raises(MapQualityError, match="every pose"):
        analyze_poses([meshes[0], meshes[2]], **QUICK, on_bad_map="drop")
    # saved and loaded with the analysis; files written before 0.3 still load
    back = PoseAnalysis.load(dropped.save(tmp_path / "d.npz"))
    np.testing.assert_array_equal(back.map_confidence, dropped.map_confidence)
    np.testing.assert_array_equal(back.excluded, dropped.excluded)
    assert back.parameters.on_bad_map == "drop"
    with np.load(tmp_path / "d.npz") as d:
        old = {k: d[k] for k in d.files if k not in ("map_confidence", "excluded")}
    np.savez(tmp_path / "old.npz", **old)
    legacy = PoseAnalysis.load(tmp_path / "old.npz")
    assert np.isnan(legacy.map_confidence).all() and not legacy.excluded.any()


def test_another_model_gets_no_isometry_repairs(with_a_wrong_model, monkeypatch):
    """The descriptor map and the near-symmetry search assume near-isometric poses: the
    ellipsoid (another model by Shape-DNA) gets no descriptor map, and the reference's
    near-symmetries are sought only when a pose of its own model is there (the quadruped's
    second pose; its sign-search map scores 0.995, so it needs no descriptor map either)."""
    import spectralpose.pose.analysis as analysis

    calls: list[int] = []
    searched: list[int] = []
    real_descr, real_sym = analysis.descriptor_correspondence, analysis._near_symmetry_maps

    def descr(reference, pose, **kw):
        calls.append(kw["pose_mesh"].n_vertices)
        return real_descr(reference, pose, **kw)

    def sym(*args):
        searched.append(1)
        return real_sym(*args)

    monkeypatch.setattr(analysis, "descriptor_correspondence", descr)
    monkeypatch.setattr(analysis, "_near_symmetry_maps", sym)
    meshes = with_a_wrong_model
    with pytest.warns(DifferentModelWarning), pytest.warns(MapQualityWarning):
        analyze_poses([meshes[0], meshes[2]], **QUICK)
    assert calls == [] and searched == []
    # the ellipsoid's confidence stays low without the repairs (as in the test above)
    with pytest.warns(DifferentModelWarning), pytest.warns(MapQualityWarning):
        a = analyze_poses(meshes, **QUICK)
    assert meshes[2].n_vertices not in calls and searched == [1]
    assert a.map_confidence[2] < MAP_CONFIDENCE_FLAG


def test_intrinsic_symmetry_of_a_pose_that_is_not_symmetric_in_space():
    """A walking figure is not mirror-symmetric in space: no principal plane gives its
    left/right symmetry, the spectral self-map does (a principal plane that fits but is wrong
    is rejected by the confidence: tests/realdata, Sumner cat poses as references)."""
    from spectralpose.pose.correspondence import intrinsic_symmetry, mirror_symmetry

    figs = figure_poses(3, kind="quadruped", seed=0, resolution=32)
    rest, bent = figs[0], figs[1]  # "walk": the left and right legs swing apart
    sym = intrinsic_symmetry(laplace_spectrum(bent.mesh, 61), bent.mesh)
    assert sym is not None
    # the truth: the rest figure's mirror, carried to the bent pose by the bones' transforms
    x = rest.mesh.vertices
    mirror = mirror_of(rest.mesh)
    carried = np.einsum(
        "nij,nj->ni", bent.bone_transforms[rest.bone_of_vertex][:, :3], np.c_[x, np.ones(len(x))]
    )
    near = nearest_neighbors(carried, bent.mesh.vertices)[0]  # each rest vertex in the pose
    sqa = np.sqrt(bent.mesh.area)
    err = np.linalg.norm(bent.mesh.vertices[sym[near]] - carried[mirror], axis=1)
    assert np.mean(err < 0.05 * sqa) > 0.9
    assert mirror_symmetry(bent.mesh) is None  # no principal plane fits (measured 0.994 matched)
