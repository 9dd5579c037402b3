"""Many models at once: items and grouping, the result folders, executors (local processes or
Dask) and the evaluation (retrieval, segmentation scores)."""

from .run import (
    RESULT_SCHEMA,
    BatchError,
    BatchItem,
    BatchParameters,
    BatchResult,
    GroupBy,
    analyze_files,
    collect_items,
    file_digest,
    params_hash,
    rand_index,
    run_batch,
    run_item,
    versions,
)

__all__ = [
    "RESULT_SCHEMA",
    "BatchError",
    "BatchItem",
    "BatchParameters",
    "BatchResult",
    "GroupBy",
    "analyze_files",
    "collect_items",
    "file_digest",
    "params_hash",
    "rand_index",
    "run_batch",
    "run_item",
    "versions",
]
