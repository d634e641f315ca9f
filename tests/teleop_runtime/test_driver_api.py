"""The teleop_core driver-mode API the nodes use (no DDS).

``SideStepper.control`` runs the controller on a measured state and ``ArmStepper`` is the arm
alone; sampled at every step with no latency they must reproduce the built-in closed loop.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from teleop_core.config import Side, load_config
from teleop_core.errors import SampleError
from teleop_core.sim import simulate
from teleop_core.stepper import ArmStepper, SideStepper
from tests.ros_harness import CONFIG


def test_controller_on_measurements_reproduces_the_built_in_loop() -> None:
    """Arm and controller split apart, wired step by step, track the compiled closed loop."""
    config = load_config(CONFIG, gains='low', duration=2.0)
    h_ns, pe = round(config.dt * 1e9), config.publish_every
    delay = {s: round(config.line_delay_to(s) / config.dt) for s in Side}
    arms = {s: ArmStepper(config, s) for s in Side}
    ctl = {s: SideStepper(config, s, builtin_operator=False) for s in Side}
    lines: dict[Side, deque[tuple[int, np.ndarray]]] = {s: deque() for s in Side}
    q_master = []
    for k in range(config.n_steps):
        arms[Side.MASTER].set_external_force(config.operator.force_at(k * config.dt), 0.0)
        if k % pe == 0:
            for s in Side:
                lines[s].append((k, arms[s].x.copy()))
            q_master.append(arms[Side.MASTER].x[0])
        for s in Side:
            while lines[s.remote] and lines[s.remote][0][0] + delay[s] <= k:
                kk, x = lines[s.remote].popleft()
                ctl[s].receive(kk * h_ns, x[:2], x[2:])
            arms[s].command(ctl[s].control(arms[s].x[:2], arms[s].x[2:], 1))
        for s in Side:
            arms[s].advance(1)
    reference = simulate(config).master.q[:, 0]
    assert np.max(np.abs(np.array(q_master) - reference)) < 1e-3


def test_control_refuses_bad_measurements_and_periods() -> None:
    """A non-finite measurement or a period below one step is an error, not a silent torque."""
    config = load_config(CONFIG)
    st = SideStepper(config, Side.SLAVE, builtin_operator=False)
    with pytest.raises(SampleError, match='measured q'):
        st.control([np.nan, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match='n must be >= 1'):
        st.control([0.0, 0.0], [0.0, 0.0], 0)
    with pytest.raises(SampleError, match='external force'):
        st.set_external_force(float('inf'), 0.0)
