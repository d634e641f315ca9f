"""Plausibility of incoming samples: every reason, both sides of every boundary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from teleop_core.config import Side, TeleopConfig
from teleop_core.plausibility import (
    Reason,
    SampleGate,
    check_force,
    check_stamp,
    check_state,
    local_state_gate,
    operator_force_gate,
    remote_max_age_ns,
    remote_state_gate,
)

EPS = 1e-9
MS = 1_000_000


def test_a_plausible_state_is_accepted(config: TeleopConfig) -> None:
    assert check_state(config.safety, [0.3, -0.2], [1.0, -1.0]) is None


@pytest.mark.parametrize(('q', 'qd'), [([0.1], [0.0, 0.0]), ([0.1, 0.2, 0.3], [0.0, 0.0]),
                                   ([0.1, 0.2], [[0.0, 0.0]]), ('ab', [0.0, 0.0]),
                                   ([0.1, 0.2], None), ([0.1, math.nan], [0.0])])
def test_wrong_shape_is_refused_first(config: TeleopConfig, q: object, qd: object) -> None:
    assert check_state(config.safety, q, qd) is Reason.SHAPE


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_entries_are_refused(config: TeleopConfig, bad: float) -> None:
    assert check_state(config.safety, [bad, 0.0], [0.0, 0.0]) is Reason.NON_FINITE
    assert check_state(config.safety, [0.0, 0.0], [0.0, bad]) is Reason.NON_FINITE
    assert check_force(config.safety, [bad, 0.0]) is Reason.NON_FINITE


@pytest.mark.parametrize('joint', [0, 1])
def test_position_window_both_sides_of_both_bounds(config: TeleopConfig, joint: int) -> None:
    s = config.safety
    for bound, outward in ((s.position_min[joint], -1.0), (s.position_max[joint], 1.0)):
        q = [0.0, 0.0]
        q[joint] = bound
        assert check_state(s, q, [0.0, 0.0]) is None
        q[joint] = bound + outward * EPS * max(1.0, abs(bound))
        assert check_state(s, q, [0.0, 0.0]) is Reason.POSITION


def test_an_absurd_finite_position_is_refused(config: TeleopConfig) -> None:
    assert check_state(config.safety, [1e6, 0.0], [0.0, 0.0]) is Reason.POSITION


@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_velocity_limit_both_sides(config: TeleopConfig, sign: float) -> None:
    lim = config.safety.velocity_limit
    assert check_state(config.safety, [0.0, 0.0], [0.0, sign * lim]) is None
    assert check_state(config.safety, [0.0, 0.0],
                       [sign * lim * (1 + EPS), 0.0]) is Reason.VELOCITY


def test_force_limit_is_on_the_magnitude(config: TeleopConfig) -> None:
    lim = config.safety.force_limit
    c = lim / math.sqrt(2.0)
    assert check_force(config.safety, [c, -c]) is None              # |f| = limit
    assert check_force(config.safety, [c * (1 + EPS), c]) is Reason.FORCE
    assert check_force(config.safety, [0.0, 0.0, lim]) is None      # a wrench's 3 components
    assert check_force(config.safety, [1e6, 0.0]) is Reason.FORCE
    assert check_force(config.safety, [1.0]) is Reason.SHAPE


def test_stamp_future_tolerance_both_sides() -> None:
    now = 10_000 * MS
    tol = 50 * MS
    assert check_stamp(now + 50 * MS, now, future_ns=tol) is None
    assert check_stamp(now + 50 * MS + 1, now, future_ns=tol) is Reason.FUTURE
    assert check_stamp(now + 10_000 * MS, now, future_ns=tol) is Reason.FUTURE


def test_stamp_age_limit_both_sides() -> None:
    now = 10_000 * MS
    assert check_stamp(now - 120 * MS, now, future_ns=0, max_age_ns=120 * MS) is None
    assert check_stamp(now - 120 * MS - 1, now, future_ns=0,
                       max_age_ns=120 * MS) is Reason.STALE
    assert check_stamp(now - 10_000 * MS, now, future_ns=0) is None  # no limit


def test_stamp_must_be_strictly_later_than_the_last() -> None:
    now = 10_000 * MS
    assert check_stamp(now, now, future_ns=0, last_ns=now - 1) is None
    assert check_stamp(now, now, future_ns=0, last_ns=now) is Reason.NOT_MONOTONIC
    assert check_stamp(now - 5, now, future_ns=0, last_ns=now) is Reason.NOT_MONOTONIC


def test_remote_gate_age_is_the_delay_plus_the_timeout(config: TeleopConfig) -> None:
    """A 2.1 s old sample after an outage is stale; one just within delay + timeout is not."""
    gate = remote_state_gate(config, Side.SLAVE)
    limit_ns = round((config.line_delay_to(Side.SLAVE) + config.safety.remote_timeout) * 1e9)
    assert gate.max_age_ns == limit_ns
    now = 100_000 * MS
    assert gate.check_state(now - limit_ns - 1, now, [0.0, 0.0], [0.0, 0.0]) is Reason.STALE
    assert gate.check_state(now - 2100 * MS, now, [0.0, 0.0], [0.0, 0.0]) is Reason.STALE
    assert gate.last_ns is None  # refused samples do not advance the stream
    assert gate.check_state(now - limit_ns, now, [0.0, 0.0], [0.0, 0.0]) is None
    assert gate.last_ns == now - limit_ns


def test_a_delay_change_moves_the_age_limit(config: TeleopConfig) -> None:
    """After a channel's delay change the stream is stale at the new delay plus the timeout."""
    gate = remote_state_gate(config, Side.SLAVE)
    gate.max_age_ns = remote_max_age_ns(config, 500 * MS)
    limit_ns = round((0.5 + config.safety.remote_timeout) * 1e9)
    now = 100_000 * MS
    assert gate.check_state(now - limit_ns - 1, now, [0.0, 0.0], [0.0, 0.0]) is Reason.STALE
    assert gate.check_state(now - limit_ns, now, [0.0, 0.0], [0.0, 0.0]) is None
    with pytest.raises(ValueError, match='max_age'):
        gate.max_age_ns = -1


def test_a_refused_future_sample_does_not_block_the_stream(config: TeleopConfig) -> None:
    """One sample stamped 10 s ahead is refused and does not move the stream's last stamp."""
    gate = remote_state_gate(config, Side.MASTER)
    delay_ns = round(config.backward_delay * 1e9)
    q, qd = [0.1, 0.2], [0.0, 0.0]
    now = 50_000 * MS
    assert gate.check_state(now - delay_ns, now, q, qd) is None
    assert gate.check_state(now + 10_000 * MS, now, q, qd) is Reason.FUTURE
    now += MS
    assert gate.check_state(now - delay_ns, now, q, qd) is None
    assert gate.check_state(now - delay_ns, now, q, qd) is Reason.NOT_MONOTONIC  # a duplicate
    assert gate.check_state(now - delay_ns - MS, now, q, qd) is Reason.NOT_MONOTONIC  # older
    assert gate.last_ns == now - delay_ns


def test_gate_names_every_reason(config: TeleopConfig) -> None:
    gate = SampleGate(config.safety, max_age_ns=1000 * MS)
    now = 10_000 * MS
    cases = [
        (now - 3, [0.0], [0.0, 0.0], Reason.SHAPE),
        (now - 3, [math.nan, 0.0], [0.0, 0.0], Reason.NON_FINITE),
        (now + 2000 * MS, [0.0, 0.0], [0.0, 0.0], Reason.FUTURE),
        (now - 2000 * MS, [0.0, 0.0], [0.0, 0.0], Reason.STALE),
        (now - 3, [7.0, 0.0], [0.0, 0.0], Reason.POSITION),
        (now - 3, [0.0, 0.0], [0.0, 99.0], Reason.VELOCITY),
        (now - 3, [0.0, 0.0], [0.0, 0.0], None),
        (now - 3, [0.0, 0.0], [0.0, 0.0], Reason.NOT_MONOTONIC),
    ]
    for stamp, q, qd, expected in cases:
        assert gate.check_state(stamp, now, q, qd) is expected
    # FORCE is an operator force's reason, GAIN an impedance command's (teleop_core.impedance).
    assert {c[-1] for c in cases} == (set(Reason) - {Reason.FORCE, Reason.GAIN}) | {None}


def test_force_gate(config: TeleopConfig) -> None:
    gate = operator_force_gate(config)
    now = 10_000 * MS
    assert gate.max_age_ns is None
    assert gate.check_force(now, now, [5.0, 0.0, 0.0]) is None
    assert gate.check_force(now + MS, now, [1e6, 0.0, 0.0]) is Reason.FORCE
    assert gate.check_force(now - 60_000 * MS, now, [5.0, 0.0]) is Reason.NOT_MONOTONIC
    assert gate.check_force(now + 100 * MS, now, [5.0, 0.0]) is Reason.FUTURE
    assert gate.check_force(now + MS, now, [5.0, 0.0]) is None  # no age limit, order kept


def test_local_gate_age_is_the_state_timeout(config: TeleopConfig) -> None:
    gate = local_state_gate(config)
    now = 10_000 * MS
    timeout_ns = round(config.safety.state_timeout * 1e9)
    assert gate.check_state(now - timeout_ns - 1, now, [0.0, 0.0], [0.0, 0.0]) is Reason.STALE
    assert gate.check_state(now - timeout_ns, now, [0.0, 0.0], [0.0, 0.0]) is None


def test_random_samples_never_pass_outside_the_bounds(config: TeleopConfig) -> None:
    """Seeded random samples: whatever is accepted is finite and inside every bound."""
    rng = np.random.default_rng(7)
    s = config.safety
    specials = np.array([math.nan, math.inf, -math.inf, 1e300])
    for _ in range(3000):
        v = rng.normal(0.0, 10.0 ** rng.integers(-1, 4), 4)
        mask = rng.random(4) < 0.05
        v[mask] = rng.choice(specials, int(mask.sum()))
        if check_state(s, v[0:2], v[2:4]) is None:
            assert np.all(np.isfinite(v))
            assert np.all(v[0:2] >= s.position_min)
            assert np.all(v[0:2] <= s.position_max)
            assert np.all(np.abs(v[2:4]) <= s.velocity_limit)


def test_max_age_must_be_a_number() -> None:
    from teleop_core.config import SafetyParams
    safety = SafetyParams((-1.0, -1.0), (1.0, 1.0), 1.0, 1.0, 0.0, 0.1, 0.1, 1.0, 0.1)
    with pytest.raises(ValueError, match='max_age'):
        SampleGate(safety, max_age_ns=math.nan)  # type: ignore[arg-type]
