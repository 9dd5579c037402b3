"""The pipeline of one model (or one file): its parameters (:mod:`.parameters`), the stages
from mesh files to a result folder (:mod:`.stages`), the typed ``result.json``
(:mod:`.result`) and the scores against ground truth (:mod:`.scores`)."""

from .parameters import BatchParameters
from .result import RESULT_SCHEMA, ResultDocument
from .scores import rand_index, segmentation_scores
from .stages import analyze_files, analyze_steps, params_hash, versions

__all__ = [
    "RESULT_SCHEMA",
    "BatchParameters",
    "ResultDocument",
    "analyze_files",
    "analyze_steps",
    "params_hash",
    "rand_index",
    "segmentation_scores",
    "versions",
]
