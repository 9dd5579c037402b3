"""Pose analysis on procedural articulated figures (independently meshed poses)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import rankdata

from spectralpose import Mesh, laplace_spectrum
from spectralpose.pose.analysis import (
    DifferentModelWarning,
    MapQualityWarning,
    PoseAnalysis,
    analyze_poses,
)
from spectralpose.pose.correspondence import map_distortion, spectral_correspondence
from spectralpose.pose.curvature import (
    HEAT_TIME,
    mean_curvature,
    smoothed_mean_curvature,
    spectral_lowpass,
)
from spectralpose.pose.rigidity import otsu_threshold, segment_parts
from spectralpose.samples import figure_poses, icosphere, torus
from spectralpose.spectral.embedding import spectral_embedding


def auc(score: np.ndarray, label: np.ndarray) -> float:
    r = rankdata(score)
    n1, n0 = label.sum(), (~label).sum()
    return float((r[label].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))


@pytest.fixture(scope="module")
def figures():
    return figure_poses(3, kind="quadruped", seed=0)


@pytest.fixture(scope="module")
def analysis(figures) -> PoseAnalysis:
    return analyze_poses([f.mesh for f in figures], jobs=2)


def test_mean_curvature_of_spheres():
    for r in (1.0, 2.5):
        h = mean_curvature(icosphere(4, radius=r))
        np.testing.assert_allclose(h, 1.0 / r, rtol=1e-3)  # cotangent formula: exact to 1e-4


def test_lowpass_is_a_projection():
    mesh = torus(40, 20)
    spec = laplace_spectrum(mesh, 30)
    f = np.random.default_rng(0).standard_normal(mesh.n_vertices)
    g = spectral_lowpass(f, spec, 30)
    np.testing.assert_allclose(spectral_lowpass(g, spec, 30), g, atol=1e-10)
    np.testing.assert_allclose(
        spectral_lowpass(spec.eigenvectors[:, 5], spec, 10), spec.eigenvectors[:, 5], atol=1e-10
    )
    with pytest.raises(ValueError, match="k_smooth"):
        spectral_lowpass(f, spec, 31)


def test_embedding_scale_invariant_and_absolute():
    mesh = torus(40, 20)
    big = Mesh.from_arrays(mesh.vertices * 4.0, mesh.faces)
    a = spectral_embedding(laplace_spectrum(mesh, 12), 8)
    b = spectral_embedding(laplace_spectrum(big, 12), 8)
    np.testing.assert_allclose(np.abs(a), np.abs(b), atol=1e-6)  # Eq. (8): scale-free
    ab = spectral_embedding(laplace_spectrum(mesh, 12), 8, absolute=True)
    assert np.all(ab >= 0)
    with pytest.raises(ValueError, match="compute a spectrum"):
        spectral_embedding(laplace_spectrum(mesh, 12), 12)


def test_correspondence_recovers_a_rigid_remesh(figures):
    """The same pose meshed twice (different grids): the map lands on the same bone."""
    from spectralpose.samples import articulated_figure

    a = figures[0]
    b = articulated_figure("rest", kind="quadruped", seed=11)
    sa, sb = laplace_spectrum(a.mesh, 60), laplace_spectrum(b.mesh, 60)
    c = spectral_correspondence(sa, sb, reference_mesh=a.mesh, pose_mesh=b.mesh)
    err = np.linalg.norm(b.mesh.vertices[c.match] - a.mesh.vertices, axis=1)
    mirrored = a.mesh.vertices * [1.0, -1.0, 1.0]  # the figure is left/right symmetric in y
    err_m = np.linalg.norm(b.mesh.vertices[c.match] - mirrored, axis=1)
    close = np.minimum(err, err_m) < 0.05 * np.sqrt(a.mesh.area)
    assert close.mean() > 0.9, close.mean()
    assert c.distortion < 0.5


def test_analysis_fields_and_signal(figures, analysis):
    n = figures[0].mesh.n_vertices
    assert len(analysis.correspondence) == 3
    np.testing.assert_array_equal(analysis.correspondence[0], np.arange(n))
    for p in range(3):
        c = analysis.correspondence[p]
        assert c.shape == (n,) and c.dtype == np.int64
        assert c.min() >= 0 and c.max() < figures[p].mesh.n_vertices
    assert np.all(analysis.curvature_range >= 0)
    np.testing.assert_allclose(
        analysis.curvature_range, analysis.curvature_max - analysis.curvature_min
    )
    assert analysis.parts.shape == (n,) and set(np.unique(analysis.parts)) >= {-1, 0}
    assert np.all(analysis.articulated == (analysis.parts == -1))
    # ground truth articulated band of the rest figure (a wide band: 47% of the surface);
    # measured AUC 0.69 (curvature range) and 0.59 (rigid-fit residual) with 3 poses
    truth = figures[0].articulated
    assert auc(analysis.curvature_range, truth) > 0.65
    assert auc(analysis.rigidity_residual, truth) > 0.55
    assert np.all(analysis.shape_dna_distance < 0.15)


def test_labels_on_every_pose(figures, analysis):
    for p in range(3):
        lab = analysis.labels_on(p)
        assert lab.shape == (figures[p].mesh.n_vertices,)
        assert set(np.unique(lab)) <= set(np.unique(analysis.parts))


def test_save_load_roundtrip(analysis, tmp_path):
    path = analysis.save(tmp_path / "a.npz")
    back = PoseAnalysis.load(path)
    np.testing.assert_array_equal(back.curvature_range, analysis.curvature_range)
    np.testing.assert_array_equal(back.parts, analysis.parts)
    assert back.parameters == analysis.parameters and back.threshold == analysis.threshold
    for a, b in zip(back.correspondence, analysis.correspondence, strict=True):
        np.testing.assert_array_equal(a, b)


def test_errors_and_different_model_warning(figures):
    with pytest.raises(ValueError, match="at least two poses"):
        analyze_poses([figures[0].mesh])
    with pytest.raises(TypeError, match=r"spectralpose\.Mesh"):
        analyze_poses([figures[0].mesh, np.zeros((3, 3))])  # type: ignore[list-item]
    with pytest.raises(ValueError, match="out of range"):
        analyze_poses([figures[0].mesh, figures[1].mesh], reference=5)
    with pytest.raises(ValueError, match="signal: unknown"):
        analyze_poses([figures[0].mesh, figures[1].mesh], signal="x")  # type: ignore[arg-type]
    # the torus' map is also flagged (tests/unit/test_map_confidence.py)
    with (
        pytest.warns(DifferentModelWarning, match="different model"),
        pytest.warns(MapQualityWarning, match=r"meshes\[1\]"),
    ):
        analyze_poses([figures[0].mesh, torus(60, 30)], jobs=1)


def test_otsu_and_parts():
    x = np.r_[np.full(100, 1.0), np.full(50, 10.0)]
    t = otsu_threshold(x)
    assert 1.0 < t < 10.0
    mesh = torus(40, 20)
    art = np.zeros(mesh.n_vertices, dtype=bool)
    ang = np.arctan2(mesh.vertices[:, 1], mesh.vertices[:, 0])
    art[np.abs(ang) < 0.3] = True
    art[np.abs(np.abs(ang) - np.pi) < 0.3] = True  # two bands cut the torus in two parts
    parts, cleaned = segment_parts(mesh, art, np.ones(mesh.n_vertices) / mesh.n_vertices)
    assert parts.max() == 1 and np.all((parts == -1) == cleaned)


def test_map_distortion_zero_for_identity(figures):
    m = figures[0].mesh
    assert map_distortion(m, m, np.arange(m.n_vertices)) == 0.0


def test_smoothed_mean_curvature_modes():
    sphere = icosphere(4, radius=2.0)
    spec = laplace_spectrum(sphere, 30)
    scalar = smoothed_mean_curvature(sphere, spec, 30, smoothing="scalar")
    np.testing.assert_allclose(scalar, 0.5, rtol=2e-3)
    # the heat step shrinks the l=1 vector fields by 1/(1 + 2t/r²), t = HEAT_TIME · 4πr²; the
    # projection on the renormalized normal keeps one factor of it
    heat = smoothed_mean_curvature(sphere, spec, 30)
    np.testing.assert_allclose(heat, 0.5 / (1.0 + 8.0 * np.pi * HEAT_TIME), rtol=2e-3)
    with pytest.raises(ValueError, match="smoothing: unknown"):
        smoothed_mean_curvature(sphere, spec, 30, smoothing="vector")
    with pytest.raises(ValueError, match="heat_time: must be positive"):
        smoothed_mean_curvature(sphere, spec, 30, heat_time=0.0)


def test_heat_smoothing_is_less_triangulation_dependent():
    """One figure meshed on two jittered grids: the heat-smoothed curvature agrees better
    (measured mean relative difference 0.016–0.018 against 0.027–0.030 for "scalar")."""
    from scipy.spatial import cKDTree

    from spectralpose.samples import articulated_figure

    a = articulated_figure("rest", kind="quadruped", seed=0).mesh
    b = articulated_figure("rest", kind="quadruped", seed=12).mesh
    sa, sb = laplace_spectrum(a, 60), laplace_spectrum(b, 60)
    j = cKDTree(b.vertices).query(a.vertices)[1]
    diff = {}
    for mode in ("heat", "scalar"):
        ha = smoothed_mean_curvature(a, sa, 60, smoothing=mode)
        hb = smoothed_mean_curvature(b, sb, 60, smoothing=mode)[j]
        diff[mode] = np.abs(ha - hb).mean() / np.abs(ha).mean()
    assert diff["heat"] < 0.025 < diff["scalar"], diff


def test_retry_helpers_rotate_within_near_degenerate_pairs():
    from spectralpose.pose.analysis import _near_degenerate_pairs, _rotated

    sphere = icosphere(3)
    spec = laplace_spectrum(sphere, 12)
    # l = 1 at non-constant indices 0-2, l = 2 from 3 on: the non-overlapping pairs (0, 1), (3, 4)
    assert _near_degenerate_pairs(spec, spec, 5) == [0, 3]
    rot = _rotated(spec, (0,), (0.3,))
    v = rot.eigenvectors
    gram = v.T @ (spec.mass[:, None] * v)
    np.testing.assert_allclose(gram, np.eye(spec.k), atol=1e-9)  # still M-orthonormal
    np.testing.assert_array_equal(v[:, 3:], spec.eigenvectors[:, 3:])
    assert not np.allclose(v[:, 1], spec.eigenvectors[:, 1])


def test_symmetric_reference_searches_every_pose(figures, monkeypatch):
    """A reference with a degenerate eigenspace (a surface of revolution) gets the wide search
    for every pose, even with two poses; an asymmetric figure gets none of it."""
    import spectralpose.pose.analysis as analysis_module
    from spectralpose.pose.analysis import _has_degenerate_pair
    from spectralpose.samples import capsule

    tube = capsule()
    assert _has_degenerate_pair(laplace_spectrum(tube, 8), 5)
    assert not _has_degenerate_pair(laplace_spectrum(figures[0].mesh, 8), 5)
    calls = []
    original = analysis_module._match

    def counting(*args):
        calls.append(args[5:8])  # d_init, pairs, angles (a plain match: 4, (), ())
        return original(*args)

    monkeypatch.setattr(analysis_module, "_match", counting)
    bent = Mesh.from_arrays(tube.vertices * [1.0, 1.1, 0.95], tube.faces)
    a = analyze_poses([tube, bent], k_smooth=20, jobs=1)
    retries = [c for c in calls if c != (4, (), ())]
    assert retries and all(d == 5 for d, _, _ in retries)
    assert {angles for _, _, angles in retries} >= {(0.0,), (np.pi / 8,)}  # the rotations
    assert a.map_distortion[1] < 0.1
    calls.clear()
    analyze_poses([f.mesh for f in figures[:2]], k_smooth=20, jobs=1)
    assert calls == [(4, (), ())]  # one plain match, no retry


def _kabsch_residuals_twin(reference: Mesh, pose: np.ndarray, size: int) -> np.ndarray:
    """Slow twin of ``rigid_fit_residuals``: an explicit best rotation-or-reflection per vertex."""
    from spectralpose.pose.rigidity import _neighbourhoods

    nbr = _neighbourhoods(reference, size)
    out = np.empty(reference.n_vertices)
    for i, idx in enumerate(nbr):
        xc = reference.vertices[idx] - reference.vertices[idx].mean(axis=0)
        yc = pose[idx] - pose[idx].mean(axis=0)
        u, _, vt = np.linalg.svd(xc.T @ yc)
        resid = yc - xc @ (u @ vt)
        out[i] = np.sqrt(np.mean(np.sum(resid**2, axis=1)) / np.mean(np.sum(xc**2, axis=1)))
    return out


def test_rigid_fit_residuals_closed_form_matches_explicit_kabsch():
    from scipy.spatial.transform import Rotation

    from spectralpose.pose.rigidity import rigid_fit_residuals

    sphere = icosphere(2)
    rng = np.random.default_rng(7)
    rot = Rotation.random(random_state=3).as_matrix()
    moved = sphere.vertices @ rot.T * np.array([1.0, 1.0, -1.0]) + [0.3, -2.0, 5.0]
    bent = sphere.vertices + 0.05 * rng.standard_normal(sphere.vertices.shape)
    bent[:, 2] += 0.4 * sphere.vertices[:, 0] ** 2  # a smooth non-rigid bend
    res = rigid_fit_residuals(sphere, [moved, bent], size=12)
    assert res.shape == (2, sphere.n_vertices)
    # a rotation composed with a reflection is a rigid motion up to O(3): residual ~ 0
    assert res[0].max() < 1e-6
    np.testing.assert_allclose(res[1], _kabsch_residuals_twin(sphere, bent, 12), rtol=1e-9)
    assert res[1].min() > 0.01


def test_joints_from_the_analysis_of_procedural_poses(figures, analysis):
    """The whole chain on unregistered procedural poses: every articulation joint lies next to a
    true bending joint (within two joint radii), with either signal. Measured on these 3
    quadruped poses: the skeleton's bending (the default) 6 articulation joints, all next to a
    true one, 8 of the 12 true joints found; the surface signal (the curvature range carried to
    the skeleton) 5, all next to a true one, 8 of 12. (Before the maps' full-resolution polish,
    8 and 7 joints: the old maps' errors on the lower legs, 0.015·√area, bent the skeleton by
    32° at the front left elbow and the hind left knee, where the true correspondence bends it
    by 14° and 8°, as the polished maps do, under the 15° a joint needs.)"""
    from spectralpose import detect_joints, extract_skeleton

    fig = figures[0]
    skel = extract_skeleton(analysis.reference)
    bending = fig.joint_parent >= 0
    for signal, n_art, recall in (("bending", 6, 0.65), ("surface", 5, 0.6)):
        joints = detect_joints(skel, analysis, signal=None if signal == "bending" else signal)
        assert joints.method == "articulation" and joints.signal == signal
        d = np.linalg.norm(joints.positions[:, None] - fig.joint_positions[bending][None], axis=2)
        d /= fig.joint_radii[bending][None]
        art = joints.kind == "articulation"
        assert art.sum() >= n_art, signal
        assert np.all(d[art].min(axis=1) < 2.0), signal
        assert np.mean(d.min(axis=0) < 2.0) >= recall, signal
        # rooted in the largest rigid part, here the trunk: its 50 nearest vertices are spine's
        near = np.argsort(np.linalg.norm(fig.mesh.vertices - joints.positions[0], axis=1))[:50]
        assert np.bincount(fig.bone_of_vertex[near]).argmax() == 0, signal
    # the default joints' bones as a rigid segmentation: most vertices of each of ours are one
    # true bone's (measured 0.81 of the vertices; 17 bones against 13: branch points split the
    # trunk)
    ours = detect_joints(skel, analysis).bone_of_vertex(skel)
    assert np.all(ours >= 0)
    purity = sum(np.bincount(fig.bone_of_vertex[ours == b]).max() for b in np.unique(ours))
    assert purity / ours.size >= 0.75
