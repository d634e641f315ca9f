r"""A sound decay-rate LMI for the sampled driver loop (docs/stability.md, section 10.3).

The loop over one driver period is the discrete delay system of
:class:`teleop_lmi.sampled_loop.DiscreteLoop`, :math:`X_{n+1} = A X_n + E y_{n-N}`,
:math:`y = C X` (exact: the sampling, the hold and the latency are in A and E). For
:math:`\rho = e^{-\alpha h}`, :math:`w_n = \rho^{-n} X_n` obeys
:math:`w_{n+1} = \rho^{-1} A w_n + \rho^{-N-1} E\,C w_{n-N}`, and X decays at least at rate
alpha when w is asymptotically stable (the discrete form of Lemma 2). Its stability is proved
with the discrete Lyapunov-Krasovskii functional on the delayed output

.. math::
    V_n = w_n^T P w_n + \sum_{i=n-N}^{n-1} y_i^T S y_i
          + N \sum_{j=-N}^{-1} \sum_{i=n+j}^{n-1} \delta_i^T R \delta_i,
    \qquad \delta_i = y_{i+1} - y_i,

whose difference is bounded with Jensen's summation inequality
:math:`N \sum_{i=n-N}^{n-1} \delta_i^T R \delta_i \ge (y_n - y_{n-N})^T R (y_n - y_{n-N})`;
that gives eq. SD of :func:`sampled_blocks`. As in :mod:`teleop_lmi.decay_lmi` the system is
balanced and rotated so that :math:`C = [I_r, 0]`, and every certificate is rebuilt and
checked in numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from teleop_lmi.decay_lmi import EPS, LmiResult, _run, _sym, realize
from teleop_lmi.errors import LmiInputError
from teleop_lmi.sampled_loop import DiscreteLoop
from teleop_lmi.solve import cpx

__all__ = ['SampledDecayLmi', 'sampled_blocks']


@dataclass(frozen=True)
class _Data:
    """One solve's data on xi = [w_n, y_{n-N}], time in round trips (period 1/N).

    ``d`` is the difference quotient N (w_{n+1} - w_n) = d xi; ``d_root`` is d / sqrt(N).
    """

    d: np.ndarray
    d_root: np.ndarray
    n: int
    r: int


def _data(model: DiscreteLoop, alpha: float) -> _Data:
    rho = math.exp(-alpha * model.period)
    real = realize(model.a, model.e @ model.c)
    n, r = model.a.shape[0], real.c.shape[0]
    f = np.hstack([real.a / rho, real.e / rho ** (model.steps + 1)])
    d = model.steps * (f - np.hstack([np.eye(n), np.zeros((n, r))]))
    return _Data(d=d, d_root=d / math.sqrt(model.steps), n=n, r=r)


def _selectors(n: int, r: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(e_w, y_n, y_{n-N}) as constant matrices on xi = [w_n, y_{n-N}]."""
    e_w = np.hstack([np.eye(n), np.zeros((n, r))])
    return e_w, np.hstack([np.eye(r, n), np.zeros((r, r))]), np.hstack([np.zeros((r, n)),
                                                                         np.eye(r)])


def sampled_blocks(data: _Data, p: np.ndarray, s: np.ndarray, r_mat: np.ndarray) -> np.ndarray:
    """Rebuild eq. SD in numpy from given P, S, R (the verification of a certificate).

    With time in round trips (period 1/N), w_{n+1} = w_n + D xi / N and S, R per unit time,
    N (V_{n+1} - V_n) <= xi^T Psi xi with
    Psi = He(w^T P D) + D^T P D / N + y^T S y - y_N^T S y_N - (y - y_N)^T R (y - y_N)
    + (C D)^T R (C D); written in differences, so that the O(h) decrease per step is not lost
    in rounding next to the O(1) terms of P.
    """
    e_w, y_n, y_d = _selectors(data.n, data.r)
    jen = y_n - y_d
    cross = e_w.T @ p @ data.d
    cd = data.d[:data.r]
    psi = (cross + cross.T + data.d_root.T @ p @ data.d_root + y_n.T @ s @ y_n
           - y_d.T @ s @ y_d - jen.T @ r_mat @ jen + cd.T @ r_mat @ cd)
    return np.asarray(0.5 * (psi + psi.T))


class SampledDecayLmi:
    """Eq. SD: proves a decay rate of a :class:`DiscreteLoop`; never raises on failure."""

    def solve(self, model: DiscreteLoop, alpha: float) -> LmiResult:
        """Try to prove decay rate ``alpha`` (1/s) of the sampled loop.

        :raises LmiInputError: alpha < 0 or not finite.
        """
        if not (math.isfinite(alpha) and alpha >= 0.0):
            msg = f'decay rate must be finite and >= 0, got {alpha!r}'
            raise LmiInputError(msg)
        data = _data(model, alpha)
        delay = model.steps * model.period
        prob, var = _problem(data)
        status, t = _run(prob, var['t'])
        if t is None:
            return LmiResult(alpha, delay, False, status, None, None)
        p, s, rm = (_sym(var[k].value) for k in ('p', 's', 'r'))
        big = sampled_blocks(data, p, s, rm)
        worst = max(float(np.linalg.eigvalsh(big)[-1]), float(-np.linalg.eigvalsh(p)[0]),
                    float(-np.linalg.eigvalsh(s)[0]), float(-np.linalg.eigvalsh(rm)[0]))
        ok = status == cp.OPTIMAL and t > EPS and worst < 0.0
        return LmiResult(alpha, delay, ok, status, t, worst)


def _problem(data: _Data) -> tuple[cp.Problem, dict[str, Any]]:
    """Eq. SD with the data as constants.

    It is affine in (P, S, R) without Schur blocks, so the semidefinite cone stays (n + r) wide
    (the solver's cost grows with about the sixth power of that width).
    """
    n, r = data.n, data.r
    e_w, y_n, y_d = _selectors(n, r)
    p = cp.Variable((n, n), symmetric=True)
    s = cp.Variable((r, r), symmetric=True)
    rm = cp.Variable((r, r), symmetric=True)
    t = cp.Variable()
    jen = y_n - y_d
    cross = e_w.T @ p @ data.d
    cd = data.d[:r]
    psi = (cross + cross.T + data.d_root.T @ p @ data.d_root + y_n.T @ s @ y_n
           - y_d.T @ s @ y_d - jen.T @ rm @ jen + cd.T @ rm @ cd)
    psi = 0.5 * (psi + psi.T)
    cons = [psi << -t * np.eye(n + r), p >> t * np.eye(n), s >> 0, rm >> 0,
            cpx.trace(p) + cpx.trace(s) + cpx.trace(rm) == 1.0]
    return cp.Problem(cp.Maximize(t), cons), {'p': p, 's': s, 'r': rm, 't': t}
