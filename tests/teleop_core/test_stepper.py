"""The side stepper; the offline closed loop is exactly two steppers and two delay lines."""

from __future__ import annotations

import math

import numpy as np
import pytest

from teleop_core.config import Side, TeleopConfig
from teleop_core.controller import S_QD
from teleop_core.delay import DelayLine
from teleop_core.errors import ArmDivergedError, TeleopError
from teleop_core.sim import simulate
from teleop_core.stepper import ArmStepper, SideStepper


def test_advance_equals_repeated_steps(config: TeleopConfig) -> None:
    a, b = SideStepper(config, Side.SLAVE), SideStepper(config, 'slave')
    a.advance(37)
    for _ in range(37):
        b.step()
    np.testing.assert_array_equal(a.state, b.state)
    assert a.k == b.k == 37
    assert a.t_ns == 37 * round(config.dt * 1e9)


def test_history_before_zero_is_the_remote_initial_state_at_rest(config: TeleopConfig) -> None:
    m = SideStepper(config, Side.MASTER)
    np.testing.assert_array_equal(m.state[6:8], config.slave.q0)
    np.testing.assert_array_equal(m.state[8:12], 0.0)


def test_closed_loop_is_two_steppers_and_two_delay_lines(config: TeleopConfig) -> None:
    """The compiled closed loop runs the same stepper and delay line, nothing else.

    Two SideSteppers driven through Python DelayLines match simulate() sample by sample.
    """
    cfg = config.with_overrides(**{'scenario.duration': 0.6, 'channel.forward_delay': 0.05,
                                   'channel.backward_delay': 0.08})
    ref = simulate(cfg)
    sides = {s: SideStepper(cfg, s) for s in Side}
    lines = {Side.MASTER: DelayLine(round(cfg.line_delay_to(Side.SLAVE) * 1e9), cfg.master.q0),
             Side.SLAVE: DelayLine(round(cfg.line_delay_to(Side.MASTER) * 1e9), cfg.slave.q0)}
    rows = {s: [] for s in Side}
    for k in range(cfg.n_steps):
        t_ns = sides[Side.MASTER].t_ns
        publish = k % cfg.publish_every == 0
        if publish:
            for s, st in sides.items():
                lines[s].push(t_ns, st.q, st.qd)       # line[s] carries s's samples
        for s, st in sides.items():
            for sample in lines[s.remote].pop_due(t_ns):
                st.receive(sample.stamp, sample.q, sample.qd)
        for s, st in sides.items():
            before = st.q
            st.step()
            if publish:
                rows[s].append(np.concatenate([before, st.torque]))
    for s, log in ((Side.MASTER, ref.master), (Side.SLAVE, ref.slave)):
        got = np.array(rows[s])
        np.testing.assert_allclose(got[:, 0:2], log.q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got[:, 2:4], log.tau, rtol=0, atol=1e-9)


def test_a_side_whose_arm_state_stops_being_finite_raises(config: TeleopConfig) -> None:
    """A velocity of 1e300 rad/s overflows within a step: a specific error naming the side."""
    st = SideStepper(config, Side.SLAVE)
    st.advance(10)
    st.state[S_QD] = 1e300
    with pytest.raises(ArmDivergedError, match=r'slave arm diverged at t = 0\.00') as info:
        st.advance(100)
    assert isinstance(info.value, TeleopError)
    assert st.k < 10 + 100  # stopped at the step that diverged


def test_a_finite_arm_state_advances_without_error(config: TeleopConfig) -> None:
    st = SideStepper(config, Side.SLAVE)
    st.state[S_QD] = 100.0  # fast but finite: integrated, not refused
    st.advance(100)
    assert np.all(np.isfinite(st.state[0:4]))


@pytest.mark.parametrize('bad', [math.inf, 1e300])
def test_the_arm_alone_raises_when_its_state_stops_being_finite(config: TeleopConfig,
                                                                bad: float) -> None:
    arm = ArmStepper(config, Side.MASTER)
    arm.x[2] = bad
    with pytest.raises(ArmDivergedError, match='master arm diverged'):
        arm.advance(10)


def test_the_offline_loop_refuses_a_diverging_arm(config: TeleopConfig) -> None:
    """Point masses of 1 g without the operator mass: RK4 at dt is unstable, the run stops."""
    cfg = config.with_overrides(**{'master.arm.link_masses': [1e-3, 1e-3],
                                   'master.impedance.mass': 0.0, 'scenario.duration': 1.0})
    with pytest.raises(ArmDivergedError, match='master arm diverged'):
        simulate(cfg)


def _ramp_view(config: TeleopConfig, stepper: SideStepper, delay: float) -> float:
    """Largest error of the remote view against a ramp seen ``delay`` late, after 10 ms."""
    slope, every, line = 2.0, config.publish_every, config.line_delay_to(stepper.side)
    stamps: list[int] = []
    worst = 0.0
    for k in range(400):
        t_ns = stepper.t_ns
        if k % every == 0:
            stamps.append(t_ns)
        while stamps and stamps[0] + round(line * 1e9) <= t_ns:
            s = stamps.pop(0) * 1e-9
            stepper.receive(round(s * 1e9), (slope * s, -slope * s), (slope, -slope))
        stepper.step()
        t_seen = stepper.t - config.dt - delay  # the view of the step just taken
        if t_seen > 0.01:
            q_view = stepper.state[6:8]
            worst = max(worst, float(np.max(np.abs(q_view - (slope * t_seen, -slope * t_seen)))))
    return worst


def test_interpolation_shows_the_remote_ramp_exactly_the_delay_late(config: TeleopConfig) -> None:
    """interpolate: the view at t is the ramp at t - T at every step; zoh lags up to a period."""
    cfg = config.with_overrides(**{'channel.backward_delay': 0.005})
    assert cfg.reconstruction == 'interpolate'
    assert _ramp_view(cfg, SideStepper(cfg, Side.MASTER), 0.005) < 1e-12
    zoh = cfg.with_overrides(**{'timing.reconstruction': 'zoh'})
    err = _ramp_view(zoh, SideStepper(zoh, Side.MASTER), 0.005)
    assert err == pytest.approx(2.0 * (1e-3 - zoh.dt), rel=1e-9)  # the held sample's age


def test_a_delay_change_moves_the_view(config: TeleopConfig) -> None:
    """set_remote_delay(T'): with the line at T' - P the view is the ramp exactly T' late."""
    cfg = config.with_overrides(**{'channel.backward_delay': 0.005})
    moved = SideStepper(cfg.with_overrides(**{'channel.backward_delay': 0.002}), Side.MASTER)
    assert _ramp_view(cfg, moved, 0.005) > 1e-3  # still reading 2 ms late: the samples are late
    moved = SideStepper(cfg.with_overrides(**{'channel.backward_delay': 0.002}), Side.MASTER)
    moved.set_remote_delay(0.005)
    assert _ramp_view(cfg, moved, 0.005) < 1e-12
    with pytest.raises(ValueError, match='remote delay'):
        moved.set_remote_delay(0.0005)  # below the interpolation's period
