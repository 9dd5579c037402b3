"""A batch's evaluation: Shape-DNA retrieval over every analysed file (nearest neighbours,
leave-one-out scores in both normalizations), written as ``shape_dna.csv``,
``retrieval.json`` and the distance matrix.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from .._files import dumps, savez_atomic, write_text_atomic
from ..spectral.dna import RetrievalScores, retrieval_scores, shape_dna_distances
from .items import BatchItem

__all__ = ["retrieval", "retrieval_by_normalization"]

log = logging.getLogger(__name__)


def retrieval_by_normalization(
    dna: Mapping[str, np.ndarray], labels: Sequence[str | None]
) -> dict[str, RetrievalScores] | None:
    """Leave-one-out retrieval scores of Shape-DNA rows, per normalization.

    Parameters
    ----------
    dna : mapping of str to (N, n) float64 ndarray
        Shape-DNA rows of the same N shapes under each normalization (e.g. "area", "lambda1").
    labels : sequence of str or None
        Class of each shape; unlabelled shapes (None) are left out.

    Returns
    -------
    dict of str to RetrievalScores, in the order of ``dna``, or None when fewer than two
    labelled shapes of at least two classes remain.
    """
    known = [i for i, lab in enumerate(labels) if lab is not None]
    if len(known) < 2 or len({labels[i] for i in known}) < 2:
        return None
    sel = np.asarray(known)
    return {
        norm: retrieval_scores(
            shape_dna_distances(np.asarray(rows)[sel]), [labels[i] for i in known]
        )
        for norm, rows in dna.items()
    }


def retrieval(
    records: Sequence[dict[str, Any]], out: Path, items: dict[str, BatchItem], n_dna: int
) -> tuple[Any, dict[str, Any]]:
    """Shape-DNA of every analysed file, the distance matrix, nearest neighbours and scores."""
    names: list[str] = []
    labels: list[str | None] = []
    items_of: list[str] = []
    rows_area: list[list[float]] = []
    rows_l1: list[list[float]] = []
    for r in records:
        if r["status"] == "failed":
            continue
        try:
            doc = json.loads((out / r["folder"] / "result.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        dna = doc["shape_dna"]
        if dna["n"] != n_dna:
            continue
        for i, inp in enumerate(doc["inputs"]):
            names.append(f"{r['item']}/{inp['name']}" if doc["kind"] == "model" else r["item"])
            labels.append(items[r["item"]].label)
            items_of.append(r["item"])
            rows_area.append(dna["area"][i])
            rows_l1.append(dna["lambda1"][i])
    result: dict[str, Any] = {
        "normalization": "area",
        "n": n_dna,
        "names": names,
        "labels": labels,
        "items": items_of,
        "scores": None,
        "nearest": [],
    }
    scores = None
    if len(names) >= 2:
        d = shape_dna_distances(np.asarray(rows_area))
        dd = d + np.diag(np.full(len(names), np.inf))
        nn = np.argmin(dd, axis=1)
        result["nearest"] = [
            {
                "name": names[i],
                "label": labels[i],
                "nearest": names[int(nn[i])],
                "nearest_label": labels[int(nn[i])],
                "distance": float(d[i, nn[i]]),
            }
            for i in range(len(names))
        ]
        by_norm = retrieval_by_normalization(
            {"area": np.asarray(rows_area), "lambda1": np.asarray(rows_l1)}, labels
        )
        if by_norm is not None:
            scores = by_norm["area"]
            result["scores"] = {norm: asdict(s) for norm, s in by_norm.items()}
        savez_atomic(
            out / "shape_dna_distances.npz",
            compressed=True,
            distances=d,
            names=np.asarray(names, dtype=str),
        )
    lines = ["name,item,label," + ",".join(f"lambda{i}" for i in range(n_dna))]
    for i, name in enumerate(names):
        lines.append(
            f"{name},{items_of[i]},{labels[i] or ''}," + ",".join(f"{v:.12g}" for v in rows_area[i])
        )
    write_text_atomic(out / "shape_dna.csv", "\n".join(lines) + "\n")
    write_text_atomic(out / "retrieval.json", dumps(result))
    return scores, result
