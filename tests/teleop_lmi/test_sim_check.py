"""The nonlinear simulator against the nominal linear loop."""

from __future__ import annotations

import numpy as np
import pytest

from teleop_core.config import TeleopConfig
from teleop_lmi.linear_loop import linear_loop
from teleop_lmi.sim_check import linear_response, simulated_decay


def test_linear_response_decays_at_the_exact_rate(baseline: TeleopConfig) -> None:
    """The stepped linear loop ends below the bound exp(-alpha_exact t) times a few."""
    loop = linear_loop(baseline)
    x0 = np.zeros(8)
    x0[0] = 1.0
    t, x = linear_response(loop, x0, 0.1, 0.1, 20.0)
    assert np.all(np.isfinite(x))
    assert np.max(np.abs(x[-1000:])) < 10.0 * np.exp(-0.2 * t[-1])


@pytest.mark.slow
def test_simulator_matches_the_linear_loop(baseline: TeleopConfig) -> None:
    """Baseline: the simulator's decay is within 15 % of the linear loop's, no saturation."""
    res = simulated_decay(baseline)
    assert not res.saturated
    assert abs(res.relative_error) < 0.15
    assert res.alpha_sim > 0.5 * res.alpha_exact
