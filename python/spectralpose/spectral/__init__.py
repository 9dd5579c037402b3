"""The spectral layer: the Laplace operator and its eigensolver (:mod:`.spectrum`), Shape-DNA and
retrieval scores (:mod:`.dna`) and spectral embeddings (:mod:`.embedding`)."""

from .dna import (
    RetrievalScores,
    retrieval_scores,
    shape_dna,
    shape_dna_distance,
    shape_dna_distances,
)
from .embedding import spectral_embedding
from .spectrum import LaplaceOperator, Spectrum, laplace_spectrum

__all__ = [
    "LaplaceOperator",
    "RetrievalScores",
    "Spectrum",
    "laplace_spectrum",
    "retrieval_scores",
    "shape_dna",
    "shape_dna_distance",
    "shape_dna_distances",
    "spectral_embedding",
]
