"""The typed result of one model's (or one file's) analysis: :class:`ResultDocument`, which
is ``result.json``. The field order is the document's key order, so :meth:`to_json` followed by
:func:`spectralpose._files.dumps` writes the same bytes as the 0.2 dictionary did."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Literal

__all__ = ["RESULT_SCHEMA", "ResultDocument"]

#: Version tag of ``result.json``.
RESULT_SCHEMA = "spectralpose.result/1"


@dataclass
class ResultDocument:
    """``result.json`` of a result folder (see :mod:`spectralpose.pipeline.stages`).

    Attributes
    ----------
    schema : str
        :data:`RESULT_SCHEMA`.
    kind : {"model", "single"}
        The poses of one model (2+ files) or one file alone.
    status : str
        "ok" (a batch record says "partial" when ``failed_inputs`` is not empty).
    label : str or None
        Class label of the item.
    created : str
        UTC time, ISO 8601 to the second.
    versions : dict of str to str
        spectralpose, python, numpy, scipy, igl, cholespy.
    spectralpose : str
        The version that wrote the document.
    parameters : dict
        :class:`~spectralpose.pipeline.parameters.BatchParameters` as a dict.
    params_hash : str
        SHA-256 over parameters, version and the inputs' content hashes (``--resume``).
    inputs : list of dict
        ``path``, ``name``, ``size``, ``blake2b``, ``n_vertices``, ``n_faces``,
        ``n_vertices_analysed`` per pose.
    timings : dict of str to float
        Seconds per stage and ``total``.
    summary : dict
        See :func:`~spectralpose.pipeline.stages.analyze_files`.
    shape_dna : dict
        ``n``, ``names``, ``lambda1`` and ``area`` rows.
    files : dict
        Relative paths of every output.
    warnings : list of str
        ``"<WarningClass>: <message>"`` of every warning raised during the run.
    failed_inputs : list of dict
        ``path``, ``type``, ``message`` of files left out of a batch model.
    """

    schema: str
    kind: Literal["model", "single"]
    status: str
    label: str | None
    created: str
    versions: dict[str, str]
    spectralpose: str
    parameters: dict[str, Any]
    params_hash: str
    inputs: list[dict[str, Any]]
    timings: dict[str, float]
    summary: dict[str, Any]
    shape_dna: dict[str, Any]
    files: dict[str, Any]
    warnings: list[str] = field(default_factory=list)
    failed_inputs: list[dict[str, str]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """The document as a JSON-ready dict, keys in the order of ``result.json``."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> ResultDocument:
        """The document of a parsed ``result.json``.

        Raises
        ------
        ValueError
            Not a result document (wrong ``schema``) or a key missing or unknown.
        """
        schema = doc.get("schema")
        if schema != RESULT_SCHEMA:
            raise ValueError(
                f"doc: not a spectralpose result document (schema {schema!r}); "
                f"expected {RESULT_SCHEMA!r}"
            )
        names = [f.name for f in fields(cls)]
        missing = [n for n in names[:14] if n not in doc]
        unknown = sorted(set(doc) - set(names))
        if missing or unknown:
            raise ValueError(
                f"doc: keys missing {missing} or unknown {unknown}; pass a result.json written "
                "by spectralpose"
            )
        return cls(**{n: doc[n] for n in names if n in doc})
