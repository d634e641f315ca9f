r"""Gaussian RBF feature map of the paper (subsec:rbfnn).

:math:`\sigma_j(X) = \exp(-\lVert X - v_j\rVert^2 / \eta^2)`, with every centre
:math:`v_j = c_j \mathbf 1` (all components equal, docs/paper.md). Only
:math:`\lVert\sigma(X)\rVert^2` enters eq:control and eq:adapt-theta.
"""

from __future__ import annotations

import math

import numpy as np

from teleop_core._jit import njit
from teleop_core.config import RbfParams
from teleop_core.errors import SampleError

__all__ = ['RbfNetwork', 'rbf_sqnorm']


@njit
def rbf_sqnorm(x: np.ndarray, centers: np.ndarray, inv_width2: float) -> float:
    """||sigma(X)||^2 for one input, without temporaries (the controller's inner loop).

    Uses ||X - c 1||^2 = sum(X^2) - 2 c sum(X) + p c^2.
    """
    s1 = 0.0
    s2 = 0.0
    for v in x:
        s1 += v
        s2 += v * v
    n = x.shape[0]
    total = 0.0
    for c in centers:
        d2 = s2 - 2.0 * c * s1 + n * c * c
        total += math.exp(-2.0 * d2 * inv_width2)
    return total


class RbfNetwork:
    """The feature map sigma(X) for inputs of dimension ``dim``."""

    def __init__(self, params: RbfParams, dim: int = 10):
        if dim < 1:
            raise ValueError(f'dim must be >= 1, got {dim}')
        self.params = params
        self.dim = dim
        self.centers = params.centers()
        self.inv_width2 = 1.0 / (params.width * params.width)

    def features(self, x: object) -> tuple[np.ndarray, np.ndarray]:
        """sigma(X) and ||sigma(X)||^2 for one input ``(dim,)`` or a batch ``(N, dim)``.

        :returns: ``(sigma, sqnorm)`` of shapes ``(l,)`` and ``()`` for one input, ``(N, l)``
            and ``(N,)`` for a batch.
        :raises SampleError: wrong trailing dimension or non-finite input.
        """
        arr = np.asarray(x, dtype=float)
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.dim:
            raise SampleError(f'RBF input must have shape ({self.dim},) or (N, {self.dim}), '
                              f'got {arr.shape}')
        if not np.all(np.isfinite(arr)):
            raise SampleError('RBF input must be finite')
        diff = arr[..., None, :] - self.centers[:, None]
        sigma = np.exp(-np.einsum('...ij,...ij->...i', diff, diff) * self.inv_width2)
        return sigma, np.einsum('...i,...i->...', sigma, sigma)

    def sqnorm(self, x: object) -> float:
        """||sigma(X)||^2 of one input through the compiled kernel."""
        arr = np.ascontiguousarray(x, dtype=float)
        if arr.shape != (self.dim,) or not np.all(np.isfinite(arr)):
            raise SampleError(f'RBF input must be a finite vector of shape ({self.dim},)')
        return float(rbf_sqnorm(arr, self.centers, self.inv_width2))
