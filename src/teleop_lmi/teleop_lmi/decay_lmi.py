r"""A sound, delay-dependent LMI for a guaranteed decay rate (docs/stability.md, section 5).

The round-trip loop is written with its delayed output, :math:`\dot z = A z + E\,y(t-h)`,
:math:`y = C z` (only the transmitted PD signal is delayed; :math:`B = EC`). For a rate
:math:`\alpha \ge 0`, :math:`w = e^{\alpha t} z` obeys
:math:`\dot w = (A + \alpha I) w + e^{\alpha h} E\,C w(t-h)`, and z decays at least at rate
alpha when w is asymptotically stable (stability.md, Lemma 2). The stability of w is proved
with the Bessel-Legendre Lyapunov-Krasovskii functional of order N (Seuret and Gouaisbaut,
Systems & Control Letters 81, 2015), put on the delayed output:

.. math::
    V = \eta^T P \eta + \int_{t-h}^t y^T S y + h \int_{-h}^0 \int_{t+\theta}^t
        \dot y^T R \dot y, \qquad
    \eta = [w, \Omega_0, \dots, \Omega_{N-1}],\
    \Omega_k = \tfrac1h \int_{-h}^0 \ell_k(\theta) y(t+\theta) d\theta,

with the Legendre polynomials l_k shifted to [-h, 0]. Bessel's inequality bounds the double
integral and gives the LMI of :func:`lmi_blocks` (stability.md, eq. BL). The data enter through
cvxpy Parameters (DPP), so the problem is compiled once per (n, r, N) and reused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import cvxpy as cp
import numpy as np
from scipy import linalg

from teleop_lmi.errors import LmiInputError
from teleop_lmi.legendre import LEGENDRE_ORDER, gamma_rows
from teleop_lmi.solve import SOLVER, cpx, solve_ladder, solved_value

__all__ = [
    'DecayLmi',
    'LmiResult',
    'Realization',
    'lmi_blocks',
    'lyapunov_blocks',
    'realize',
]

EPS = 1e-7
"""Margin of the strict inequalities. The LMI is solved as ``Phi << -t I``, ``P_pos >> t I``
with tr P_pos + tr S + tr R = 1 and t maximized (P_pos, S, R are positive semidefinite at any
feasible point, so this bounds the problem; tr P alone does not); a certificate needs t > EPS,
status optimal, and the numpy eigenvalues of the rebuilt matrices strictly on the right side
of zero."""

SOLVER_LADDER: tuple[dict[str, float], ...] = (
    {'static_regularization_constant': 1e-7, 'max_threads': 1},
    {'max_threads': 1},
    {'static_regularization_constant': 1e-6, 'max_threads': 1},
)
"""Clarabel settings tried in turn while the status is neither optimal nor infeasible. The default
static regularization (1e-8) sometimes fails on the first KKT factorization of eq. BL."""


@dataclass(frozen=True)
class LmiResult:
    """Outcome of one decay-rate LMI at (alpha, h)."""

    alpha: float
    delay: float
    feasible: bool
    """Solver optimal, margin above EPS and the numpy re-verification passed."""
    status: str
    margin: float | None
    """The solver's t (Phi << -t I, positivity >> t I)."""
    verified_max_eig: float | None
    """max(lambda_max(Phi), -lambda_min(P_pos), -lambda_min(S)), recomputed in numpy."""
    solver: str = SOLVER


def _layout(n: int, r: int, order: int) -> tuple[int, list[slice]]:
    sizes = [n, r] + [r] * order
    offs = np.concatenate([[0], np.cumsum(sizes)])
    return int(offs[-1]), [slice(int(offs[i]), int(offs[i + 1])) for i in range(len(sizes))]


def _selectors(n: int, r: int, order: int, c: np.ndarray | None
               ) -> tuple[np.ndarray, list[np.ndarray], np.ndarray, np.ndarray]:
    """(G_eta, [Gamma_k without the C part], e_w, e_yh) as constant matrices on xi."""
    dim, sl = _layout(n, r, order)

    def e(i: int) -> np.ndarray:
        rows = sl[i].stop - sl[i].start
        out = np.zeros((rows, dim))
        out[:, sl[i]] = np.eye(rows)
        return out

    g_eta = np.vstack([e(0)] + [e(2 + k) for k in range(order)])
    gam = []
    for g in gamma_rows(order):
        m = g[1] * e(1)
        for j in range(order):
            m = m + g[2 + j] * e(2 + j)
        if c is not None:
            m = m + c @ e(0)
        gam.append(m)
    return g_eta, gam, e(0), e(1)


def lmi_blocks(a: np.ndarray, e_mat: np.ndarray, c: np.ndarray, h: float, alpha: float, *,
               order: int, p: np.ndarray, s: np.ndarray, r_mat: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Rebuild (derivative LMI, positivity matrix) of eq. BL in numpy from given P, S, R.

    The decay rate ``alpha`` is proved when the first is negative definite, the second positive
    definite and S positive semidefinite (R > 0 is implied by the first).
    """
    n, r = a.shape[0], c.shape[0]
    g_eta, gam, e_w, e_yh = _selectors(n, r, order, c)
    fx = (a + alpha * np.eye(n)) @ e_w + math.exp(alpha * h) * e_mat @ e_yh
    f_eta = np.vstack([fx] + [gam[k] / h for k in range(order)])
    cross = g_eta.T @ p @ f_eta
    cy = c @ e_w
    phi = cross + cross.T + cy.T @ s @ cy - e_yh.T @ s @ e_yh
    for k in range(order + 1):
        phi -= (2 * k + 1) * gam[k].T @ r_mat @ gam[k]
    rf = r_mat @ (h * c @ fx)
    big = np.block([[phi, rf.T], [rf, -r_mat]])
    pos = p.copy()
    for k in range(order):
        blk = slice(n + k * r, n + (k + 1) * r)
        pos[blk, blk] += h * (2 * k + 1) * s
    return 0.5 * (big + big.T), 0.5 * (pos + pos.T)


@dataclass(frozen=True)
class Realization:
    """z~ = Q D^-1 z: A~ = Q D^-1 A D Q^T, B~ = E~ [I_r, 0] (stability.md, 5.4).

    D is a diagonal balancing of A + B, Q is orthogonal with C~ = [I_r, 0], so the delayed
    output y = C~ z~ is the first r coordinates. The LMI is invariant under this similarity.
    """

    a: np.ndarray
    e: np.ndarray
    c: np.ndarray
    scale: np.ndarray
    q: np.ndarray


def realize(a: np.ndarray, b: np.ndarray, *, rtol: float = 1e-12) -> Realization:
    """Balance and rotate (A, B) so that B = E [I_r, 0] (see :class:`Realization`)."""
    n = a.shape[0]
    _, (scale, _) = linalg.matrix_balance(a + b, permute=False, separate=True)
    a1 = (a * scale[None, :]) / scale[:, None]
    b1 = (b * scale[None, :]) / scale[:, None]
    u, sv, vt = np.linalg.svd(b1)
    rank = max(1, int(np.sum(sv > rtol * max(float(sv[0]), 1e-300))))
    e0 = u[:, :rank] * sv[:rank]
    q = vt
    c = np.zeros((rank, n))
    c[:, :rank] = np.eye(rank)
    return Realization(a=q @ a1 @ q.T, e=q @ e0, c=c, scale=scale, q=q)


class DecayLmi:
    """The decay-rate LMI of eq. BL with Legendre order N.

    :meth:`solve` realizes (A, B) as in :func:`realize` and solves the problem compiled for
    (n, r, N), reused for every (A, B, h, alpha) of these sizes (cvxpy DPP).
    """

    def __init__(self, order: int = LEGENDRE_ORDER):
        if order < 0:
            msg = f'Legendre order must be >= 0, got {order}'
            raise LmiInputError(msg)
        self.order = order

    def solve(self, a: np.ndarray, b: np.ndarray, h: float, alpha: float) -> LmiResult:
        """Try to prove decay rate ``alpha`` of z' = A z + B z(t - h); never raises on failure.

        :raises LmiInputError: shapes do not match, h < 0, or alpha < 0 or not finite.
        """
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        n = a.shape[0]
        if a.shape != (n, n) or b.shape != (n, n):
            msg = f'A and B must be square of the same size, got {a.shape} and {b.shape}'
            raise LmiInputError(msg)
        if not (math.isfinite(h) and h >= 0.0):
            msg = f'delay must be finite and >= 0, got {h!r}'
            raise LmiInputError(msg)
        if not (math.isfinite(alpha) and alpha >= 0.0):
            msg = f'decay rate must be finite and >= 0, got {alpha!r}'
            raise LmiInputError(msg)
        if h == 0.0 or not np.any(b):
            return self._solve_free(a + b, alpha, h)
        # Time in units of h: (A, B, h, alpha) -> (hA, hB, 1, h alpha); eq. BL is invariant.
        real = realize(h * a, h * b)
        r = real.c.shape[0]
        delay, alpha_s = h, h * alpha
        h = 1.0
        prob, par, var = _delay_problem(n, r, self.order)
        dim, _ = _layout(n, r, self.order)
        fx = np.zeros((n, dim))
        fx[:, :n] = real.a + alpha_s * np.eye(n)
        fx[:, n:n + r] = math.exp(alpha_s) * real.e
        par['fx'].value = fx
        par['hcfx'].value = h * fx[:r, :]
        par['invh'].value = 1.0 / h
        par['h'].value = h
        status, t = _run(prob, var['t'])
        if t is None:
            return LmiResult(alpha, delay, False, status, None, None)
        p, s, rm = (_sym(var[k].value) for k in ('p', 's', 'r'))
        big, pos = lmi_blocks(real.a, real.e, real.c, 1.0, alpha_s, order=self.order, p=p,
                              s=s, r_mat=rm)
        worst = max(float(np.linalg.eigvalsh(big)[-1]), float(-np.linalg.eigvalsh(pos)[0]),
                    float(-np.linalg.eigvalsh(s)[0]))
        ok = status == cp.OPTIMAL and t > EPS and worst < 0.0
        return LmiResult(alpha, delay, ok, status, t, worst)

    def _solve_free(self, a: np.ndarray, alpha: float, h: float) -> LmiResult:
        _, (scale, _) = linalg.matrix_balance(a, permute=False, separate=True)
        a = (a * scale[None, :]) / scale[:, None]
        prob, par, var = _free_problem(a.shape[0])
        par['a'].value = a + alpha * np.eye(a.shape[0])
        status, t = _run(prob, var['t'])
        if t is None:
            return LmiResult(alpha, h, False, status, None, None)
        lyap, pos = lyapunov_blocks(a, alpha, _sym(var['p'].value))
        worst = max(float(np.linalg.eigvalsh(lyap)[-1]), float(-np.linalg.eigvalsh(pos)[0]))
        ok = status == cp.OPTIMAL and t > EPS and worst < 0.0
        return LmiResult(alpha, h, ok, status, t, worst)


def lyapunov_blocks(a: np.ndarray, alpha: float, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return ((A + alpha I)^T P + P (A + alpha I), P), the delay-free certificate (h = 0)."""
    a_al = a + alpha * np.eye(a.shape[0])
    lyap = a_al.T @ p + p @ a_al
    return 0.5 * (lyap + lyap.T), 0.5 * (p + p.T)


def _sym(x: Any) -> np.ndarray:
    m = np.asarray(x, dtype=float)
    return np.asarray(0.5 * (m + m.T), dtype=float)


def _run(prob: cp.Problem, t: cp.Variable) -> tuple[str, float | None]:
    status = solve_ladder(prob, SOLVER_LADDER)
    return status, solved_value(status, t)


Compiled = tuple[cp.Problem, dict[str, cp.Parameter], dict[str, cp.Variable]]


@lru_cache(maxsize=16)
def _delay_problem(n: int, r: int, order: int) -> Compiled:
    dim, _ = _layout(n, r, order)
    c = np.zeros((r, n))
    c[:, :r] = np.eye(r)
    g_eta, gam, e_w, e_yh = _selectors(n, r, order, c)
    p = cp.Variable((n + r * order, n + r * order), symmetric=True)
    s = cp.Variable((r, r), symmetric=True)
    rm = cp.Variable((r, r), symmetric=True)
    t = cp.Variable()
    fx = cp.Parameter((n, dim))
    hcfx = cp.Parameter((r, dim))
    invh = cp.Parameter(nonneg=True)
    h = cp.Parameter(nonneg=True)
    f_eta = cpx.vstack([fx] + [invh * gam[k] for k in range(order)])
    cross = g_eta.T @ p @ f_eta
    cy = c @ e_w
    phi = cross + cross.T + cy.T @ s @ cy - e_yh.T @ s @ e_yh
    for k in range(order + 1):
        phi = phi - (2 * k + 1) * (gam[k].T @ rm @ gam[k])
    rf = rm @ hcfx
    big = cpx.bmat([[phi, rf.T], [rf, -rm]])
    big = 0.5 * (big + big.T)
    pos: Any = p
    if order:
        blocks = [[np.zeros((n, n))] + [np.zeros((n, r))] * order]
        for i in range(order):
            row: list[Any] = [np.zeros((r, n))]
            row += [(2 * i + 1) * h * s if j == i else np.zeros((r, r)) for j in range(order)]
            blocks.append(row)
        pos = p + cpx.bmat(blocks)
    pos = 0.5 * (pos + pos.T)
    cons = [big << -t * np.eye(big.shape[0]), pos >> t * np.eye(n + r * order), s >> 0,
            cpx.trace(pos) + cpx.trace(s) + cpx.trace(rm) == 1.0]
    prob = cp.Problem(cp.Maximize(t), cons)
    return prob, {'fx': fx, 'hcfx': hcfx, 'invh': invh, 'h': h}, {'p': p, 's': s, 'r': rm, 't': t}


@lru_cache(maxsize=16)
def _free_problem(n: int) -> Compiled:
    p = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    a = cp.Parameter((n, n))
    lyap = a.T @ p + p @ a
    cons = [0.5 * (lyap + lyap.T) << -t * np.eye(n), p >> t * np.eye(n), cpx.trace(p) == 1.0]
    prob = cp.Problem(cp.Maximize(t), cons)
    return prob, {'a': a}, {'p': p, 't': t}
