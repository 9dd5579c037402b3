"""Array helpers shared by every layer (a leaf: imports nothing from spectralpose)."""

from __future__ import annotations

import numpy as np

__all__ = ["readonly"]


def readonly(a: np.ndarray) -> np.ndarray:
    """``a`` as a C-contiguous array with the write flag cleared (a copy only when ``a`` is not
    contiguous). Results hand out read-only arrays so that no caller can change them in place."""
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a
