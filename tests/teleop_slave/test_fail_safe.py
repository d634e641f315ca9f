"""Fail-safe over DDS, nodes started without the launcher: link loss, resync, hostile inputs."""

from __future__ import annotations

import json
import math
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from teleop_core.config import load_config
from teleop_core.topics import CONTROLLER_STATE_FIELDS
from teleop_runtime.cdr import JointStateCodec
from tests.ros_harness import CONFIG, Proc, Received, node_argv, probe, processes

pytestmark = [pytest.mark.ros, pytest.mark.slow]

_MODE = CONTROLLER_STATE_FIELDS.index('mode')
_T, _TAU = CONTROLLER_STATE_FIELDS.index('t'), CONTROLLER_STATE_FIELDS.index('tau1')
_THETA, _D = CONTROLLER_STATE_FIELDS.index('theta_hat'), CONTROLLER_STATE_FIELDS.index('d_hat')
LIMIT = 200.0


def _rows(rec: Received) -> np.ndarray:
    return np.array([deserialize_message(d, Float64MultiArray).data for d in list(rec.data)])


def _efforts(rec: Received) -> np.ndarray:
    return np.array([deserialize_message(d, JointState).effort for d in list(rec.data)])


def _mode_since(rec: Received, n: int) -> float | None:
    rows = _rows(rec)
    return None if len(rows) <= n else float(rows[-1, _MODE])


def test_channel_loss_holds_both_sides_bounded_and_they_resync(
        tmp_path: Path, kernels: None) -> None:
    """Kill the channel: both sides hold within the timeout; restart it: both track again."""
    domain = 61
    start = time.time_ns() + 3_000_000_000
    # The nodes run at normal scheduling here, where this shared host delays samples by tens of
    # milliseconds now and then: a timeout above that tests the mechanism, not the host.
    timeout = 'safety.remote_timeout:=0.2'
    procs = [Proc(n, node_argv(f'teleop_{n}.{n}', f'start_time_ns:={start}', timeout),
                  tmp_path / f'{n}.log') for n in ('master', 'slave')]
    channel = Proc('channel', node_argv('teleop_channel.channel_node', timeout),
                   tmp_path / 'ch.log')
    with probe(domain) as pr, processes([*procs, channel], domain):
        cs = {s: pr.subscribe(f'/{s}/controller_state', Float64MultiArray) for s in procs_names()}
        js = {s: pr.subscribe(f'/{s}/joint_states', JointState) for s in procs_names()}
        pr.wait_for(lambda: all(len(c.data) > 100 for c in cs.values()), 30.0, 'running')
        # On a loaded host the channel may come up after the scenario start: the sides then
        # hold until its first samples arrive, and track from there.
        pr.wait_for(lambda: all(_mode_since(c, 0) == 0.0 for c in cs.values()), 30.0,
                    'both sides tracking')
        n0 = {s: len(c.data) for s, c in cs.items()}
        t_kill = time.monotonic()
        channel.send(signal.SIGKILL)
        pr.wait_for(lambda: all(_mode_since(c, n0[s]) == 1.0 for s, c in cs.items()), 5.0,
                    'both sides holding')
        time_to_hold = time.monotonic() - t_kill
        # The newest sample was about T = 0.1 s old; the side holds once it is T + 0.2 s old.
        assert time_to_hold < 0.2 + 1.0, time_to_hold
        time.sleep(1.0)
        n1 = {s: len(c.data) for s, c in cs.items()}
        channel2 = Proc('channel2', node_argv('teleop_channel.channel_node', timeout),
                        tmp_path / 'ch2.log')
        channel2.start(channel_env(domain))
        t_restart = time.monotonic()
        try:
            pr.wait_for(lambda: all(_mode_since(c, n1[s]) == 0.0 for s, c in cs.items()), 30.0,
                        'both sides tracking again')
            time_to_resync = time.monotonic() - t_restart
            time.sleep(0.5)
        finally:
            channel2.stop()
        codes = [p.stop() for p in procs]
    assert codes == [0, 0], [p.output() for p in procs]
    for s in procs_names():
        rows = _rows(cs[s])
        held = rows[rows[:, _MODE] == 1.0]
        eff = _efforts(js[s])
        assert np.all(np.isfinite(eff))
        assert np.max(np.abs(eff)) <= LIMIT
        peak = float(np.max(np.abs(held[:, _TAU:_TAU + 2])))
        assert peak <= LIMIT
        print(f'{s}: time to hold {time_to_hold:.3f} s, peak |tau| in hold {peak:.2f} N m, '
              f'time to resync after the restart {time_to_resync:.2f} s')


def procs_names() -> tuple[str, str]:
    """The two sides."""
    return ('master', 'slave')


def channel_env(domain: int) -> dict[str, str]:
    """Environment of a node process of ``domain``."""
    from tests.ros_harness import child_env

    return child_env(domain)


def test_hostile_publisher_never_crashes_a_side_nor_gets_through(
        tmp_path: Path, kernels: None) -> None:
    """NaN, wrong shapes, absurd values, future and past stamps, a huge force, a flood."""
    domain = 62
    stats = tmp_path / 'master.json'
    # A remote timeout of 1 s: on a loaded host a sample may reach the check more than the
    # default 50 ms after it was stamped, and would then be refused as stale, not for its values.
    master = Proc('master', node_argv('teleop_master.master', 'start_time_ns:=0',
                                      f'stats_file:={stats}', 'safety.remote_timeout:=1.0'),
                  tmp_path / 'master.log')
    codec = JointStateCodec(['slave_joint1', 'slave_joint2'])
    with probe(domain) as pr, processes([master], domain):
        js = pr.subscribe('/master/joint_states', JointState)
        cs = pr.subscribe('/master/controller_state', Float64MultiArray)
        diag = pr.subscribe('/diagnostics', DiagnosticArray)
        remote = pr.publisher('/master/remote_state', JointState)
        force = pr.publisher('/master/operator_force', WrenchStamped)
        pr.wait_for_publishers(['/master/joint_states'], 20.0, [master])
        pr.wait_for_subscribers([remote, force], 10.0, 'the master subscribing', settle=1.0)
        now = time.time_ns
        bad = [codec.encode(now(), math.nan, 0.0, 0.0, 0.0, 0.0, 0.0),
               codec.encode(now(), 1e6, 0.0, 0.0, 0.0, 0.0, 0.0),
               codec.encode(now(), 0.1, 0.0, 1e4, 0.0, 0.0, 0.0),
               codec.encode(now() + 10_000_000_000, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0),
               codec.encode(now() - 10_000_000_000, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0),
               b'\x00\x01\x00\x00\x00\x00']
        shape = JointState(position=[0.1], velocity=[0.0, 0.0, 0.0])
        shape.header.stamp.sec, shape.header.stamp.nanosec = divmod(now(), 1_000_000_000)
        for data in bad:
            remote.publish(data)
        remote.publish(shape)
        huge = WrenchStamped()
        huge.wrench.force.x = 1e6
        nan = WrenchStamped()
        nan.wrench.force.y = math.nan
        force.publish(huge)
        force.publish(nan)
        force.publish(b'\x00\x01\x00')
        # All ten refused before the flood, which could otherwise push them out of the
        # writer's keep-last history before they are delivered.
        pr.wait_for(lambda: _refused(diag) >= 10, 20.0, 'the ten samples refused')
        for _ in range(5000):  # a flood of absurd samples
            remote.publish(codec.encode(now(), 1e6, 0.0, 0.0, 0.0, 0.0, 0.0))
        n = len(js.data)
        pr.wait_for(lambda: len(js.data) > n + 2000, 20.0, 'joint_states after the attack')
        code = master.stop(signal.SIGINT)
    assert code == 0, master.output()
    eff = _efforts(js)
    assert np.all(np.isfinite(eff))
    assert np.max(np.abs(eff)) <= LIMIT
    rows = _rows(cs)
    assert np.all(np.isfinite(rows))
    bounds = load_config(CONFIG).controller  # the estimates stay inside their projection
    assert np.all((rows[:, _THETA] >= 0.0) & (rows[:, _THETA] <= bounds.theta_hat_max))
    assert np.all((rows[:, _D] >= 0.0) & (rows[:, _D] <= bounds.d_hat_max))
    refused = json.loads(stats.read_text())['refused']
    by_reason = refused['by_reason']
    for reason in ('non_finite', 'position', 'velocity', 'future', 'stale', 'shape', 'malformed',
                   'force'):
        assert by_reason.get(reason, 0) >= 1, refused
    assert refused['by_input']['operator_force'] == 3, refused
    # What DDS kept of the flood depends on the writer's and reader's history (keep-last 1000)
    # under load: a good share arrives, and all of it is refused, none applied.
    assert refused['by_input']['remote_state'] >= 100, refused
    assert json.loads(stats.read_text())['remote']['received'] == 0  # nothing accepted


def test_a_driver_side_without_measurements_commands_zero_effort_and_holds(
        tmp_path: Path, kernels: None) -> None:
    """Driver mode: zero effort while no driver speaks, hold law while it does, zero again.

    The driver first never speaks, then publishes measurements (moving, so that the hold law's
    damping torque is not zero), then falls silent: within ``safety.state_timeout`` (plus the
    watch timer's half period) the side commands exactly zero effort again.
    """
    domain, timeout = 65, 0.05
    slave = Proc('slave', node_argv('teleop_slave.slave', 'slave:arm:=driver',
                                    'start_time_ns:=0', f'safety.state_timeout:={timeout}'),
                 tmp_path / 'slave.log')
    with probe(domain) as pr, processes([slave], domain):
        cmd = pr.subscribe('/slave/effort_controller/commands', Float64MultiArray)
        diag = pr.subscribe('/diagnostics', DiagnosticArray)
        pr.wait_for(lambda: len(cmd.data) > 40 and len(diag.data) >= 2, 30.0,
                    'zero commands and diagnostics')
        efforts = [_effort(d) for d in cmd.data]
        assert all(e == [0.0, 0.0] for e in efforts)
        gaps = np.diff(np.array(cmd.times[5:40])) * 1e-9
        assert np.median(gaps) <= timeout
        status = deserialize_message(diag.data[-1], DiagnosticArray).status[0]
        values = {kv.key: kv.value for kv in status.values}
        assert status.level == DiagnosticStatus.WARN
        assert values.get('mode') == 'hold', values
        driver = pr.publisher('/slave/joint_states', JointState)
        pr.wait_for_subscribers([driver], 10.0, 'the side subscribing')
        n_silent = len(cmd.data)
        last_ns = _speak_as_a_driver(driver, JointStateCodec(['slave_joint1', 'slave_joint2']))
        pr.wait_for(lambda: len(cmd.data) > n_silent + 10
                    and _effort(cmd.data[-1]) == [0.0, 0.0], 5.0, 'zero effort after the driver')
        code = slave.stop()
    assert code == 0, slave.output()
    spoken = [(t, _effort(d)) for t, d in zip(cmd.times[n_silent:], cmd.data[n_silent:],
                                              strict=True)]
    # While the driver spoke: the hold law's damping on the measured velocity, bounded.
    moving = [e for t, e in spoken if t <= last_ns and e != [0.0, 0.0]]
    assert len(moving) > 10, spoken[:20]
    assert max(abs(x) for e in moving for x in e) <= LIMIT
    first_zero = next(t for t, e in spoken if t > last_ns and e == [0.0, 0.0])
    silent_for = (first_zero - last_ns) * 1e-9
    # The loop sleeps in steps of 1 ms and the timer runs every timeout / 2; a host stall of
    # tens of ms can add to that, hence the margin.
    assert silent_for < timeout * 1.5 + 0.1, silent_for
    print(f'driver silent: zero effort {silent_for * 1e3:.1f} ms after the last measurement '
          f'(state_timeout {timeout * 1e3:.0f} ms)')


def _refused(diag: Received) -> int:
    """The refusals the newest /diagnostics message of a side reports (0 before the first)."""
    if not diag.data:
        return 0
    status = deserialize_message(diag.data[-1], DiagnosticArray).status[0]
    return int({kv.key: kv.value for kv in status.values}.get('refused', 0))


def _effort(data: bytes) -> list[float]:
    return list(deserialize_message(data, Float64MultiArray).data)


def _speak_as_a_driver(driver: object, codec: JointStateCodec) -> int:
    """Publish 1 s of measurements at about 500 Hz, joints moving at 0.5 rad/s; last send time."""
    t0 = time.time_ns()
    sent = t0
    while sent - t0 < 1_000_000_000:
        sent = time.time_ns()
        q = 0.5 * (sent - t0) * 1e-9
        driver.publish(codec.encode(sent, q, q, 0.5, 0.5, 0.0, 0.0))  # type: ignore[attr-defined]
        time.sleep(0.002)
    return time.time_ns()
