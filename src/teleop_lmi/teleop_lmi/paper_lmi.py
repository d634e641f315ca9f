r"""The paper's delay condition exactly as printed: eq:Theta-m, eq:Theta-s, eq:lmi.

Decision variables: :math:`Q_m, Q_s, R_m, R_s \succ 0` and free matrices
:math:`N_1, N_2, N_3, L_1, L_2, L_3` (all 2x2). Data: :math:`k_m = k_s = k`,
:math:`B_h, B_e` (the impedance dampings, as :math:`b I`), :math:`\Lambda_m = \Lambda_s`,
:math:`T_m, T_s`. Strict inequalities are imposed as ``<< -EPS I`` and ``>> EPS I``.

The condition can never hold (docs/paper.md; docs/stability.md, section 1): for
:math:`x = [0; \Lambda e; 0; e]` the printed blocks give
:math:`x^T\Theta_m x = (\Lambda e)^T S_s (\Lambda e) > 0` for every choice of the decision
variables, because the injected residual :math:`\Pi_m` (eq:residuals) vanishes there.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from teleop_core.config import TeleopConfig
from teleop_lmi.paper_table import PAPER_TABLE
from teleop_lmi.solve import cpx, solve_ladder, solved_value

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

SOLVER_LADDER: tuple[dict[str, float], ...] = (
    {},
    {'static_regularization_constant': 1e-7},
    {'static_regularization_constant': 1e-6},
)
"""Clarabel settings tried in turn: the defaults, then more static regularization."""


def _theta_rows(k: float, b: float, lam: np.ndarray, t_other: float, *, q_own: Any,
                q_other: Any, r_other: Any, n1: Any, n2: Any, n3: Any) -> list[list[Any]]:
    """The 4x4 blocks of eq:Theta-m, for numpy arrays or cvxpy variables alike.

    For Theta_m: ``q_own`` = Q_m, ``q_other`` = Q_s, ``r_other`` = R_s, ``t_other`` = T_m, so
    that S_s = Q_s + T_m R_s (Theta_s is the same with the slave's data and L_i).
    """
    eye = np.eye(lam.shape[0])
    s_other = q_other + t_other * r_other
    he_n3_lam = n3.T @ lam + (n3.T @ lam).T
    return [
        [-(k + b) * eye - (n2 + n2.T), -n1 - n2.T, n2.T, n2.T @ lam - n3],
        [(-n1 - n2.T).T, s_other - (n1 + n1.T), n1.T, n1.T @ lam - n3],
        [n2, n1, -q_own, n3],
        [(n2.T @ lam - n3).T, (n1.T @ lam - n3).T, n3.T, he_n3_lam],
    ]


def theta_blocks(k: float, b: float, lam: np.ndarray, t_other: float, *, q_own: np.ndarray,
                 q_other: np.ndarray, r_other: np.ndarray, n1: np.ndarray, n2: np.ndarray,
                 n3: np.ndarray) -> np.ndarray:
    """Theta_m of eq:Theta-m in numpy (Theta_s is the same with the slave's data and L_i).

    For Theta_m: ``q_own`` = Q_m, ``q_other`` = Q_s, ``r_other`` = R_s, ``t_other`` = T_m,
    so that S_s = Q_s + T_m R_s.
    """
    th = np.block(_theta_rows(k, b, lam, t_other, q_own=q_own, q_other=q_other,
                              r_other=r_other, n1=n1, n2=n2, n3=n3))
    return _sym(th)


def witness(lam: np.ndarray, e: np.ndarray | None = None) -> np.ndarray:
    """X = [r; v; w; e] = [0; Lambda e; 0; e], the witness of docs/paper.md (default e = [1, 0])."""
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


@dataclass(frozen=True)
class _Data:
    """The data of eq:lmi: gain k, dampings B_h and B_e, Lambda, delays T_m and T_s."""

    k: float
    bh: float
    be: float
    lam: np.ndarray
    tm: float
    ts: float

    @classmethod
    def of(cls, config: TeleopConfig, tm: float | None, ts: float | None) -> _Data:
        """The data of ``config``, with the delays replaced where given."""
        return cls(k=config.controller.k, bh=config.master.impedance.damping,
                   be=config.slave.impedance.damping,
                   lam=config.controller.sliding_lambda * np.eye(2),
                   tm=config.forward_delay if tm is None else float(tm),
                   ts=config.backward_delay if ts is None else float(ts))


def paper_condition(config: TeleopConfig, *, forward_delay: float | None = None,
                    backward_delay: float | None = None) -> PaperResult:
    """Solve eq:lmi for the configuration (delays default to the configured ones).

    Two problems: the strict feasibility problem (the verdict) and the margin problem (what the
    condition really gives for the paper's -lambda_max(Theta) column). Never raises on
    infeasibility.
    """
    data = _Data.of(config, forward_delay, backward_delay)
    status, feasible = _strict_verdict(data)
    margin_status, margin, point = _best_margin(data)
    max_eig = wval = wbound = None
    if point is not None:
        max_eig = _max_eig(data, point)
        wval, wbound = _witness_values(data, point)
    return PaperResult(data.tm, data.ts, feasible, status, margin, margin_status, max_eig, wval,
                       wbound)


def _variables() -> dict[str, cp.Variable]:
    out = {name: cp.Variable((2, 2), symmetric=True) for name in ('qm', 'qs', 'rm', 'rs')}
    out.update({name: cp.Variable((2, 2)) for name in ('n1', 'n2', 'n3', 'l1', 'l2', 'l3')})
    return out


def _constraints(d: _Data, v: Mapping[str, cp.Variable], t: Any) -> list[Any]:
    """Theta_m, Theta_s << -t I and Q_m, Q_s, R_m, R_s >> EPS I."""
    eye2, eye8 = np.eye(2), np.eye(8)
    thetas = [cpx.bmat(_theta_rows(d.k, d.bh, d.lam, d.tm, **_side_vars(v, 'master'))),
              cpx.bmat(_theta_rows(d.k, d.be, d.lam, d.ts, **_side_vars(v, 'slave')))]
    neg = [0.5 * (th + th.T) << -t * eye8 for th in thetas]
    return [*neg, *(v[name] >> EPS * eye2 for name in ('qm', 'qs', 'rm', 'rs'))]


def _values(v: Mapping[str, cp.Variable]) -> dict[str, np.ndarray]:
    return {name: np.asarray(x.value) for name, x in v.items()}


def _strict_verdict(d: _Data) -> tuple[str, bool]:
    """(status, feasible) of the strict problem; feasible needs the numpy eigenvalues too."""
    v = _variables()
    status = solve_ladder(cp.Problem(cp.Minimize(0), _constraints(d, v, EPS)), SOLVER_LADDER)
    return status, status == cp.OPTIMAL and _max_eig(d, _values(v)) < 0.0


def _best_margin(d: _Data) -> tuple[str, float | None, dict[str, np.ndarray] | None]:
    """(status, margin, solver's point) of the margin problem (entries bounded by BOUND)."""
    v = _variables()
    t = cp.Variable()
    box = [cpx.abs(x) <= BOUND for x in v.values()]
    status = solve_ladder(cp.Problem(cp.Maximize(t), [*_constraints(d, v, t), *box]),
                          SOLVER_LADDER)
    margin = solved_value(status, t)
    return status, margin, None if margin is None else _values(v)


def _sym(x: np.ndarray) -> np.ndarray:
    return np.asarray(0.5 * (x + x.T), dtype=float)


def _side_vars(v: Mapping[str, Any], side: str) -> dict[str, Any]:
    """Map the decision variables onto theta_blocks' arguments for Theta_m or Theta_s."""
    if side == 'master':
        return {'q_own': v['qm'], 'q_other': v['qs'], 'r_other': v['rs'], 'n1': v['n1'],
                'n2': v['n2'], 'n3': v['n3']}
    return {'q_own': v['qs'], 'q_other': v['qm'], 'r_other': v['rm'], 'n1': v['l1'],
            'n2': v['l2'], 'n3': v['l3']}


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
