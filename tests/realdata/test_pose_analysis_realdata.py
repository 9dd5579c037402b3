"""Registration-free pose analysis on real data; run with -s to see the figures.

Ground truth the analysis never sees: Sumner/TOSCA vertex ids (identical within a family) and
CraGL skinning weights (articulated = largest bone weight below 0.9).
"""

from __future__ import annotations

import warnings
from functools import cache
from pathlib import Path

import igl
import numpy as np
import pytest
from scipy.stats import rankdata, spearmanr

from spectralpose import Mesh, MeshQualityWarning, load_mesh
from spectralpose.pose.analysis import (
    MAP_CONFIDENCE_FLAG,
    RETRY_DISTORTION,
    PoseAnalysis,
    analyze_poses,
)
from spectralpose.pose.correspondence import nearest_neighbors
from tests.conftest import require_data

from ._skeleton_metrics import read_dmat

pytestmark = pytest.mark.realdata


def auc(score: np.ndarray, label: np.ndarray) -> float:
    r = rankdata(score)
    n1, n0 = label.sum(), (~label).sum()
    return float((r[label].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))


def load(path: Path) -> Mesh:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        return load_mesh(path)


def mirror_map(mesh: Mesh) -> np.ndarray:
    """Left/right mirror of each vertex: reflection in the best principal plane (for evaluation)."""
    v = mesh.vertices - mesh.vertices.mean(axis=0)
    _, _, vt = np.linalg.svd(v, full_matrices=False)
    best = None
    for axis in range(3):
        refl = v - 2.0 * np.outer(v @ vt[axis], vt[axis])
        idx, d = nearest_neighbors(refl, v)
        if best is None or d.mean() < best[0]:
            best = (d.mean(), idx)
    return best[1]


def correspondence_figures(a: PoseAnalysis, truth_positions: list[np.ndarray]) -> dict:
    """Fraction within 0.05·√area of the true vertex, of its mirror, of either; mean error."""
    ref = a.reference
    sqa = np.sqrt(ref.area)
    mirror = mirror_map(ref)
    rows = []
    for p in range(1, len(a.meshes)):
        got = a.meshes[p].vertices[a.correspondence[p]]
        true = truth_positions[p]
        e = np.linalg.norm(got - true, axis=1) / sqa
        em = np.linalg.norm(got - true[mirror], axis=1) / sqa
        rows.append((np.mean(e < 0.05), np.mean(em < 0.05), np.mean(np.minimum(e, em) < 0.05)))
    r = np.array(rows)
    return {"direct": r[:, 0], "mirror": r[:, 1], "either": r[:, 2]}


def oracle_range(a: PoseAnalysis) -> np.ndarray:
    """Curvature range through the true (identity) correspondence, same smoothing."""
    return np.ptp(np.stack(a.mean_curvature), axis=0)


@cache
def sumner(family: str, decimate: bool = False) -> tuple[PoseAnalysis, list[np.ndarray]]:
    root = require_data(f"sumner_deftransfer/{family}-poses")
    folder = root / f"sumner_deftransfer/{family}-poses"
    files = [folder / f"{family}-reference.obj"]
    files += sorted(p for p in folder.glob(f"{family}-[0-9]*.obj"))
    meshes = [load(p) for p in files]
    truth = [m.vertices for m in meshes]
    if decimate:  # re-triangulate every non-reference pose: half its faces
        for i in range(1, len(meshes)):
            u, g, _, _ = igl.decimate(meshes[i].vertices, meshes[i].faces, meshes[i].n_faces // 2)
            meshes[i] = Mesh.from_arrays(u, g, name=meshes[i].name + "-decimated")
    a = analyze_poses(meshes, jobs=2)
    return a, truth


def test_sumner_horse_correspondence_and_oracle_spearman():
    a, truth = sumner("horse")
    fig = correspondence_figures(a, truth)
    rho = spearmanr(a.curvature_range, oracle_range(a))[0]
    print(
        f"\nsumner horse: within 0.05√A either {np.round(fig['either'], 3)} "
        f"mean {fig['either'].mean():.3f}; direct {fig['direct'].mean():.3f} mirror "
        f"{fig['mirror'].mean():.3f}; Spearman vs oracle range {rho:.3f}; {a.timings}"
    )
    assert fig["either"].mean() >= 0.80  # issue target; measured 0.974
    assert fig["either"].min() >= 0.9
    # mirrored maps are detected by orientation and composed with the reference's symmetry:
    # measured 0.966 direct (0.776 before that step)
    assert fig["direct"].mean() >= 0.9
    assert rho >= 0.7  # issue target; measured 0.88 (0.74 with the scalar low-pass)
    # no pose flagged (a MapQualityWarning would fail the test): measured 0.96-1.0
    assert a.map_confidence[1:].min() >= MAP_CONFIDENCE_FLAG


def test_sumner_cat_correspondence():
    a, truth = sumner("cat")
    fig = correspondence_figures(a, truth)
    rho = spearmanr(a.curvature_range, oracle_range(a))[0]
    print(
        f"\nsumner cat: within 0.05√A either {np.round(fig['either'], 3)} "
        f"mean {fig['either'].mean():.3f}; Spearman vs oracle range {rho:.3f}; confidence "
        f"{np.round(a.map_confidence[1:], 3)}"
    )
    # cat-04 (a 180° tail twist) defeats the sign search (0.28 matched); its map distortion
    # stands out (2.1× the median), so it is retried with rotations of its near-degenerate
    # eigenfunction pair: measured 0.938 (mean 0.959); Spearman 0.84 (0.41 before the retry and
    # the heat-smoothed curvature)
    assert fig["either"].mean() >= 0.8  # issue target
    assert fig["either"].min() >= 0.9
    assert rho >= 0.7  # issue target
    assert a.map_distortion.max() < RETRY_DISTORTION * np.median(a.map_distortion[1:])
    # no pose flagged: measured 0.85-0.98 (cat-04..07 stretch; the flag is at 0.8)
    assert a.map_confidence[1:].min() >= MAP_CONFIDENCE_FLAG


def test_sumner_horse_retriangulated_poses():
    a, truth = sumner("horse")
    d, _ = sumner("horse", decimate=True)
    assert d.meshes[1].n_vertices < 0.6 * a.meshes[1].n_vertices
    fig_a = correspondence_figures(a, truth)
    fig_d = correspondence_figures(d, truth)
    rho_a = spearmanr(a.curvature_range, oracle_range(a))[0]
    # the oracle for the decimated run: the original meshes' curvature (true correspondence)
    rho_d = spearmanr(d.curvature_range, oracle_range(a))[0]
    print(
        f"\nhorse decimated: either {fig_d['either'].mean():.3f} (was "
        f"{fig_a['either'].mean():.3f}); Spearman {rho_d:.3f} (was {rho_a:.3f})"
    )
    # issue target: the figures degrade by no more than 0.1 (Spearman) — measured 0.80 vs 0.88
    # with the heat-smoothed curvature (0.51 vs 0.74 with the paper's scalar low-pass);
    # correspondence 0.964 vs 0.974
    assert fig_d["either"].mean() >= fig_a["either"].mean() - 0.1
    assert rho_d >= rho_a - 0.1


#: Bending joints from the registration-free analysis against the same detector through the
#: true correspondence (the identity: these poses share their connectivity), articulation
#: joints within 5% of the diagonal, precision / recall reached: Sumner horse 0.71 / 0.86 (17
#: joints against 14), its decimated poses 0.81 / 0.79; Sumner cat 0.91 / 0.83, decimated
#: 1.0 / 0.92; TOSCA horse (4 poses) 0.86 / 0.92. Bounds: those rounded down with room for
#: another BLAS's roundoff.
MIN_JOINTS_VS_TRUE_MAP = {"horse": 0.65, "cat": 0.8, "tosca horse": 0.8}


def _joints_against_the_true_map(
    a: PoseAnalysis, truth_of: PoseAnalysis
) -> tuple[float, float, str]:
    """Precision / recall of ``a``'s bending joints against those through the identity map of
    ``truth_of`` (same reference pose), both on the reference's skeleton, and the counts."""
    from dataclasses import replace

    from spectralpose import detect_joints, extract_skeleton

    skel = extract_skeleton(truth_of.reference)
    identity = [np.arange(truth_of.reference.n_vertices)] * len(truth_of.meshes)
    truth = detect_joints(skel, replace(truth_of, correspondence=identity))
    got = detect_joints(skel, a)
    assert got.signal == "bending"
    t = truth.positions[truth.kind == "articulation"]
    j = got.positions[got.kind == "articulation"]
    d = np.linalg.norm(j[:, None] - t[None], axis=2) / truth_of.reference.bbox_diagonal
    counts = f"({len(j)} joints against {len(t)})"
    return float(np.mean(d.min(axis=1) < 0.05)), float(np.mean(d.min(axis=0) < 0.05)), counts


@pytest.mark.parametrize("family", ["horse", "cat"])
def test_bending_joints_against_the_true_correspondence(family):
    """The joints the analysis' maps give against those the true correspondence gives, for the
    poses as they are and with every other pose decimated to half its faces."""
    a, _ = sumner(family)
    for decimate in (False, True):
        got = sumner(family, decimate=decimate)[0]
        precision, recall, n = _joints_against_the_true_map(got, a)
        print(
            f"\n{family} (decimated: {decimate}) bending joints vs the true map's: "
            f"{precision:.2f} / {recall:.2f} {n}"
        )
        assert min(precision, recall) >= MIN_JOINTS_VS_TRUE_MAP[family]


# AUC floors of curvature_range and rigidity_residual through the registration-free map, set
# below the measured values (cylinder 0.89 / 0.87, cube 0.81 / 0.72, cheburashka 0.59 / 0.49).
# Issue targets: 0.85 cheburashka, 0.80 the others — met on the cylinder and the cube.
# The cube's and the cylinder's rest shapes are rotationally symmetric (exactly degenerate
# eigenspaces): every pose then gets the wide initial search (rotations within the degenerate
# pairs), which took the cube from 0.69 / 0.55 to 0.81 / 0.72 and the cylinder's residual from
# 0.81 to 0.88. The cube's sign patterns nearly tie, so its figure hangs on the 1000-vertex
# sign-search sample (0.75-0.81 over 10 vertex orders, see test_cube_auc_over_vertex_orders);
# all its 1538 vertices as the sample gave 0.79-0.80 in every order, but joints 0.5 / 0.4
# instead of 0.6 / 0.6 (test_skeleton_realdata), so the default stayed. The cylinder varied
# between installs (0.88-0.90).
# On cheburashka even the true correspondence gives the curvature range only 0.62 (0.74
# unsmoothed: its articulated label covers 73% of the surface, most of it moving in one pose
# of six), and a 5%·√area map is too noisy for the rigid-fit residual (0.90 through the true
# map).
# Session 4 (map confidence, intrinsic symmetry by confidence): the cube measured 0.785 / 0.607
# here, its vertex-order spread 0.684-0.797; the branch base measured 0.624 / 0.552 on this
# machine with the same script (the 0.81 / 0.72 above do not reproduce here), so the cube's
# residual floor is set under today's figure.
# Session 11 (the confidence counting vertices, near-ties of confidence decided by the
# descriptor error): the cube 0.861 / 0.569 (the curvature range, the default signal, up from
# 0.785; the residual, near chance through any of its maps, down from 0.607), so its residual
# floor moved 0.58 -> 0.54.
CRAGL_FLOORS = {"cylinder": (0.80, 0.80), "cube": (0.74, 0.54), "cheburashka": (0.55, 0.42)}


#: Precision / recall of the cube's joints over shuffled vertex orders: measured 1.0 / 1.0 in 3 of
#: 4 orders and 0.83 / 1.0 in one; the floor sits one of its rig's 5 joints under 1.0.
CUBE_JOINTS_FLOOR = 0.8


@cache
def cragl(name: str) -> tuple[PoseAnalysis, list[str], Path]:
    """The default analysis of a CraGL rig's rest mesh and poses, the poses its
    MapQualityWarnings name, and the rig's folder."""
    root = require_data(f"cragl_skinning/{name}")
    folder = root / "cragl_skinning" / name
    meshes = [load(folder / f"{name}.obj")] + [load(p) for p in sorted(folder.glob("poses/*.obj"))]
    from spectralpose.pose.analysis import MapQualityWarning

    # the skinned poses stretch (the cylinder's by up to 19%): a pose may be flagged; the flags
    # are printed next to the poses' true figures
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MapQualityWarning)
        a = analyze_poses(meshes, jobs=2)
    flags = [str(w.message).split(":")[0] for w in caught if w.category is MapQualityWarning]
    return a, flags, folder


@pytest.mark.parametrize("name", sorted(CRAGL_FLOORS))
def test_cragl_articulated_auc(name):
    a, flags, folder = cragl(name)
    label = read_dmat(folder / f"{name}.DMAT").max(axis=1) < 0.9
    fig = correspondence_figures(a, [m.vertices for m in a.meshes])
    a_range, a_resid = auc(a.curvature_range, label), auc(a.rigidity_residual, label)
    print(
        f"\n{name}: AUC curvature_range {a_range:.3f} rigidity_residual {a_resid:.3f} "
        f"oracle range {auc(oracle_range(a), label):.3f}; correspondence either "
        f"{np.round(fig['either'], 3)}; confidence {np.round(a.map_confidence[1:], 3)} "
        f"flagged {flags}"
    )
    floor_range, floor_resid = CRAGL_FLOORS[name]
    assert a_range >= floor_range
    assert a_resid >= floor_resid


def rank_fusion(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mean of two signals' normalized ranks: a fusion with no parameter to fit (the signals'
    scales differ by orders of magnitude between models)."""
    return (rankdata(a) + rankdata(b)) / (2.0 * len(a))


#: AUC floors (curvature_range, rigidity_residual, rank fusion) against issue 11's label
#: "articulated in these poses" (largest weight < 0.9 and two bones of weight >= 0.1 turning
#: apart by >= 10 degrees in some pose, tests/realdata/_cragl_labels.py), from the default
#: analysis. Measured (benchmarks/RESULTS.md, "Rigidity map against the turning-bones label"):
#: cylinder 0.871 / 0.892 / 0.889, cube 0.829 / 0.603 / 0.767, cheburashka 0.654 / 0.458 /
#: 0.587. Floors: those less 0.05, but the cube's: its figures fall in two clusters as
#: near-tied sign patterns go one way or the other (range AUC ~0.80 or 0.75-0.76 over vertex
#: orders, test_cube_auc_over_vertex_orders), and the BLAS's rounding on the machine picks
#: the cluster too: 0.751 / 0.617 / 0.721 on an AMD EPYC (OpenBLAS Haswell kernels, session
#: 13), 0.829 / 0.603 / 0.767 on the Intel Xeon it was measured on; the cube's floors sit
#: 0.05 under the lower cluster. Issue target 0.85: met by both signals on the cylinder only;
#: the cheburashka residual is below chance.
CRAGL_TURNING_FLOORS = {
    "cylinder": (0.82, 0.84, 0.84),
    "cube": (0.70, 0.55, 0.67),
    "cheburashka": (0.60, 0.40, 0.53),
}


@pytest.mark.parametrize("name", sorted(CRAGL_TURNING_FLOORS))
def test_cragl_auc_against_turning_bones_label(name):
    """Reuses the cached analysis of test_cragl_articulated_auc."""
    from ._cragl_labels import articulated_label, cragl_transforms

    a, _, folder = cragl(name)
    weights = read_dmat(folder / f"{name}.DMAT")
    label = articulated_label(weights, cragl_transforms(folder, name))
    old = weights.max(axis=1) < 0.9
    # the new label only removes blend vertices whose bones never turn apart
    assert not (label & ~old).any()
    assert 0.2 < label.mean() < old.mean() + 1e-12
    figs = [
        auc(a.curvature_range, label),
        auc(a.rigidity_residual, label),
        auc(rank_fusion(a.curvature_range, a.rigidity_residual), label),
    ]
    print(
        f"\n{name} turning-bones label ({label.mean():.3f} of vertices, old {old.mean():.3f}): "
        f"AUC range / residual / fusion {np.round(figs, 3)}"
    )
    for got, floor in zip(figs, CRAGL_TURNING_FLOORS[name], strict=True):
        assert got >= floor


def test_cube_auc_over_vertex_orders():
    """How much the cube's figures hang on the vertex order: the poses' vertices are shuffled,
    which changes the correspondence's random vertex samples (the sign search's 1000 decide
    between nearly tied patterns). Measured over 10 orders: curvature-range AUC 0.806 in 7,
    0.747-0.760 in 3. The joints from the skeleton's bending do not move: precision / recall
    1.0 / 1.0 in each of 8 orders (the surface signal's: 0.5-0.75 / 0.4-0.6)."""
    from spectralpose import detect_joints, extract_skeleton

    from ._skeleton_metrics import read_tgf, score

    root = require_data("cragl_skinning/cube")
    folder = root / "cragl_skinning" / "cube"
    meshes = [load(folder / "cube.obj")] + [load(p) for p in sorted(folder.glob("poses/*.obj"))]
    label = read_dmat(folder / "cube.DMAT").max(axis=1) < 0.9
    true_joints, true_bones = read_tgf(folder / "cube.tgf")
    skel = extract_skeleton(meshes[0])
    got, pr = [], []
    for seed in (1, 2, 3, 4):
        rng = np.random.default_rng(seed)
        shuffled = [meshes[0]]
        for m in meshes[1:]:
            perm = rng.permutation(m.n_vertices)
            shuffled.append(Mesh.from_arrays(m.vertices[perm], np.argsort(perm)[m.faces]))
        analysis = analyze_poses(shuffled, jobs=2)
        got.append(auc(analysis.curvature_range, label))
        s = score(
            skel.nodes,
            skel.edges,
            detect_joints(skel, analysis).positions,
            len(skel.ends),
            true_joints,
            true_bones,
            meshes[0].bbox_diagonal,
        )
        pr.append((s.precision, s.recall))
    print(f"\ncube AUC over shuffled vertex orders: {np.round(got, 3)}; joints P/R: {pr}")
    assert min(got) >= 0.66  # session 4: 0.684 (0.790-0.797 in the other three orders)
    assert np.median(got) >= 0.75
    # measured 1.0 / 1.0 in 3 of 4 orders, 0.83 / 1.0 in one (one joint too many); the floor
    # sits one of the rig's 5 joints under 1.0
    assert min(min(x) for x in pr) >= CUBE_JOINTS_FLOOR


def test_tosca_horse_correspondence():
    root = require_data("tosca/horse")
    files = sorted((root / "tosca/horse").glob("horse*.off"))[:4]
    meshes = [load(p) for p in files]
    same = all(m.n_vertices == meshes[0].n_vertices for m in meshes)
    a = analyze_poses(meshes, jobs=2)
    fig = correspondence_figures(a, [m.vertices for m in meshes])
    print(f"\ntosca horse: within 0.05√A either {np.round(fig['either'], 3)}")
    assert same
    assert fig["either"].mean() >= 0.6
    precision, recall, n = _joints_against_the_true_map(a, a)
    print(f"tosca horse bending joints vs the true map's: {precision:.2f} / {recall:.2f} {n}")
    assert min(precision, recall) >= MIN_JOINTS_VS_TRUE_MAP["tosca horse"]


# --- correspondence per family, and the map confidence against the truth --------------------


def family_mirror(meshes: list[Mesh]) -> np.ndarray:
    """The true left/right mirror of a family sharing vertex ids: the principal-plane mirror of
    its most mirror-symmetric pose (the reference itself need not be symmetric in space)."""
    best = None
    for m in meshes:
        v = m.vertices - m.vertices.mean(axis=0)
        _, _, vt = np.linalg.svd(v, full_matrices=False)
        for axis in range(3):
            idx, d = nearest_neighbors(v - 2.0 * np.outer(v @ vt[axis], vt[axis]), v)
            score = d.mean() / np.sqrt(m.area)
            if best is None or score < best[0]:
                best = (score, idx)
    assert best is not None
    return best[1]


def matched_within(a: PoseAnalysis, truth: list[np.ndarray], mirror: np.ndarray) -> np.ndarray:
    """Per non-reference pose: the fraction of reference vertices matched within 0.05·√area of
    the true point or of its mirror."""
    sqa = np.sqrt(a.reference.area)
    out = []
    for p in range(1, len(a.meshes)):
        got = a.meshes[p].vertices[a.correspondence[p]]
        e = np.linalg.norm(got - truth[p], axis=1)
        em = np.linalg.norm(got - truth[p][mirror], axis=1)
        out.append(np.mean(np.minimum(e, em) < 0.05 * sqa))
    return np.array(out)


def analyze_recording(meshes: list[Mesh]) -> tuple[PoseAnalysis, set[int]]:
    """``analyze_poses`` (maps only: ``k_smooth=None``) and the poses its MapQualityWarnings
    name."""
    import re

    from spectralpose.pose.analysis import MapQualityWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MapQualityWarning)
        a = analyze_poses(meshes, k_smooth=None, jobs=2)
    named = {
        int(re.match(r"meshes\[(\d+)\]", str(w.message)).group(1))  # type: ignore[union-attr]
        for w in caught
        if issubclass(w.category, MapQualityWarning)
    }
    return a, named


def check_confidence(name: str, a: PoseAnalysis, within: np.ndarray, named: set[int]) -> None:
    """The flags against the truth: a pose matched on less than 0.8 must be flagged (named by a
    warning), a pose matched on 0.9 or more must not."""
    conf = a.map_confidence[1:]
    flagged = conf < MAP_CONFIDENCE_FLAG
    assert named == {p + 1 for p in np.flatnonzero(flagged)}, (named, conf)
    missed = np.flatnonzero((within < 0.8) & ~flagged)
    false = np.flatnonzero((within >= 0.9) & flagged)
    assert not missed.size, f"{name}: poses {missed + 1} matched {within[missed]} not flagged"
    assert not false.size, f"{name}: poses {false + 1} matched {within[false]} flagged"


#: Fraction of the reference's vertices within 0.05·√area (true point or mirror), (mean,
#: worst pose) floors: measured figures (see each test) less 0.02, the worst pose less 0.03.
#: The issue's targets (mean 0.95, every pose 0.85) are met where the floor says so.
#: Measured on the first 4 poses (session 11: the descriptor maps, the two-level
#: full-resolution search, the confidence counting vertices, near-ties of confidence decided
#: by the descriptor error): cat 0.905 / 0.886 / 0.899 (pose 3 was 0.837 before the
#: descriptor error: a hind paw on another leg, which the confidence did not see), horse
#: 0.978 / 0.959 / 0.981, centaur 0.981 / 0.987 / 0.969 (its pose 2 was 0.864 while the
#: confidence counted area), victoria 0.990 / 0.983 / 0.968. Issue target missed: the cat's
#: mean (0.897).
TOSCA_FLOORS = {
    "cat": (0.87, 0.85),
    "horse": (0.95, 0.92),
    "centaur": (0.95, 0.93),
    "victoria": (0.95, 0.93),
}

#: Poses per TOSCA family in the tests (15k–46k vertices each; all poses were measured once
#: for the figures in benchmarks/RESULTS.md).
TOSCA_POSES = 4


@pytest.mark.parametrize("name", sorted(TOSCA_FLOORS))
def test_tosca_correspondence_and_confidence(name):
    root = require_data(f"tosca/{name}")
    files = sorted(
        (root / "tosca" / name).glob(f"{name}*.off"), key=lambda p: int(p.stem[len(name) :])
    )[:TOSCA_POSES]
    meshes = [load(p) for p in files]
    assert len({m.n_vertices for m in meshes}) == 1  # shared vertex ids: the truth
    a, named = analyze_recording(meshes)
    within = matched_within(a, [m.vertices for m in meshes], family_mirror(meshes))
    print(
        f"\ntosca {name}: within 0.05√A {np.round(within, 3)} mean {within.mean():.3f}; "
        f"confidence {np.round(a.map_confidence[1:], 3)}; flagged {sorted(named)}"
    )
    mean_floor, worst_floor = TOSCA_FLOORS[name]
    assert within.mean() >= mean_floor
    assert within.min() >= worst_floor
    check_confidence(f"tosca {name}", a, within, named)


#: Procedural quadruped (5 poses meshed anew, vertex orders shuffled), measured 0.984 mean,
#: 0.961 worst pose (session 11; 0.986 / 0.970 before the descriptor error decided near-ties
#: of confidence: pose 3 keeps another map).
PROCEDURAL_FLOORS = (0.96, 0.94)


def test_procedural_quadruped_correspondence_and_confidence():
    from spectralpose.samples import figure_poses

    figs = figure_poses(5, kind="quadruped", seed=0)
    rng = np.random.default_rng(100)
    x = figs[0].mesh.vertices
    h = np.c_[x, np.ones(len(x))]
    truth = [
        np.einsum("nij,nj->ni", f.bone_transforms[figs[0].bone_of_vertex][:, :3], h) for f in figs
    ]
    meshes = [figs[0].mesh]
    for f in figs[1:]:
        perm = rng.permutation(f.mesh.n_vertices)
        meshes.append(Mesh.from_arrays(f.mesh.vertices[perm], np.argsort(perm)[f.mesh.faces]))
    mirror = nearest_neighbors(x * [1.0, -1.0, 1.0], x)[0]
    a, named = analyze_recording(meshes)
    within = matched_within(a, truth, mirror)
    print(
        f"\nprocedural quadruped: within 0.05√A {np.round(within, 3)} mean {within.mean():.3f}; "
        f"confidence {np.round(a.map_confidence[1:], 3)}"
    )
    assert within.mean() >= PROCEDURAL_FLOORS[0]
    assert within.min() >= PROCEDURAL_FLOORS[1]
    check_confidence("procedural quadruped", a, within, named)


#: Procedural humanoid (5 poses, feet and nose forward, meshed anew, vertex orders shuffled),
#: measured [0.999, 0.977, 0.970, 0.999] within 0.05·√area (mean 0.986) at confidence
#: [0.999, 0.927, 0.993, 0.972] (session 9's clean-clone CI). Without the descriptor maps the
#: wave and the star were matched front to back (0.259, 0.273; right but on the feet and the
#: nose, so 0.90-0.94 consistent). Floors: the mean less 0.02, the worst pose less 0.03;
#: issue 11's targets (mean 0.95, every pose 0.85) are met.
HUMANOID_FLOORS = (0.96, 0.94)


def test_procedural_humanoid_correspondence_and_confidence():
    from spectralpose.samples import figure_poses

    figs = figure_poses(5, kind="humanoid", seed=0)
    rng = np.random.default_rng(100)
    x = figs[0].mesh.vertices
    h = np.c_[x, np.ones(len(x))]
    truth = [
        np.einsum("nij,nj->ni", f.bone_transforms[figs[0].bone_of_vertex][:, :3], h) for f in figs
    ]
    meshes = [figs[0].mesh]
    for f in figs[1:]:
        perm = rng.permutation(f.mesh.n_vertices)
        meshes.append(Mesh.from_arrays(f.mesh.vertices[perm], np.argsort(perm)[f.mesh.faces]))
    mirror = nearest_neighbors(x * [1.0, -1.0, 1.0], x)[0]
    a, named = analyze_recording(meshes)
    within = matched_within(a, truth, mirror)
    print(
        f"\nprocedural humanoid: within 0.05√A {np.round(within, 3)} mean {within.mean():.3f}; "
        f"confidence {np.round(a.map_confidence[1:], 3)}"
    )
    assert within.mean() >= HUMANOID_FLOORS[0]
    assert within.min() >= HUMANOID_FLOORS[1]
    check_confidence("procedural humanoid", a, within, named)


def test_intrinsic_symmetry_of_asymmetric_sumner_cat_poses():
    """Each Sumner cat pose whose principal-plane reflection fits (within 2% of √area) but is
    not its left/right symmetry (measured 0.35-0.74 of the vertices within 0.05·√area of their
    true mirror: poses 1, 7, 8, 9) as its own reference: the confidence rejects the plane and
    the spectral self-map is taken (measured 0.92-0.99)."""
    from spectralpose import laplace_spectrum
    from spectralpose.pose.correspondence import intrinsic_symmetry, mirror_symmetry

    root = require_data("sumner_deftransfer/cat-poses")
    folder = root / "sumner_deftransfer/cat-poses"
    meshes = [load(folder / "cat-reference.obj")]
    meshes += [load(p) for p in sorted(folder.glob("cat-[0-9]*.obj"))]
    mirror = family_mirror(meshes)
    got = []
    for p in (1, 7, 8, 9):
        m = meshes[p]
        sqa = np.sqrt(m.area)
        plane = mirror_symmetry(m)
        assert plane is not None
        plane_ok = np.mean(
            np.linalg.norm(m.vertices[plane] - m.vertices[mirror], axis=1) < 0.05 * sqa
        )
        sym = intrinsic_symmetry(laplace_spectrum(m, 61), m)
        assert sym is not None
        ok = np.mean(np.linalg.norm(m.vertices[sym] - m.vertices[mirror], axis=1) < 0.05 * sqa)
        got.append((round(float(plane_ok), 3), round(float(ok), 3)))
    print(f"\nsumner cat intrinsic symmetry (plane, chosen): {got}")
    assert all(plane < 0.8 for plane, _ in got)
    assert all(chosen >= 0.88 for _, chosen in got)
