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


#: The summary keys issue 15 added (absent from a 0.2 result.json, which must still load).
NEW_SUMMARY_KEYS = ("articulated_vertex_fraction", "part_area_fractions", "orientation")


@pytest.fixture(scope="module")
def model_doc(tmp_path_factory: pytest.TempPathFactory) -> dict:
    from spectralpose.samples import figure_poses

    folder = tmp_path_factory.mktemp("model")
    paths = []
    for i, fig in enumerate(figure_poses(2, kind="quadruped", seed=0, resolution=22)):
        paths.append(folder / f"pose{i}.off")
        save_mesh(paths[-1], fig.mesh)
    params = BatchParameters(k=20, n_dna=8, k_smooth=10, eigenfunctions=(3,))
    return analyze_files(paths, folder / "out", parameters=params)


def test_model_document_carries_area_and_vertex_shares_and_orientation(model_doc) -> None:
    s = ResultDocument.from_json(model_doc).summary
    assert 0 < s["articulated_fraction"] < 1 and 0 < s["articulated_vertex_fraction"] < 1
    assert len(s["part_area_fractions"]) == s["n_parts"]
    # the parts' and the articulated area shares make up the whole area
    assert s["articulated_fraction"] + sum(s["part_area_fractions"]) == pytest.approx(1.0)
    assert [o["name"] for o in s["orientation"]] == ["pose0", "pose1"]
    ups = ("+x", "+y", "+z", "-x", "-y", "-z")
    assert all(o["up"] in ups and o["rule"] for o in s["orientation"])


def test_the_schema_declares_the_new_summary_keys(model_doc) -> None:
    import jsonschema

    from spectralpose.pipeline.result import json_schema

    schema = json_schema()
    jsonschema.Draft202012Validator(schema).validate(model_doc)
    declared = schema["properties"]["summary"]["properties"]
    assert set(NEW_SUMMARY_KEYS) <= set(declared)
    bad = json.loads(json.dumps(model_doc))
    bad["summary"]["orientation"][0]["up"] = "up"
    with pytest.raises(jsonschema.ValidationError, match="'up' is not one of"):
        jsonschema.Draft202012Validator(schema).validate(bad)


def test_a_previous_release_document_still_loads_and_renders(model_doc, tmp_path: Path) -> None:
    from spectralpose.viz.report import write_item_report

    old = json.loads(json.dumps(model_doc))
    for key in NEW_SUMMARY_KEYS:
        del old["summary"][key]
    old["parameters"]["up"] = "z"  # 0.2's default
    loaded = ResultDocument.from_json(old)
    assert loaded.to_json() == old
    html = write_item_report(tmp_path, loaded.to_json()).read_text(encoding="utf-8")
    assert "articulated" in html and "rule:" not in html
