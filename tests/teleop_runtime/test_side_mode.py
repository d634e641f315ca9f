"""Mode supervisor: every torque finite and bounded, ramps without steps, fault latched."""

from __future__ import annotations

import math

import numpy as np
import pytest

from teleop_core.config import TeleopConfig
from teleop_runtime.side_mode import Mode, ModeSupervisor, Watchdog, damping_hold

MS = 1_000_000


@pytest.fixture
def sup(config: TeleopConfig) -> ModeSupervisor:
    return ModeSupervisor(config.safety, config.controller.torque_limit)


def test_tracking_from_the_start_passes_the_controller_torque(sup: ModeSupervisor) -> None:
    assert sup.torque(0, (0.3, 0.0), (12.0, -7.0)) == (12.0, -7.0)
    assert sup.torque(0, (0.3, 0.0), (1e9, -1e9)) == (200.0, -200.0)  # clipped to the limit


def test_hold_ramps_from_the_applied_torque_to_damping_without_a_step(
        sup: ModeSupervisor, config: TeleopConfig) -> None:
    ramp_ns = round(config.safety.ramp_time * 1e9)
    sup.torque(0, (0.0, 0.0), (195.0, -195.0))
    assert sup.set_link(MS, ok=False)
    assert sup.mode is Mode.HOLD
    assert not sup.runs_controller
    taus = np.array([sup.torque(MS + i * MS, (1.0, -2.0), None)
                     for i in range(ramp_ns // MS + 10)])
    assert np.all(np.abs(taus) <= 200.0)
    assert np.max(np.abs(np.diff(taus, axis=0))) < 2.0  # ~195 N m over 200 steps: no step
    d = config.safety.hold_damping
    np.testing.assert_allclose(taus[-1], (-d * 1.0, d * 2.0))


def test_resume_ramps_back_to_the_controller(sup: ModeSupervisor,
                                             config: TeleopConfig) -> None:
    ramp_ns = round(config.safety.ramp_time * 1e9)
    sup.set_link(0, ok=False)
    sup.torque(0, (0.0, 0.0), None)
    assert sup.set_link(10 * MS, ok=True)
    assert not sup.set_link(11 * MS, ok=True)  # no change
    assert sup.ramping(10 * MS + ramp_ns // 2)
    half = sup.torque(10 * MS + ramp_ns // 2, (0.0, 0.0), (100.0, 0.0))
    assert half == pytest.approx((50.0, 0.0))
    assert sup.torque(10 * MS + ramp_ns, (0.0, 0.0), (100.0, 0.0)) == (100.0, 0.0)
    assert not sup.ramping(10 * MS + ramp_ns)


@pytest.mark.parametrize('bad', [(math.nan, 0.0), (0.0, math.inf)])
def test_a_non_finite_controller_torque_is_never_applied_and_latches_fault(
        sup: ModeSupervisor, bad: tuple[float, float]) -> None:
    tau = sup.torque(0, (0.5, 0.5), bad)
    assert all(math.isfinite(v) and abs(v) <= 200.0 for v in tau)
    assert sup.mode is Mode.FAULT
    assert not sup.set_link(MS, ok=True)  # latched
    assert sup.mode is Mode.FAULT


def test_damping_hold_is_bounded_and_zero_for_non_finite_velocity() -> None:
    law = damping_hold(5.0, 200.0)
    assert law((1.0, -1.0)) == (-5.0, 5.0)
    assert law((1e6, math.nan)) == (-200.0, 0.0)


def test_watchdog_is_fresh_up_to_its_limit_inclusive() -> None:
    w = Watchdog(120 * MS)
    assert w.fresh(120 * MS)
    assert not w.fresh(120 * MS + 1)
    assert w.deadline_ns == 120 * MS + 1
    w.feed(500 * MS)
    w.feed(400 * MS)  # an older one does not move it back
    assert w.newest_ns == 500 * MS
    assert w.fresh(620 * MS)
    assert w.max_age_ns == 120 * MS + 1
