"""Typed errors and warnings of spectralpose.

Every message follows ``"<argument>: <what is wrong> (<observed>); <how to fix>"``.
"""

from __future__ import annotations

__all__ = [
    "ConvergenceError",
    "InsufficientMemoryError",
    "InvalidMeshError",
    "MeshFileError",
    "MeshQualityWarning",
    "RigError",
    "SkeletonMatchError",
    "SpectralPoseError",
    "SpectralPoseWarning",
    "SpectrumWarning",
]


class SpectralPoseError(Exception):
    """Base class of every error raised by spectralpose."""


class InvalidMeshError(SpectralPoseError, ValueError):
    """The arrays or file given do not describe a mesh the pipeline can use."""


class MeshFileError(InvalidMeshError):
    """A mesh file cannot be read: unreadable, truncated, or not in the format its name says.

    The message names the file and the line (text formats) or byte offset (binary formats).
    """


class RigError(SpectralPoseError, ValueError):
    """A rig cannot be built, posed or written from what was given (a skeleton with a cycle,
    an analysis without articulation, a pose of another rig or model, non-finite rotations)."""


class SkeletonMatchError(RigError):
    """Two rigs' skeletons are too different to carry poses between them (a hand and a horse).

    ``unmatched_source`` / ``unmatched_target`` hold the indices of the limbs (chains) that
    found no counterpart; the message names their joints.
    """

    def __init__(
        self,
        message: str,
        *,
        unmatched_source: tuple[int, ...] = (),
        unmatched_target: tuple[int, ...] = (),
    ) -> None:
        super().__init__(message)
        self.unmatched_source = tuple(unmatched_source)
        self.unmatched_target = tuple(unmatched_target)


class ConvergenceError(SpectralPoseError, RuntimeError):
    """An iterative solver did not converge in its iteration budget."""


class InsufficientMemoryError(SpectralPoseError, MemoryError):
    """A computation was refused up front: its estimated memory exceeds what is available.

    ``needed`` and ``available`` are in bytes; the message says how to make it fit.
    """

    def __init__(self, message: str, *, needed: int, available: int) -> None:
        super().__init__(message)
        self.needed = int(needed)
        self.available = int(available)


class SpectralPoseWarning(UserWarning):
    """Base class of every warning issued by spectralpose."""


class MeshQualityWarning(SpectralPoseWarning):
    """A recoverable mesh problem (several components, unreferenced vertices, ...)."""


class SpectrumWarning(SpectralPoseWarning):
    """A spectrum was computed but is unusual (several zero eigenvalues, ...)."""


def check_choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    """Raise ``ValueError("<name>: unknown 'v'; use 'a', 'b' or 'c'")`` unless ``value`` is one
    of ``choices``."""
    if value not in choices:
        listed = ", ".join(repr(c) for c in choices[:-1]) + f" or {choices[-1]!r}"
        raise ValueError(f"{name}: unknown {value!r}; use {listed}")
