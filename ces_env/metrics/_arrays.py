"""Array checks shared by the metrics: a 1-D finite float64 array, equal lengths.

The lowest module of :mod:`ces_env.metrics`: both :mod:`ces_env.metrics.weighting` and
:mod:`ces_env.metrics.ride` read their inputs through it. Imports numpy only.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def _array(name: str, x: Any, min_size: int = 1) -> FloatArray:
    """Return ``x`` as a 1-D finite float64 array with at least ``min_size`` samples."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a 1-D array of real numbers, got {x!r}") from None
    if a.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {a.shape}")
    if a.size < min_size:
        raise ValueError(f"{name} must have >= {min_size} samples, got {a.size}")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name} must be finite, got {a[i]!r} at index {i} ({int(bad.sum())} non-finite)"
        )
    return a


def _same_length(**arrays: FloatArray) -> None:
    sizes = {name: a.size for name, a in arrays.items()}
    if len(set(sizes.values())) > 1:
        raise ValueError(f"arrays must have the same length, got {sizes}")

