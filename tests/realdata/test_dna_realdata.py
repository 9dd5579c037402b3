"""Shape-DNA on real pose families from ../shared/data (SPECTRALPOSE_DATA)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from spectralpose import MeshQualityWarning, laplace_spectrum, retrieval_scores, shape_dna
from spectralpose.mesh.io import load_mesh
from spectralpose.spectral.dna import shape_dna_distances
from tests.conftest import require_data

pytestmark = pytest.mark.realdata

FAMILIES = {
    "sumner-cat": "sumner_deftransfer/cat-poses",
    "sumner-horse": "sumner_deftransfer/horse-poses",
    "tosca-cat": "tosca/cat",
    "tosca-horse": "tosca/horse",
    "tosca-centaur": "tosca/centaur",
    "cragl-cheburashka": "cragl_skinning/cheburashka/poses",
}
N_DNA = 10


def _family_files(root: Path) -> list[tuple[str, Path]]:
    out = []
    for fam, folder in FAMILIES.items():
        files = sorted(p for p in (root / folder).iterdir() if p.suffix in (".obj", ".off"))
        out += [(fam, p) for p in files]
    return out


@pytest.fixture(scope="module")
def family_dna() -> tuple[list[str], dict[str, np.ndarray]]:
    root = require_data(*FAMILIES.values())
    labels, rows = [], {"lambda1": [], "area": []}
    for fam, path in _family_files(root):
        with warnings.catch_warnings():
            # TOSCA cat has holes, Sumner horse a hoof slit: boundaries are information only;
            # a few scans have tiny extra components, which the pipeline drops
            warnings.simplefilter("ignore", MeshQualityWarning)
            mesh = load_mesh(path)
            if mesh.report.topology.n_components > 1:
                mesh = mesh.largest_component().mesh
        spec = laplace_spectrum(mesh, N_DNA)
        labels.append(fam)
        for norm in rows:
            rows[norm].append(shape_dna(spec, N_DNA, normalization=norm))
    return labels, {k: np.stack(v) for k, v in rows.items()}


def test_horse_poses_closer_to_each_other_than_to_any_cat(family_dna):
    labels, dna = family_dna
    lab = np.array(labels)
    for norm in ("lambda1", "area"):
        d = shape_dna_distances(dna[norm])
        horse, cat = lab == "sumner-horse", lab == "sumner-cat"
        within = d[np.ix_(horse, horse)].max()
        between = d[np.ix_(horse, cat)].min()
        assert within < between, (norm, within, between)


def test_leave_one_out_retrieval_over_pose_families(family_dna):
    labels, dna = family_dna
    assert len(labels) >= 45 and len(set(labels)) == len(FAMILIES)
    area = retrieval_scores(shape_dna_distances(dna["area"]), labels)
    paper = retrieval_scores(shape_dna_distances(dna["lambda1"]), labels)
    # issue target: NN >= 0.95 (the area form; the paper's λ/λ1 form is reported, weaker)
    assert area.nearest_neighbor >= 0.95, area
    assert area.first_tier >= 0.8, area
    assert paper.nearest_neighbor >= 0.7, paper
