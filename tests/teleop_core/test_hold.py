"""The link-loss hold law: damping clipped at the limit, zero for an unknown velocity, rest."""

from __future__ import annotations

import math

import numpy as np

from teleop_core.config import Side, TeleopConfig
from teleop_core.hold import hold_torque
from teleop_core.stepper import ArmStepper


def test_hold_law_is_damping_clipped_at_the_limit(config: TeleopConfig) -> None:
    b, lim = config.safety.hold_damping, config.controller.torque_limit
    np.testing.assert_allclose(hold_torque([1.0, -2.0], b, lim), [-b, 2 * b])
    edge = lim / b
    np.testing.assert_allclose(hold_torque([edge, -edge], b, lim), [-lim, lim])
    np.testing.assert_allclose(hold_torque([10 * edge, -10 * edge], b, lim), [-lim, lim])
    np.testing.assert_array_equal(hold_torque([math.nan, math.inf], b, lim), [0.0, 0.0])


def test_the_hold_law_brings_the_arm_to_rest(config: TeleopConfig) -> None:
    """The slave arm, thrown at 3 rad/s, under the hold law alone: at rest within 5 s."""
    cfg = config.with_overrides(**{'slave.initial.velocity': [3.0, -3.0]})
    arm = ArmStepper(cfg, Side.SLAVE)
    n = round(1e-3 / cfg.dt)
    for _ in range(5000):
        arm.command(hold_torque(arm.x[2:4], cfg.safety.hold_damping, cfg.controller.torque_limit))
        arm.advance(n)
    assert np.all(np.abs(arm.x[2:4]) < 1e-3)
