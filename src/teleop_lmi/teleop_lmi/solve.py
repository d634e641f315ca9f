"""Solving the certificate's semidefinite programs with Clarabel, through one retry ladder.

Clarabel occasionally fails on the first KKT factorization of an LMI, or stops at an inaccurate
status, under one static regularization and succeeds under another. :func:`solve_ladder` tries a
problem under each settings of its ladder in turn until the status is final (optimal or
infeasible). The sound LMI (:mod:`teleop_lmi.decay_lmi`) and the paper's condition
(:mod:`teleop_lmi.paper_lmi`) differ only in their ladders.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import cvxpy as cp

__all__ = ['FINAL_STATUSES', 'SOLVER', 'SOLVER_ERROR', 'cpx', 'solve_ladder', 'solved_value']

SOLVER = 'CLARABEL'
SOLVER_ERROR = 'solver_error'
"""Status reported when every attempt raised ``cvxpy.SolverError``."""
FINAL_STATUSES = (cp.OPTIMAL, cp.INFEASIBLE)
"""Statuses that end the ladder: another setting would not change the verdict."""
_SOLVED = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)

cpx: Any = cp
"""cvxpy's atoms (bmat, vstack, trace, abs) and Problem.solve carry no type hints."""


def solve_ladder(prob: cp.Problem, ladder: Sequence[Mapping[str, float]]) -> str:
    """Solve ``prob`` with Clarabel under each settings of ``ladder`` until a final status.

    Returns the status of the last attempt that returned: a later attempt that raises leaves the
    problem's status and values as the earlier one set them, so they stay consistent.
    :data:`SOLVER_ERROR` when every attempt raised (or the ladder is empty).
    """
    status = SOLVER_ERROR
    solve: Any = prob.solve
    for settings in ladder:
        try:
            with warnings.catch_warnings():
                # An inaccurate status is the caller's to judge (it is never a certificate).
                warnings.filterwarnings('ignore', message='Solution may be inaccurate')
                solve(solver=SOLVER, warm_start=False, **settings)
        except cp.SolverError:
            continue
        status = str(prob.status)
        if status in FINAL_STATUSES:
            break
    return status


def solved_value(status: str, var: cp.Variable) -> float | None:
    """The scalar ``var`` at the solution when ``status`` has one (optimal, even inaccurate)."""
    if status not in _SOLVED or var.value is None:
        return None
    return float(var.value)
