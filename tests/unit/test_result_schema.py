"""result.json against the JSON Schema shipped in the package (result.schema.json), and the
documents release 0.2.0 wrote (tests/data) still loading through ResultDocument."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

import spectralpose.pipeline
from spectralpose._files import dumps
from spectralpose.mesh.io import save_mesh
from spectralpose.pipeline import BatchParameters, ResultDocument, analyze_files
from spectralpose.pipeline.result import RESULT_SCHEMA, json_schema
from spectralpose.samples import capsule, torus

DATA = Path(__file__).resolve().parents[1] / "data"
FAST = BatchParameters(k=20, n_dna=8, k_smooth=10, figures=False)
OLD = sorted(DATA.glob("result-0.2.0-*.json"))


@pytest.fixture(scope="module")
def validator() -> jsonschema.Draft202012Validator:
    schema = json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


@pytest.fixture(scope="module")
def produced(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    """A model (two tori of different triangulations) and a single file, analysed now."""
    folder = tmp_path_factory.mktemp("produced")
    save_mesh(folder / "a.off", torus(24, 12))
    save_mesh(folder / "b.off", torus(28, 14))
    save_mesh(folder / "c.off", capsule())
    docs = {}
    for kind, files in {"model": ["a.off", "b.off"], "single": ["c.off"]}.items():
        analyze_files([folder / f for f in files], folder / kind, parameters=FAST)
        docs[kind] = json.loads((folder / kind / "result.json").read_text(encoding="utf-8"))
    return docs


def test_schema_is_shipped_inside_the_package(validator) -> None:
    path = Path(spectralpose.pipeline.__file__).with_name("result.schema.json")
    assert path.is_file()
    assert json.loads(path.read_text(encoding="utf-8")) == json_schema()
    assert json_schema()["properties"]["schema"]["const"] == RESULT_SCHEMA


@pytest.mark.parametrize("kind", ["model", "single"])
def test_produced_documents_validate(validator, produced, kind) -> None:
    doc = produced[kind]
    assert doc["kind"] == kind
    validator.validate(doc)
    assert [f.name for f in ResultDocument.__dataclass_fields__.values()] == list(
        json_schema()["properties"]
    )  # the schema lists the dataclass' fields, in the document's key order


def test_schema_rejects_what_is_not_a_result(validator, produced) -> None:
    doc = produced["model"]
    for bad in (
        {**doc, "kind": "pair"},
        {**doc, "extra": 1},
        {k: v for k, v in doc.items() if k != "summary"},
        {**doc, "params_hash": "xyz"},
        {**doc, "inputs": []},
        {**doc, "timings": {"total": "fast"}},
    ):
        assert not validator.is_valid(bad), sorted(set(bad) ^ set(doc))


def test_stored_documents_of_release_0_2_0_still_load(validator) -> None:
    assert {p.name for p in OLD} == {"result-0.2.0-model.json", "result-0.2.0-single.json"}
    for path in OLD:
        text = path.read_text(encoding="utf-8")
        raw = json.loads(text)
        assert raw["spectralpose"] == "0.2.0"
        validator.validate(raw)
        doc = ResultDocument.from_json(raw)
        assert doc.schema == RESULT_SCHEMA and doc.status == "ok"
        assert doc.kind == ("model" if "model" in path.name else "single")
        assert len(doc.inputs) == doc.summary["n_poses"] == len(doc.shape_dna["names"])
        assert dumps(doc.to_json()) == text  # read and written back, byte for byte


def test_model_document_carries_the_map_confidence(produced, tmp_path) -> None:
    s = produced["model"]["summary"]
    n = s["n_poses"]
    assert len(s["map_confidence"]) == n and len(s["excluded"]) == n
    assert s["map_confidence"][s["reference"]] == 1.0
    assert all(0.0 <= c <= 1.0 for c in s["map_confidence"])
    assert 0.0 < s["map_flag"] < 1.0 and not any(s["excluded"])
    # the report's inputs table shows each pose's confidence, and marks a flagged one
    from spectralpose.viz.report import write_item_report

    doc = json.loads(json.dumps(produced["model"]))
    page = write_item_report(tmp_path, doc).read_text(encoding="utf-8")
    assert "map confidence" in page and "1.000 (reference)" in page
    other = 1 - s["reference"]
    doc["summary"]["map_confidence"][other] = 0.5
    doc["summary"]["excluded"][other] = True
    page = write_item_report(tmp_path, doc).read_text(encoding="utf-8")
    assert "<b>0.500 — left out of the statistics</b>" in page
