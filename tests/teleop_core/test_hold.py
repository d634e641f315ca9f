"""The link-loss hold: the damping law, ramps without steps, limits, and rest."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from teleop_core.config import Side, TeleopConfig
from teleop_core.hold import HoldMode, hold_torque
from teleop_core.stepper import ArmStepper

DT = 1e-3


@pytest.fixture
def mode(config: TeleopConfig) -> HoldMode:
    return HoldMode(config.safety, config.controller.torque_limit)


def test_hold_law_is_damping_clipped_at_the_limit(config: TeleopConfig) -> None:
    b, lim = config.safety.hold_damping, config.controller.torque_limit
    np.testing.assert_allclose(hold_torque([1.0, -2.0], b, lim), [-b, 2 * b])
    edge = lim / b
    np.testing.assert_allclose(hold_torque([edge, -edge], b, lim), [-lim, lim])
    np.testing.assert_allclose(hold_torque([10 * edge, -10 * edge], b, lim), [-lim, lim])
    np.testing.assert_array_equal(hold_torque([math.nan, math.inf], b, lim), [0.0, 0.0])


def test_tracking_passes_the_controller_through(mode: HoldMode) -> None:
    for tau in ([10.0, -5.0], [150.0, 3.0], [-199.0, 0.0]):
        np.testing.assert_array_equal(mode.command(tau, [0.0, 0.0], DT, hold=False), tau)


def test_entering_the_hold_ramps_from_the_last_command(mode: HoldMode) -> None:
    """From 150 N m the command moves at most rate * dt per period and ends on the hold law."""
    mode.command([150.0, -150.0], [0.0, 0.0], DT, hold=False)
    qd = np.array([1.0, 0.5])
    prev = np.array([150.0, -150.0])
    n = math.ceil(mode.ramp_time / DT)
    for _ in range(n):
        tau = mode.command([150.0, -150.0], qd, DT, hold=True)
        assert np.all(np.abs(tau - prev) <= mode.rate * DT * (1 + 1e-12))
        prev = tau
    np.testing.assert_allclose(tau, -mode.damping * qd)
    assert mode.holding


def test_the_ramp_is_no_faster_and_no_slower_than_allowed(mode: HoldMode) -> None:
    """Both sides of the rate: one period moves exactly rate * dt toward a far target."""
    mode.command([200.0, 0.0], [0.0, 0.0], DT, hold=False)
    tau = mode.command([200.0, 0.0], [0.0, 0.0], DT, hold=True)  # hold law: 0
    assert 200.0 - tau[0] == pytest.approx(mode.rate * DT, rel=1e-12)
    assert tau[0] > 0.0  # not there yet: no step


def test_leaving_the_hold_ramps_back_to_the_controller(mode: HoldMode) -> None:
    for _ in range(500):
        mode.command(None, [0.0, 0.0], DT, hold=True)
    np.testing.assert_allclose(mode.tau, 0.0)
    prev = mode.tau.copy()
    n = math.ceil(mode.ramp_time / DT)
    for k in range(n + 1):
        tau = mode.command([120.0, -80.0], [0.0, 0.0], DT, hold=False)
        assert np.all(np.abs(tau - prev) <= mode.rate * DT * (1 + 1e-12)), k
        prev = tau
    np.testing.assert_array_equal(tau, [120.0, -80.0])
    assert not mode.ramping
    # Caught up: the controller's torque passes through, however fast it moves.
    np.testing.assert_array_equal(mode.command([-150.0, 0.0], [0.0, 0.0], DT, hold=False),
                                  [-150.0, 0.0])


def test_driver_without_fresh_state_commands_zero_then_ramps_back(mode: HoldMode) -> None:
    mode.command([100.0, 100.0], [0.0, 0.0], DT, hold=False)
    np.testing.assert_array_equal(mode.command([100.0, 100.0], None, DT, hold=False), 0.0)
    tau = mode.command([100.0, 100.0], [0.0, 0.0], DT, hold=False)
    assert np.all(tau <= mode.rate * DT * (1 + 1e-12))


def test_no_ramp_time_switches_at_once(config: TeleopConfig) -> None:
    safety = replace(config.safety, ramp_time=0.0)
    mode = HoldMode(safety, config.controller.torque_limit)
    mode.command([150.0, 0.0], [0.0, 0.0], DT, hold=False)
    np.testing.assert_allclose(mode.command([150.0, 0.0], [1.0, 0.0], DT, hold=True),
                               [-safety.hold_damping, 0.0])


def test_random_modes_give_finite_bounded_commands_without_steps(mode: HoldMode) -> None:
    """Seeded random hold flags, velocities and controller torques (some absurd or NaN)."""
    rng = np.random.default_rng(11)
    lim = mode.limit
    for _ in range(5000):
        limited = mode.holding or mode.ramping
        prev = mode.tau.copy()
        hold = bool(rng.random() < 0.3)
        qd = None if rng.random() < 0.02 else rng.normal(0, 50, 2)
        ctrl = rng.normal(0, 300, 2)
        if rng.random() < 0.05:
            ctrl[0] = rng.choice([math.nan, math.inf, 1e300])
        tau = mode.command(ctrl, qd, DT, hold=hold)
        assert np.all(np.isfinite(tau))
        assert np.all(np.abs(tau) <= lim)
        if (limited or hold) and qd is not None:
            assert np.all(np.abs(tau - prev) <= mode.rate * DT * (1 + 1e-12))


def test_the_hold_law_brings_the_arm_to_rest(config: TeleopConfig) -> None:
    """The slave arm, thrown at 3 rad/s, under the hold law alone: at rest within 5 s."""
    cfg = config.with_overrides(**{'slave.initial.velocity': [3.0, -3.0]})
    arm = ArmStepper(cfg, Side.SLAVE)
    mode = HoldMode(cfg.safety, cfg.controller.torque_limit)
    n = round(1e-3 / cfg.dt)
    for _ in range(5000):
        arm.command(mode.command(None, arm.x[2:4], 1e-3, hold=True))
        arm.advance(n)
    assert np.all(np.abs(arm.x[2:4]) < 1e-3)


def test_bad_arguments_are_refused(config: TeleopConfig, mode: HoldMode) -> None:
    with pytest.raises(ValueError, match='torque_limit'):
        HoldMode(config.safety, 0.0)
    with pytest.raises(ValueError, match='dt'):
        mode.command([0.0, 0.0], [0.0, 0.0], math.nan, hold=False)
