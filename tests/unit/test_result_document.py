"""ResultDocument is result.json: the same bytes back from a parsed document, typed errors."""

import json
from pathlib import Path

import pytest

from spectralpose._files import dumps
from spectralpose.mesh.io import save_mesh
from spectralpose.pipeline import RESULT_SCHEMA, BatchParameters, ResultDocument, analyze_files
from spectralpose.samples import capsule

FAST = BatchParameters(k=20, n_dna=8, k_smooth=10, figures=False)


@pytest.fixture(scope="module")
def result_text(tmp_path_factory: pytest.TempPathFactory) -> str:
    folder = tmp_path_factory.mktemp("result")
    path = folder / "capsule.off"
    save_mesh(path, capsule())
    doc = analyze_files([path], folder / "out", parameters=FAST)
    text = (folder / "out" / "result.json").read_text(encoding="utf-8")
    assert json.loads(text) == doc  # the returned dict is the written document
    return text


def test_round_trip_writes_the_same_bytes(result_text: str) -> None:
    doc = ResultDocument.from_json(json.loads(result_text))
    assert doc.schema == RESULT_SCHEMA and doc.kind == "single" and doc.status == "ok"
    assert doc.summary["skeleton"]["n_nodes"] > 0
    assert dumps(doc.to_json()) == result_text


def test_from_json_refuses_other_documents(result_text: str) -> None:
    doc = json.loads(result_text)
    with pytest.raises(ValueError, match=r"doc: not a spectralpose result document \(schema"):
        ResultDocument.from_json({**doc, "schema": "spectralpose.batch/1"})
    with pytest.raises(ValueError, match=r"doc: keys missing \['summary'\] or unknown \[\]"):
        ResultDocument.from_json({k: v for k, v in doc.items() if k != "summary"})
    with pytest.raises(ValueError, match=r"unknown \['extra'\]"):
        ResultDocument.from_json({**doc, "extra": 1})


def test_stages_are_importable_one_by_one(tmp_path: Path) -> None:
    from spectralpose.pipeline import stages

    path = tmp_path / "c.off"
    save_mesh(path, capsule())
    inputs = stages.load_inputs([str(path)], 0)
    assert inputs.n == 1 and inputs.names == ["c"] and inputs.failed_inputs == []
    spectra = stages.spectra_stage(inputs, None, 8)
    assert spectra[0].k == 8
