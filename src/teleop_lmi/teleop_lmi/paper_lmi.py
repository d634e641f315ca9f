r"""The paper's delay condition exactly as printed: eq:Theta-m, eq:Theta-s, eq:lmi.

Decision variables: :math:`Q_m, Q_s, R_m, R_s \succ 0` and free matrices
:math:`N_1, N_2, N_3, L_1, L_2, L_3` (all 2x2). Data: :math:`k_m = k_s = k`,
:math:`B_h, B_e` (the impedance dampings, as :math:`b I`), :math:`\Lambda_m = \Lambda_s`,
:math:`T_m, T_s`. Strict inequalities are imposed as ``<< -EPS I`` and ``>> EPS I``.

The condition can never hold (PAPER_NOTES; stability.md, section 1): for
:math:`x = [0; \Lambda e; 0; e]` the printed blocks give
:math:`x^T\Theta_m x = (\Lambda e)^T S_s (\Lambda e) > 0` for every choice of the decision
variables, because the injected residual :math:`\Pi_m` (eq:residuals) vanishes there.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from teleop_core.config import TeleopConfig

__all__ = [
    'EPS',
    'PAPER_TABLE',
    'PaperResult',
    'paper_condition',
    'theta_blocks',
    'witness',
]

EPS = 1e-6
"""Margin of the strict inequalities of eq:lmi (Theta << -EPS I, Q, R >> EPS I)."""

BOUND = 1e3
"""Entry bound on the free matrices in the margin problem (keeps the maximum finite)."""

PAPER_TABLE: tuple[tuple[float, float, str], ...] = (
    (0.05, 442.1, 'Feasible'),
    (0.10, 330.6, 'Feasible'),
    (0.15, 209.2, 'Feasible'),
    (0.20, 107.1, 'Feasible'),
    (0.256, 0.0, 'Boundary of feasibility'),
    (0.30, -0.26, 'Infeasible'),
)
"""tab:LMI_feasibility: (T, -lambda_max(Theta) as printed, status as printed)."""

_cpx: Any = cp
"""cvxpy's atoms (bmat, vstack, trace, abs) and Problem.solve carry no type hints."""


def _solve_untyped(prob: cp.Problem, **kwargs: Any) -> None:
    solve: Any = prob.solve
    solve(**kwargs)


def _he(x: np.ndarray) -> np.ndarray:
    return np.asarray(x + x.T, dtype=float)


def theta_blocks(k: float, b: float, lam: np.ndarray, t_other: float, *, q_own: np.ndarray,
                 q_other: np.ndarray, r_other: np.ndarray, n1: np.ndarray, n2: np.ndarray,
                 n3: np.ndarray) -> np.ndarray:
    """Theta_m of eq:Theta-m in numpy (Theta_s is the same with the slave's data and L_i).

    For Theta_m: ``q_own`` = Q_m, ``q_other`` = Q_s, ``r_other`` = R_s, ``t_other`` = T_m,
    so that S_s = Q_s + T_m R_s.
    """
    n = lam.shape[0]
    eye = np.eye(n)
    s_other = q_other + t_other * r_other
    th = np.block([
        [-(k * eye + b * eye) - _he(n2), -n1 - n2.T, n2.T, n2.T @ lam - n3],
        [(-n1 - n2.T).T, s_other - _he(n1), n1.T, n1.T @ lam - n3],
        [n2, n1, -q_own, n3],
        [(n2.T @ lam - n3).T, (n1.T @ lam - n3).T, n3.T, _he(n3.T @ lam)],
    ])
    return np.asarray(0.5 * (th + th.T), dtype=float)


def witness(lam: np.ndarray, e: np.ndarray | None = None) -> np.ndarray:
    """X = [r; v; w; e] = [0; Lambda e; 0; e] of PAPER_NOTES (default e = [1, 0])."""
    n = lam.shape[0]
    e = np.eye(n)[0] if e is None else np.asarray(e, dtype=float)
    return np.concatenate([np.zeros(n), lam @ e, np.zeros(n), e])


@dataclass(frozen=True)
class PaperResult:
    """Verdict of eq:lmi at (T_m, T_s) with the witness checked in numpy."""

    forward_delay: float
    backward_delay: float
    feasible: bool
    """True only if the strict problem is solved and the numpy eigenvalues confirm it."""
    status: str
    """Solver status of the strict feasibility problem (expected: infeasible)."""
    margin: float | None
    """max of min(-lambda_max(Theta_m), -lambda_max(Theta_s)) with Q, R >= EPS I and
    |N|, |L| <= BOUND: the number tab:LMI_feasibility prints (it is never positive)."""
    margin_status: str
    max_eig: float | None
    """max(lambda_max(Theta_m), lambda_max(Theta_s)) at the margin problem's point, in numpy."""
    witness_value: float | None
    """x^T Theta_m x / |x|^2 at that point for the witness x (positive: Theta_m is not < 0)."""
    witness_bound: float | None
    """(Lambda e)^T S_s (Lambda e) / |x|^2, the value the identity predicts."""


def _variables() -> dict[str, cp.Variable]:
    out = {name: cp.Variable((2, 2), symmetric=True) for name in ('qm', 'qs', 'rm', 'rs')}
    out.update({name: cp.Variable((2, 2)) for name in ('n1', 'n2', 'n3', 'l1', 'l2', 'l3')})
    return out


def _theta_expr(k: float, b: float, lam: np.ndarray, t_other: float, *, q_own: cp.Variable,
                q_other: cp.Variable, r_other: cp.Variable, n1: cp.Variable, n2: cp.Variable,
                n3: cp.Variable) -> cp.Expression:
    eye = np.eye(2)
    s_other = q_other + t_other * r_other
    th = _cpx.bmat([
        [-(k + b) * eye - (n2 + n2.T), -n1 - n2.T, n2.T, n2.T @ lam - n3],
        [(-n1 - n2.T).T, s_other - (n1 + n1.T), n1.T, n1.T @ lam - n3],
        [n2, n1, -q_own, n3],
        [(n2.T @ lam - n3).T, (n1.T @ lam - n3).T, n3.T, n3.T @ lam + lam @ n3],
    ])
    sym: cp.Expression = 0.5 * (th + th.T)
    return sym


def _solve(prob: cp.Problem) -> str:
    """Solve with Clarabel, retrying with more static regularization on a solver failure."""
    status = 'solver_error'
    for options in ({}, {'static_regularization_constant': 1e-7},
                    {'static_regularization_constant': 1e-6}):
        try:
            with warnings.catch_warnings():
                warnings.filterwarnings('ignore', message='Solution may be inaccurate')
                _solve_untyped(prob, solver='CLARABEL', warm_start=False, **options)
        except cp.SolverError:
            continue
        status = str(prob.status)
        if status in (cp.OPTIMAL, cp.INFEASIBLE):
            break
    return status


def paper_condition(config: TeleopConfig, *, forward_delay: float | None = None,
                    backward_delay: float | None = None) -> PaperResult:
    """Solve eq:lmi for the configuration (delays default to the configured ones).

    Two problems: the strict feasibility problem (the verdict) and the margin problem (what the
    condition really gives for the paper's -lambda_max(Theta) column). Never raises on
    infeasibility.
    """
    tm = config.forward_delay if forward_delay is None else float(forward_delay)
    ts = config.backward_delay if backward_delay is None else float(backward_delay)
    k = config.controller.k
    bh, be = config.master.impedance.damping, config.slave.impedance.damping
    lam = config.controller.sliding_lambda * np.eye(2)
    eye2, eye8 = np.eye(2), np.eye(8)
    data = _Data(k, bh, be, lam, tm, ts)

    v = _variables()
    th_m = _theta_expr(k, bh, lam, tm, **_side_vars(v, 'master'))
    th_s = _theta_expr(k, be, lam, ts, **_side_vars(v, 'slave'))
    pos = [v[name] >> EPS * eye2 for name in ('qm', 'qs', 'rm', 'rs')]
    strict = cp.Problem(cp.Minimize(0), [th_m << -EPS * eye8, th_s << -EPS * eye8, *pos])
    status = _solve(strict)
    feasible = False
    if status == cp.OPTIMAL:
        nums = {name: np.asarray(x.value) for name, x in v.items()}
        feasible = _max_eig(data, nums) < 0.0

    v = _variables()
    t = cp.Variable()
    th_m = _theta_expr(k, bh, lam, tm, **_side_vars(v, 'master'))
    th_s = _theta_expr(k, be, lam, ts, **_side_vars(v, 'slave'))
    pos = [v[name] >> EPS * eye2 for name in ('qm', 'qs', 'rm', 'rs')]
    box = [_cpx.abs(x) <= BOUND for x in v.values()]
    margin_prob = cp.Problem(cp.Maximize(t), [th_m << -t * eye8, th_s << -t * eye8, *pos, *box])
    margin_status = _solve(margin_prob)
    margin = max_eig = wval = wbound = None
    if margin_status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and t.value is not None:
        margin = float(t.value)
        nums = {name: np.asarray(x.value) for name, x in v.items()}
        max_eig = _max_eig(data, nums)
        wval, wbound = _witness_values(data, nums)
    return PaperResult(tm, ts, feasible, status, margin, margin_status, max_eig, wval, wbound)


def _sym(x: np.ndarray) -> np.ndarray:
    return np.asarray(0.5 * (x + x.T), dtype=float)


def _side_vars(v: Mapping[str, Any], side: str) -> dict[str, Any]:
    """Map the decision variables onto theta_blocks' arguments for Theta_m or Theta_s."""
    if side == 'master':
        return {'q_own': v['qm'], 'q_other': v['qs'], 'r_other': v['rs'], 'n1': v['n1'],
                'n2': v['n2'], 'n3': v['n3']}
    return {'q_own': v['qs'], 'q_other': v['qm'], 'r_other': v['rm'], 'n1': v['l1'],
            'n2': v['l2'], 'n3': v['l3']}


@dataclass(frozen=True)
class _Data:
    k: float
    bh: float
    be: float
    lam: np.ndarray
    tm: float
    ts: float


def _numeric(v: dict[str, np.ndarray], side: str) -> dict[str, Any]:
    out = _side_vars(v, side)
    for key in ('q_own', 'q_other', 'r_other'):
        out[key] = _sym(out[key])
    return out


def _max_eig(d: _Data, v: dict[str, np.ndarray]) -> float:
    th_m = theta_blocks(d.k, d.bh, d.lam, d.tm, **_numeric(v, 'master'))
    th_s = theta_blocks(d.k, d.be, d.lam, d.ts, **_numeric(v, 'slave'))
    return float(max(np.linalg.eigvalsh(th_m)[-1], np.linalg.eigvalsh(th_s)[-1]))


def _witness_values(d: _Data, v: dict[str, np.ndarray]) -> tuple[float, float]:
    th_m = theta_blocks(d.k, d.bh, d.lam, d.tm, **_numeric(v, 'master'))
    x = witness(d.lam)
    e = x[6:]
    s_s = _sym(v['qs']) + d.tm * _sym(v['rs'])
    nx = float(x @ x)
    return float(x @ th_m @ x) / nx, float((d.lam @ e) @ s_s @ (d.lam @ e)) / nx
