"""The paper's condition eq:lmi: infeasible, with a witness that holds for any variables."""

from __future__ import annotations

import numpy as np
import pytest

from teleop_core.config import TeleopConfig
from teleop_lmi.paper_lmi import paper_condition, theta_blocks, witness


def _spd(rng: np.random.Generator, scale: float) -> np.ndarray:
    m = rng.normal(size=(2, 2))
    return scale * (m @ m.T + 1e-3 * np.eye(2))


@pytest.mark.parametrize('delay', [0.0, 0.1])
def test_paper_condition_is_infeasible(baseline: TeleopConfig, delay: float) -> None:
    """eq:lmi is not certified at T = 0 and T = 0.1; its best margin is not positive."""
    res = paper_condition(baseline, forward_delay=delay, backward_delay=delay)
    assert not res.feasible
    assert res.status != 'optimal'
    assert res.margin is not None
    assert res.margin <= 0.0
    # The witness value at the solver's best point is positive and equals the identity's value.
    assert res.witness_value is not None
    assert res.witness_bound is not None
    assert res.witness_value > 0.0
    assert res.witness_value == pytest.approx(res.witness_bound, rel=1e-6)
    assert res.max_eig is not None
    assert res.max_eig >= res.witness_value * (1 - 1e-9)


@pytest.mark.parametrize('delay', [0.0, 0.1, 0.3])
def test_witness_holds_for_random_decision_variables(delay: float) -> None:
    """X = [0; Lambda e; 0; e] gives x^T Theta_m x = (Lambda e)^T S_s (Lambda e) > 0, numpy."""
    rng = np.random.default_rng(3)
    lam = np.diag([5.0, 2.5])
    for _ in range(200):
        q_m, q_s, r_s = (_spd(rng, 10.0 ** rng.uniform(-6, 3)) for _ in range(3))
        n1, n2, n3 = (10.0 ** rng.uniform(-3, 3) * rng.normal(size=(2, 2)) for _ in range(3))
        th = theta_blocks(100.0, 10.0, lam, delay, q_own=q_m, q_other=q_s, r_other=r_s,
                          n1=n1, n2=n2, n3=n3)
        e = rng.normal(size=2)
        x = witness(lam, e)
        s_s = q_s + delay * r_s
        expected = (lam @ e) @ s_s @ (lam @ e)
        value = x @ th @ x
        assert value > 0.0
        assert value == pytest.approx(expected, rel=1e-8, abs=1e-12 * np.abs(th).max())
        assert np.linalg.eigvalsh(th)[-1] > 0.0
