"""Checks applied where data enters the core."""

from __future__ import annotations

import numpy as np

from teleop_core.errors import SampleError

__all__ = ['vec2']


def vec2(value: object, name: str) -> np.ndarray:
    """``value`` as a finite float64 vector of shape (2,).

    :raises SampleError: other shape, or a NaN/inf entry; the message names ``name``.
    """
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,):
        raise SampleError(f'{name} must have shape (2,), got {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise SampleError(f'{name} must be finite, got {arr.tolist()}')
    return arr
