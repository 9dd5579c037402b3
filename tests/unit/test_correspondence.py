"""Nearest neighbours and refinement schedules of the spectral correspondence."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from spectralpose.pose.correspondence import KDTREE_MAX_DIM, _schedule_ks, nearest_neighbors

#: float32 GEMM: a near-tie may resolve to the other point; its distance stays this close
NN_DISTANCE_RTOL = 1e-4


@pytest.mark.parametrize("dim", [3, KDTREE_MAX_DIM + 1, 20, 61])
def test_nearest_neighbors_matches_a_kdtree(dim):
    rng = np.random.default_rng(dim)
    points = rng.standard_normal((3000, dim))
    queries = rng.standard_normal((700, dim))
    idx, dist = nearest_neighbors(queries, points, chunk=64)
    true_dist, true_idx = cKDTree(points).query(queries)
    assert idx.dtype == np.int64 and idx.shape == (700,)
    np.testing.assert_allclose(dist, np.linalg.norm(queries - points[idx], axis=1), rtol=1e-12)
    np.testing.assert_allclose(dist, true_dist, rtol=NN_DISTANCE_RTOL)
    assert np.mean(idx == true_idx) > 0.99


def test_schedule_steps_are_fine_only_at_low_k():
    assert _schedule_ks(5, 60, 4) == list(range(9, 58, 4)) + [60]
    ks = _schedule_ks(5, 40, 2)
    assert ks[:8] == list(range(7, 22, 2)) and ks[-1] == 40
    assert np.all(np.diff(ks)[8:] <= 4) and np.all(np.diff(ks) > 0)
    assert _schedule_ks(5, 5, 2) == []


def test_two_schedules_return_the_winners_own_map():
    """The schedules are compared on a subsample; the winner then runs on the whole sample
    from the same start, so its map is exactly the one that schedule alone gives."""
    from spectralpose import laplace_spectrum
    from spectralpose.pose.correspondence import spectral_correspondence
    from spectralpose.samples import figure_poses

    figs = figure_poses(2, kind="quadruped", seed=0, resolution=32)
    meshes = [f.mesh for f in figs]
    spectra = [laplace_spectrum(m, 61) for m in meshes]
    schedules = ((60, 4), (40, 2))
    both = spectral_correspondence(*spectra, reference_mesh=meshes[0], pose_mesh=meshes[1])
    k_final = both.functional_map.shape[0]
    winner = next(s for s in schedules if s[0] == k_final)
    alone = spectral_correspondence(
        *spectra, reference_mesh=meshes[0], pose_mesh=meshes[1], schedules=(winner,)
    )
    np.testing.assert_array_equal(both.match, alone.match)
    np.testing.assert_array_equal(both.functional_map, alone.functional_map)
    assert both.distortion == alone.distortion


@pytest.fixture(scope="module")
def quadruped_pair():
    """Two quadruped poses, their spectra and the true map (each reference vertex carried by
    its bone, then the nearest pose vertex)."""
    from spectralpose import laplace_spectrum
    from spectralpose.samples import figure_poses

    figs = figure_poses(2, kind="quadruped", seed=0, resolution=32)
    meshes = [f.mesh for f in figs]
    x = meshes[0].vertices
    t = figs[1].bone_transforms[figs[0].bone_of_vertex]
    moved = np.einsum("nij,nj->ni", t[:, :3, :3], x) + t[:, :3, 3]
    truth = nearest_neighbors(moved, meshes[1].vertices)[0]
    return meshes, [laplace_spectrum(m, 61) for m in meshes], truth


def _within(meshes, match, truth) -> float:
    err = np.linalg.norm(meshes[1].vertices[match] - meshes[1].vertices[truth], axis=1)
    return float(np.mean(err < 0.05 * np.sqrt(meshes[1].area)))


#: Measured: a leg's worth (15% of the area) of the true map scrambled leaves 0.85 of the
#: vertices matched; refined from there, 0.99 (floor 0.95).
REFINED_FLOOR = 0.95


def test_refinement_from_a_broken_map_repairs_it(quadruped_pair):
    """ZoomOut started from a map that is right in the large but scrambled on a limb."""
    from spectralpose.pose.correspondence import refine_correspondence

    meshes, spectra, truth = quadruped_pair
    rng = np.random.default_rng(0)
    ball = np.argsort(
        np.linalg.norm(meshes[0].vertices - meshes[0].vertices[rng.integers(1000)], axis=1)
    )
    ball = ball[: int(0.15 * meshes[0].n_vertices)]
    broken = truth.copy()
    broken[ball] = truth[rng.permutation(ball)]
    assert _within(meshes, broken, truth) < 0.9
    c = refine_correspondence(*spectra, broken, reference_mesh=meshes[0], pose_mesh=meshes[1])
    assert c.match.shape == truth.shape and c.match.dtype == np.int64
    assert _within(meshes, c.match, truth) >= REFINED_FLOOR


def test_refinement_checks_the_start_map(quadruped_pair):
    from spectralpose.pose.correspondence import refine_correspondence

    meshes, spectra, truth = quadruped_pair
    for bad in (truth[:-1], np.full_like(truth, meshes[1].n_vertices)):
        with pytest.raises(ValueError, match=r"match: expected .* pose vertex indices"):
            refine_correspondence(*spectra, bad, reference_mesh=meshes[0], pose_mesh=meshes[1])
    for k in (1, 61):
        with pytest.raises(ValueError, match=r"k_start: the start's functional map needs 2 to"):
            refine_correspondence(
                *spectra, truth, reference_mesh=meshes[0], pose_mesh=meshes[1], k_start=k
            )


def test_near_symmetries_of_the_humanoid_are_distinct_self_maps():
    """The humanoid, front and back told apart only by its feet and nose, has near-isometric
    self-maps besides its left/right mirror (measured: 3, at confidence 0.85-1.0): each a
    different map, none the identity, the left/right mirror (orientation-reversing) first."""
    from spectralpose import laplace_spectrum
    from spectralpose.pose.correspondence import (
        NEAR_SYMMETRY_CONFIDENCE,
        geodesic_landmarks,
        map_confidence,
        map_orientation,
        maps_agree,
        near_symmetries,
    )
    from spectralpose.samples import figure_poses

    human = figure_poses(1, kind="humanoid", seed=0)[0].mesh
    lm = geodesic_landmarks(human)
    syms = near_symmetries(laplace_spectrum(human, 61), human, lm)
    assert len(syms) >= 2
    assert all(s.shape == (human.n_vertices,) and s.dtype == np.int64 for s in syms)
    assert map_orientation(human, human, syms[0]) < 0
    assert not any(maps_agree(human, s, np.arange(human.n_vertices)) for s in syms)
    assert not any(maps_agree(human, a, b) for i, a in enumerate(syms) for b in syms[i + 1 :])
    assert min(map_confidence(human, human, s, lm) for s in syms) >= NEAR_SYMMETRY_CONFIDENCE


def test_the_near_symmetry_search_gives_the_intrinsic_symmetrys_self_map():
    """The analysis takes the intrinsic symmetry's spectral candidate from the near-symmetry
    search instead of computing it again: the search's first self-map is that very map (the
    same sign search and refinement; more starts only add the next patterns), also from the
    truncated spectrum the workers read."""
    from spectralpose import laplace_spectrum
    from spectralpose.pose.correspondence import (
        _near_symmetries,
        _scored_symmetry,
        geodesic_landmarks,
        spectral_correspondence,
    )
    from spectralpose.samples import figure_poses

    human = figure_poses(1, kind="humanoid", seed=0)[0].mesh
    full = laplace_spectrum(human, 80)
    lm = geodesic_landmarks(human)
    first = _near_symmetries(full.truncated(full.n_zero + 61), human, lm)[2]
    alone = spectral_correspondence(
        full, full, reference_mesh=human, pose_mesh=human, exclude_identity=True
    ).match
    np.testing.assert_array_equal(first, alone)
    sym, conf = _scored_symmetry(full, human, lm, first)
    assert sym is not None and conf >= 0.9  # the humanoid's left/right symmetry, found


def test_descriptor_error_ranks_the_true_map_first(quadruped_pair):
    """Wave-kernel signatures carried by the true map barely change; a leg's worth of matches
    scrambled changes them, and the mirror image, an isometry, is nearly as good as the map
    itself (measured: true 0.057, mirror 0.063, the mirror being a reflection of the mesh's
    vertices, scrambled 0.089)."""
    from spectralpose.pose.correspondence import descriptor_error

    meshes, spectra, truth = quadruped_pair
    x = meshes[0].vertices
    rng = np.random.default_rng(1)
    ball = np.argsort(np.linalg.norm(x - x[rng.integers(len(x))], axis=1))
    ball = ball[: int(0.15 * len(x))]
    broken = truth.copy()
    broken[ball] = truth[rng.permutation(ball)]
    lr = nearest_neighbors(x * [1.0, -1.0, 1.0], x)[0]
    e_true = descriptor_error(*spectra, truth)
    e_broken = descriptor_error(*spectra, broken)
    e_mirror = descriptor_error(*spectra, truth[lr])
    assert 0.0 <= e_true < 0.8 * e_broken
    assert abs(e_mirror - e_true) < 0.2 * e_true and e_mirror < 0.8 * e_broken
    assert descriptor_error(spectra[0], spectra[0], np.arange(len(x))) == 0.0
    for bad in (truth[:-1], truth + meshes[1].n_vertices, truth.astype(float)):
        with pytest.raises(ValueError, match=r"match: "):
            descriptor_error(*spectra, bad)


def test_preferred_map_by_confidence_then_descriptors():
    """Confidences at least the confidence's own error apart rank two maps; closer, the
    lower descriptor error wins, whichever map came first."""
    from dataclasses import replace

    from spectralpose.pose.analysis import AMBIGUITY_MARGIN, _preferred
    from spectralpose.pose.correspondence import Correspondence

    base = Correspondence(np.zeros(3, dtype=np.int64), np.eye(2), np.ones(1), 0.0)
    a = replace(base, confidence=0.9, descriptor_error=0.2)
    b = replace(base, confidence=0.9 - AMBIGUITY_MARGIN / 2, descriptor_error=0.1)
    assert _preferred(a, b) is b and _preferred(b, a) is b
    c = replace(b, confidence=0.9 - 1.5 * AMBIGUITY_MARGIN)
    assert _preferred(a, c) is a and _preferred(c, a) is a


def test_disagreement_counts_a_mirror_image_as_agreeing(quadruped_pair):
    """The ambiguity test compares maps as the accuracy figures do: a map and its mirror image
    agree; a map and one with a limb scrambled disagree on about that limb."""
    from spectralpose.pose.analysis import _disagreement

    meshes, _, truth = quadruped_pair
    x = meshes[0].vertices
    lr = nearest_neighbors(x * [1.0, -1.0, 1.0], x)[0]
    assert _disagreement(meshes[1], truth, truth[lr], lr) < 0.05
    assert _disagreement(meshes[1], truth, truth[lr], None) > 0.5
    leg = np.flatnonzero((x[:, 2] < 0.5) & (x[:, 0] > 0) & (x[:, 1] > 0))  # the front left leg
    scrambled = truth.copy()
    scrambled[leg] = truth[np.random.default_rng(0).permutation(leg)]
    d = _disagreement(meshes[1], truth, scrambled, lr)
    assert 0.5 * leg.size / x.shape[0] < d <= leg.size / x.shape[0]


def test_a_choice_the_descriptors_contradict_is_capped(quadruped_pair):
    """A map chosen by its confidence over a rival that carries the descriptors better is
    capped at 1 - D/2 (D: where the two disagree); a rival that does not carry them better,
    one the confidence cannot rank, or the chosen map's own mirror image leave it alone."""
    from dataclasses import replace

    from spectralpose.pose.analysis import (
        AMBIGUITY_MARGIN,
        DESCRIPTOR_MARGIN,
        _cap_contradicted,
        _disagreement,
    )
    from spectralpose.pose.correspondence import Correspondence

    meshes, _, truth = quadruped_pair
    x = meshes[0].vertices
    lr = nearest_neighbors(x * [1.0, -1.0, 1.0], x)[0]
    leg = np.flatnonzero((x[:, 2] < 0.5) & (x[:, 0] > 0) & (x[:, 1] > 0))
    wrong = truth.copy()
    wrong[leg] = truth[np.random.default_rng(1).permutation(leg)]
    base = Correspondence(wrong, np.eye(2), np.ones(1), 0.0, confidence=0.99, descriptor_error=0.2)
    rival = replace(
        base, match=truth, confidence=0.99 - 1.5 * AMBIGUITY_MARGIN, descriptor_error=0.1
    )
    poses = [meshes[0], meshes[1]]
    d = _disagreement(meshes[1], wrong, truth, lr)
    assert d > 0.5 * leg.size / x.shape[0]
    (capped,) = _cap_contradicted([base], [rival], [1], poses, lr)
    assert capped.confidence == pytest.approx(1.0 - d / 2) and capped.confidence < 0.99
    assert np.array_equal(capped.match, wrong)  # the choice stays, only its confidence falls
    unsure = [
        replace(rival, descriptor_error=0.2 * (1 - DESCRIPTOR_MARGIN / 2)),  # not better enough
        replace(rival, confidence=0.99 - AMBIGUITY_MARGIN / 2),  # within the confidence's error
        replace(rival, match=wrong[lr]),  # the chosen map's mirror image: no disagreement
    ]
    for r in unsure:
        assert _cap_contradicted([base], [r], [1], poses, lr)[0].confidence == 0.99
    assert _cap_contradicted([base], [None], [1], poses, lr)[0] is base


def test_a_mirrored_map_without_a_symmetry_to_vouch_for_it_meets_the_descriptor_map(
    quadruped_pair,
):
    """A first map that is a mirror image gets the descriptor map as a rival when the
    reference's left/right symmetry is unknown (it could be any orientation-reversing map);
    when the symmetry is known and the only one, nothing runs."""
    from spectralpose.pose.analysis import _check_mirrored, _Runner
    from spectralpose.pose.correspondence import Correspondence, geodesic_landmarks, map_confidence

    meshes, spectra, truth = quadruped_pair
    x = meshes[0].vertices
    lr = nearest_neighbors(x * [1.0, -1.0, 1.0], x)[0]
    lm = geodesic_landmarks(meshes[0])
    mirrored = Correspondence(
        truth[lr],
        np.eye(2),
        np.ones(1),
        0.0,
        confidence=map_confidence(meshes[0], meshes[1], truth[lr], lm),
        descriptor_error=1.0,  # as bad as can be: the descriptor map must win
    )
    args = ([1], [True], spectra, meshes, 0, ((40, 2),), lm)
    with _Runner(1, 1) as runner:
        kept, rivals = _check_mirrored([mirrored], [None], *args, (lr, [], None), runner)
        assert kept[0] is mirrored and rivals[0] is None
        kept, rivals = _check_mirrored([mirrored], [None], *args, (None, [], None), runner)
    assert rivals[0] is mirrored and kept[0] is not mirrored
    assert _within(meshes, kept[0].match, truth) > 0.9  # the direct map, right


def test_the_polish_grows_the_basis_on_every_vertex(quadruped_pair):
    """From the refinement's map (60 functions; mean error 0.0107·√area) the polish to 120
    moves it closer to the truth (mean error down, matched fraction not down); a basis it
    cannot grow returns the map as is; a malformed map is refused."""
    from spectralpose import laplace_spectrum
    from spectralpose.pose.correspondence import polish_correspondence, spectral_correspondence

    meshes, _, truth = quadruped_pair
    spectra = [laplace_spectrum(m, 121) for m in meshes]
    start = spectral_correspondence(*spectra, reference_mesh=meshes[0], pose_mesh=meshes[1]).match
    polished = polish_correspondence(*spectra, start, pose_mesh=meshes[1])
    y, x = meshes[1].vertices, meshes[0].vertices
    lr = nearest_neighbors(x * [1.0, -1.0, 1.0], x)[0]

    def errors(m):  # to the true vertex or its mirror, as the accuracy figures count
        d = np.minimum(
            np.linalg.norm(y[m] - y[truth], axis=1), np.linalg.norm(y[m] - y[truth[lr]], axis=1)
        )
        return d / np.sqrt(meshes[1].area)

    assert errors(polished).mean() < 0.95 * errors(start).mean()  # measured 0.91
    assert np.mean(errors(polished) < 0.05) >= np.mean(errors(start) < 0.05)
    assert polished.dtype == np.int64 and polished.shape == start.shape
    same = polish_correspondence(*spectra, start, k=60)
    assert np.array_equal(same, start)
    for bad in (start[:-1], start + meshes[1].n_vertices):
        with pytest.raises(ValueError, match=r"match: expected"):
            polish_correspondence(*spectra, bad)


def test_several_starts_keep_the_most_confident_map(quadruped_pair):
    """With starts, each of the best sign patterns is refined and the most confident map (ties
    within START_TIE broken by distortion) is returned: never less confident than one start."""
    from spectralpose.pose.correspondence import (
        START_TIE,
        geodesic_landmarks,
        map_confidence,
        spectral_correspondence,
    )

    meshes, spectra, truth = quadruped_pair
    lm = geodesic_landmarks(meshes[0])
    kw = {"reference_mesh": meshes[0], "pose_mesh": meshes[1]}
    one = spectral_correspondence(*spectra, **kw)
    three = spectral_correspondence(*spectra, starts=3, landmarks=lm, **kw)
    assert three.confidence == pytest.approx(map_confidence(meshes[0], meshes[1], three.match, lm))
    assert three.confidence >= map_confidence(meshes[0], meshes[1], one.match, lm) - START_TIE
    x = meshes[0].vertices
    lr = nearest_neighbors(x * [1.0, -1.0, 1.0], x)[0]  # the map may come out mirrored
    assert max(_within(meshes, three.match, truth), _within(meshes, three.match, truth[lr])) >= (
        REFINED_FLOOR
    )


def test_commutator_normal_is_the_commutativity_energy():
    """``vec(C)ᵀ H vec(C) = Σ_f ‖C B_f − A_f C‖²`` for the functional map's normal matrix."""
    from spectralpose.pose.correspondence import _commutator_normal

    rng = np.random.default_rng(0)
    b, a, c = rng.normal(size=(3, 5, 5)), rng.normal(size=(3, 5, 5)), rng.normal(size=(5, 5))
    x = c.reshape(-1, order="F")
    energy = sum(np.sum((c @ bf - af @ c) ** 2) for bf, af in zip(b, a, strict=True))
    assert x @ _commutator_normal(b, a) @ x == pytest.approx(energy, rel=1e-12)


@pytest.fixture(scope="module")
def humanoid_star():
    """The procedural humanoid's rest pose and its "star" pose (vertex order shuffled as in
    ``benchmarks/bench_correspondence.py``), their spectra, the star's true position of each
    reference vertex and the reference's left/right mirror."""
    from spectralpose import Mesh, laplace_spectrum
    from spectralpose.samples import figure_poses

    figs = figure_poses(5, kind="humanoid", seed=0)
    rng = np.random.default_rng(100)
    perms = [rng.permutation(f.mesh.n_vertices) for f in figs[1:]]
    star, perm = figs[4], perms[3]
    pose = Mesh.from_arrays(star.mesh.vertices[perm], np.argsort(perm)[star.mesh.faces])
    ref = figs[0].mesh
    x = ref.vertices
    t = star.bone_transforms[figs[0].bone_of_vertex]
    truth = np.einsum("nij,nj->ni", t[:, :3, :3], x) + t[:, :3, 3]
    mirror = nearest_neighbors(x * [1.0, -1.0, 1.0], x)[0]
    meshes = [ref, pose]
    return meshes, [laplace_spectrum(m, 61) for m in meshes], truth, mirror


def _matched(pose, match, truth, mirror) -> float:
    """Fraction of reference vertices within 0.05·√area of the truth or of its mirror."""
    got = pose.vertices[match]
    e = np.minimum(np.linalg.norm(got - truth, axis=1), np.linalg.norm(got - truth[mirror], axis=1))
    return float(np.mean(e < 0.05 * np.sqrt(pose.area)))


#: The humanoid's star (feet and nose forward; the reference and the pose front/back alike but
#: for them): measured with this file's fixture (``/tmp``-free, 61 eigenpairs), the sign
#: search's map goes front to back, 0.275 of the vertices matched (ceiling 0.5); the
#: descriptor-initialised map 0.999 (floor 0.95), at the higher confidence (0.972 against
#: 0.939), so the pose analysis' first pass keeps it (benchmarks/RESULTS.md, "Descriptor-
#: initialised maps next to the sign search").
SIGN_SEARCH_BROKEN_BELOW = 0.5
DESCRIPTOR_FLOOR = 0.95


def test_descriptor_start_repairs_what_the_sign_search_breaks(humanoid_star):
    from spectralpose.pose.analysis import _match
    from spectralpose.pose.correspondence import (
        descriptor_correspondence,
        geodesic_landmarks,
        spectral_correspondence,
    )

    meshes, spectra, truth, mirror = humanoid_star
    kw = {"reference_mesh": meshes[0], "pose_mesh": meshes[1]}
    sign = spectral_correspondence(*spectra, **kw)
    assert _matched(meshes[1], sign.match, truth, mirror) < SIGN_SEARCH_BROKEN_BELOW
    descr = descriptor_correspondence(*spectra, **kw)
    assert descr.match.shape == (meshes[0].n_vertices,) and descr.match.dtype == np.int64
    assert _matched(meshes[1], descr.match, truth, mirror) >= DESCRIPTOR_FLOOR
    # the pose analysis' first pass: both maps, the more confident kept
    lm = geodesic_landmarks(meshes[0])
    both, rival = _match(*spectra, *meshes, ((60, 4), (40, 2)), 4, (), (), lm, True)
    alone, none = _match(*spectra, *meshes, ((60, 4), (40, 2)), 4, (), (), lm, False)
    assert none is None and rival is not None
    assert _matched(meshes[1], alone.match, truth, mirror) < SIGN_SEARCH_BROKEN_BELOW
    assert _matched(meshes[1], both.match, truth, mirror) >= DESCRIPTOR_FLOOR
    assert both.confidence > alone.confidence


def test_descriptor_map_checks_its_size(humanoid_star):
    from spectralpose.pose.correspondence import descriptor_functional_map

    meshes, spectra, _, _ = humanoid_star
    for k in (1, 62):
        with pytest.raises(ValueError, match=r"k: the functional map needs 2 to 61 eigenpairs"):
            descriptor_functional_map(*spectra, *meshes, k=k)


#: Measured on the quadruped pair (3.6k vertices, aligned by the true map's functional map):
#: with every fourth pose vertex as the coarse level, 0.94 of the hits are the exact search's,
#: and the mean distance is 0.6% longer.
SUBSAMPLE_EXACT = 0.9


def test_two_level_search_is_exact_on_the_whole_sample_and_close_on_a_subsample(quadruped_pair):
    from spectralpose.pose.correspondence import _local_candidates, two_level_nearest
    from spectralpose.spectral.embedding import unit_area_basis

    meshes, spectra, truth = quadruped_pair
    a = unit_area_basis(spectra[0], 30)
    b = unit_area_basis(spectra[1], 30)
    w = spectra[0].mass / spectra[0].area
    b = b @ (a.T @ (w[:, None] * b[truth])).T  # aligned by the true map's functional map
    local = _local_candidates(meshes[1].vertices)
    assert local.shape == (meshes[1].n_vertices, 32)
    assert np.array_equal(local[:, 0], np.arange(meshes[1].n_vertices))  # itself first
    exact, d_exact = nearest_neighbors(a, b)
    every = two_level_nearest(a, b, np.arange(len(b)), local)
    assert np.array_equal(every, exact)  # the coarse level was the exact search
    # a quarter of the pose as the coarse level, then the guess: nearly always the exact hit
    coarse = np.arange(0, len(b), 4)
    sub = two_level_nearest(a, b, coarse, local)
    d_sub = np.linalg.norm(a - b[sub], axis=1)
    assert np.all(d_sub >= d_exact * (1 - NN_DISTANCE_RTOL))
    assert np.mean(d_sub <= d_exact * (1 + NN_DISTANCE_RTOL)) > SUBSAMPLE_EXACT
    assert d_sub.mean() < 1.02 * d_exact.mean()
    again = two_level_nearest(a, b, coarse, local, sub)
    assert np.all(np.linalg.norm(a - b[again], axis=1) <= d_sub * (1 + NN_DISTANCE_RTOL))
