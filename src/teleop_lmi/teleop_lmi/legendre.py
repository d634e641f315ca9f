"""The Legendre algebra of the Bessel-Legendre functional (docs/stability.md, 5.3 and eq. D).

Pure numpy, apart from :mod:`teleop_lmi.decay_lmi` (which needs cvxpy), so that the command line
can show the default order without loading the solver stack.
"""

from __future__ import annotations

import numpy as np

__all__ = ['LEGENDRE_ORDER', 'gamma_rows', 'legendre_derivative']

LEGENDRE_ORDER = 1
"""Default order N of the Bessel-Legendre functional (1: Wirtinger), docs/stability.md 5.3."""


def legendre_derivative(k: int) -> np.ndarray:
    """Coefficients c_j with h l_k' = sum_{j<k} c_j l_j (shifted Legendre, stability.md eq. D)."""
    return np.array([(2 * j + 1) * (1 - (-1) ** (k + j)) for j in range(k)], dtype=float)


def gamma_rows(order: int) -> list[np.ndarray]:
    """Scalar block weights g_k with Y_k = y(t) - (-1)^k y(t-h) - sum_j c_j Omega_j.

    Entry 0 multiplies y(t), entry 1 y(t-h), entry 2 + j Omega_j (k = 0..order).
    """
    rows = []
    for k in range(order + 1):
        g = np.zeros(order + 2)
        g[0] = 1.0
        g[1] = -((-1.0) ** k)
        g[2:2 + k] = -legendre_derivative(k)
        rows.append(g)
    return rows
