"""Guarded stepping: the link deadline stops the compiled path; holding damps the arm bounded."""

from __future__ import annotations

import numpy as np
import pytest

from teleop_core.catch_up import CatchUp
from teleop_core.config import Side, TeleopConfig
from teleop_core.controller import O_TAU, S_D, S_QD
from teleop_core.stepper import SideStepper
from teleop_runtime.errors import ArmDivergedError
from teleop_runtime.guarded_stepper import GuardedStepper
from teleop_runtime.side_mode import Mode, ModeSupervisor, Watchdog


def _guarded(config: TeleopConfig, limit_ns: int) -> tuple[GuardedStepper, list[tuple[Mode, int]]]:
    st = SideStepper(config, Side.SLAVE, builtin_operator=False)
    changes: list[tuple[Mode, int]] = []
    g = GuardedStepper(st, ModeSupervisor(config.safety, config.controller.torque_limit),
                       Watchdog(limit_ns), lambda m, t: changes.append((m, t)))
    return g, changes


def _run(g: GuardedStepper, steps: int, config: TeleopConfig) -> np.ndarray:
    taus: list[np.ndarray] = []
    CatchUp(config.publish_every).run(
        g, g.k + steps, lambda: taus.append(g.stepper.out[O_TAU:O_TAU + 2].copy()), g.next_event)
    return np.array(taus)


def test_silent_link_holds_at_the_deadline_and_damps_to_rest(config: TeleopConfig) -> None:
    limit_ns = 120_000_000
    g, changes = _guarded(config, limit_ns)
    st = g.stepper
    st.state[S_QD:S_QD + 2] = (3.0, -2.0)  # moving when the link goes silent
    taus = _run(g, round(3.0 / config.dt), config)
    assert changes[0][0] is Mode.HOLD
    # The hold begins at the first step past the deadline, not a chunk later.
    assert 0 < changes[0][1] - limit_ns <= st.h_ns
    d_hat = st.state[S_D]
    assert np.all(np.isfinite(taus))
    assert np.max(np.abs(taus)) <= config.controller.torque_limit
    # From the last sample tracking on, ramped: no torque step into the hold.
    held = taus[changes[0][1] // st.h_ns // config.publish_every - 1:]
    assert np.max(np.abs(np.diff(held, axis=0))) < 5.0
    assert np.all(np.abs(st.qd) < 0.05)  # at rest after the hold
    _run(g, 100, config)
    assert st.state[S_D] == d_hat  # the adaptive laws do not run while holding


def test_fresh_samples_resume_tracking_with_a_ramp(config: TeleopConfig) -> None:
    g, changes = _guarded(config, 120_000_000)
    _run(g, round(0.5 / config.dt), config)
    assert g.supervisor.mode is Mode.HOLD
    g.link.feed(g.stepper.t_ns)
    g.stepper.receive(g.stepper.t_ns, config.slave.q0, (0.0, 0.0))
    _run(g, round(0.5 / config.dt), config)
    assert [m for m, _ in changes] == [Mode.HOLD, Mode.TRACK, Mode.HOLD]


def test_a_diverging_arm_ends_with_arm_diverged(config: TeleopConfig) -> None:
    g, _ = _guarded(config, 0)
    g.supervisor.set_link(0, ok=False)
    g.stepper.state[S_QD] = 1e200  # beyond what RK4 can integrate
    with pytest.raises(ArmDivergedError, match='diverged'):
        _run(g, 10, config)
