"""Many models at once: the items of a folder (:mod:`.items`), where they run
(:mod:`.executors`: this process, worker processes or Dask), the batch's evaluation
(:mod:`.evaluation`: Shape-DNA retrieval) and the resumable run itself (:mod:`.run`).

The one-model pipeline names (``analyze_files``, ``BatchParameters``, ...) are re-exported from
:mod:`spectralpose.pipeline`, where they live, so ``spectralpose.batch`` keeps its 0.2 API."""

from .._files import dumps, file_digest
from ..pipeline import (
    RESULT_SCHEMA,
    BatchParameters,
    ResultDocument,
    analyze_files,
    analyze_steps,
    params_hash,
    rand_index,
    versions,
)
from .items import MESH_SUFFIXES, BatchError, BatchItem, GroupBy, collect_items, read_label_tsv
from .run import BATCH_SCHEMA, BatchResult, run_batch, run_item

__all__ = [
    "BATCH_SCHEMA",
    "MESH_SUFFIXES",
    "RESULT_SCHEMA",
    "BatchError",
    "BatchItem",
    "BatchParameters",
    "BatchResult",
    "GroupBy",
    "ResultDocument",
    "analyze_files",
    "analyze_steps",
    "collect_items",
    "dumps",
    "file_digest",
    "params_hash",
    "rand_index",
    "read_label_tsv",
    "run_batch",
    "run_item",
    "versions",
]
