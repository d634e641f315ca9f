"""Entry checks: each implausible sample gets its reason, plausible ones none; stamp bounds."""

from __future__ import annotations

import math

import pytest

from teleop_core.config import SafetyParams, TeleopConfig
from teleop_runtime.sample_gate import Refusals, force_reason, stamp_reason, state_reason


@pytest.fixture
def safety(config: TeleopConfig) -> SafetyParams:
    return config.safety


@pytest.mark.parametrize(('q', 'qd', 'reason'), [
    ((0.1,), (0.0, 0.0), 'shape'),
    ((0.1, 0.2, 0.3), (0.0, 0.0), 'shape'),
    ((math.nan, 0.2), (0.0, 0.0), 'non_finite'),
    ((0.1, 0.2), (0.0, math.inf), 'non_finite'),
    ((1e6, 0.2), (0.0, 0.0), 'position'),
    ((0.1, -6.31), (0.0, 0.0), 'position'),
    ((0.1, 0.2), (50.01, 0.0), 'velocity'),
    ((0.1, 0.2), (0.0, -1e3), 'velocity'),
])
def test_implausible_states_are_refused_with_their_reason(
        safety: SafetyParams, q: tuple[float, ...], qd: tuple[float, ...], reason: str) -> None:
    assert state_reason(safety, q, qd) == reason


def test_states_at_the_bounds_are_plausible(safety: SafetyParams) -> None:
    assert state_reason(safety, (6.3, -6.3), (50.0, -50.0)) is None
    assert state_reason(safety, (0.0, 0.0), (0.0, 0.0)) is None


def test_forces_refused_above_the_limit_magnitude_only(safety: SafetyParams) -> None:
    assert force_reason(safety, 120.0, 160.0) is None  # |f| = 200 N, the limit
    assert force_reason(safety, 120.0, 160.1) == 'force'
    assert force_reason(safety, 1e6, 0.0) == 'force'
    assert force_reason(safety, math.nan, 0.0) == 'non_finite'


def test_stamps_are_bounded_on_both_sides_of_the_clock() -> None:
    now, fut, age = 10_000, 50, 120
    assert stamp_reason(now + fut, now, fut, age) is None
    assert stamp_reason(now + fut + 1, now, fut, age) == 'future'
    assert stamp_reason(now - age, now, fut, age) is None
    assert stamp_reason(now - age - 1, now, fut, age) == 'stale'
    assert stamp_reason(0, now, fut, None) is None  # no age limit


def test_refusals_are_counted_per_reason_and_input() -> None:
    r = Refusals()
    for source, reason in [('remote_state', 'stale'), ('remote_state', 'stale'),
                           ('operator_force', 'force')]:
        r.count(source, reason)
    assert r.to_dict() == {'total': 3, 'by_reason': {'force': 1, 'stale': 2},
                           'by_input': {'operator_force': 1, 'remote_state': 2}}
