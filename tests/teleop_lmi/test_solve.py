"""The solver retry ladder shared by the sound LMI and the paper's condition."""

from __future__ import annotations

from typing import Any

import cvxpy as cp
import numpy as np
import pytest

from teleop_lmi.decay_lmi import SOLVER_LADDER as DECAY_LADDER
from teleop_lmi.paper_lmi import SOLVER_LADDER as PAPER_LADDER
from teleop_lmi.solve import SOLVER, SOLVER_ERROR, solve_ladder, solved_value

RAISE = 'raise'


class _Scripted:
    """Stands in for a cvxpy Problem: each solve() call plays the next scripted outcome."""

    def __init__(self, outcomes: list[str]):
        self.outcomes = list(outcomes)
        self.calls: list[dict[str, Any]] = []
        self.status: str | None = None

    def solve(self, **kwargs: Any) -> None:
        self.calls.append(kwargs)
        outcome = self.outcomes.pop(0)
        if outcome == RAISE:
            raise cp.SolverError('scripted failure')
        self.status = outcome


LADDER = ({'a': 1.0}, {'b': 2.0}, {'c': 3.0})


@pytest.mark.parametrize(('outcomes', 'status', 'calls'), [
    (['optimal', 'optimal', 'optimal'], 'optimal', 1),
    (['infeasible', 'optimal', 'optimal'], 'infeasible', 1),          # final: no second try
    ([RAISE, 'optimal', 'optimal'], 'optimal', 2),                    # a failure moves on
    (['optimal_inaccurate', 'infeasible', 'optimal'], 'infeasible', 2),  # not final: moves on
    (['optimal_inaccurate', RAISE, RAISE], 'optimal_inaccurate', 3),  # last returned status kept
    ([RAISE, RAISE, RAISE], SOLVER_ERROR, 3),
])
def test_ladder_stops_at_the_first_final_status(outcomes: list[str], status: str,
                                                calls: int) -> None:
    """Settings are tried in order until optimal or infeasible; failures fall through."""
    prob = _Scripted(outcomes)
    assert solve_ladder(prob, LADDER) == status  # type: ignore[arg-type]
    assert len(prob.calls) == calls
    for got, settings in zip(prob.calls, LADDER, strict=False):
        assert got == {'solver': SOLVER, 'warm_start': False, **settings}


def test_empty_ladder_is_a_solver_error() -> None:
    assert solve_ladder(_Scripted([]), ()) == SOLVER_ERROR  # type: ignore[arg-type]


def test_real_problems_feasible_and_infeasible() -> None:
    """On Clarabel: max t with t I << P, tr P = 1 gives t = 1/n; an empty box is infeasible."""
    p = cp.Variable((3, 3), symmetric=True)
    t = cp.Variable()
    prob = cp.Problem(cp.Maximize(t), [p >> t * np.eye(3), cp.trace(p) == 1.0])
    status = solve_ladder(prob, DECAY_LADDER)
    assert status == cp.OPTIMAL
    value = solved_value(status, t)
    assert value == pytest.approx(1.0 / 3.0, rel=1e-6)

    x = cp.Variable()
    empty = cp.Problem(cp.Maximize(x), [x >= 1.0, x <= 0.0])
    status = solve_ladder(empty, PAPER_LADDER)
    assert status == cp.INFEASIBLE
    assert solved_value(status, x) is None
