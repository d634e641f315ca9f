"""A driver-mode side with ``driver_command: impedance`` over DDS.

The test plays the driver and the channel: impedance commands while the side tracks, effort
commands (the hold law) once the link is lost.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from teleop_core.config import TeleopConfig, load_config
from teleop_core.impedance import COMMAND_FIELDS
from teleop_runtime.cdr import JointStateCodec
from tests.ros_harness import CONFIG, Probe, Proc, Received, node_argv, probe, processes

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _arrays(rec: Received, since: int = 0) -> np.ndarray:
    return np.array([deserialize_message(d, Float64MultiArray).data
                     for d in list(rec.data)[since:]])


class _Feeder:
    """Publishes the arm's joint states and, while ``remote`` is set, the channel's samples."""

    def __init__(self, pr: Probe, config: TeleopConfig):
        self.pr, self.config = pr, config
        self.remote = threading.Event()
        self.remote.set()
        self.stop = threading.Event()
        self.q_remote = (0.9, 0.3)
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        cfg = self.config
        js = self.pr.publisher('/slave/joint_states', JointState)
        rs = self.pr.publisher('/slave/remote_state', JointState)
        own = JointStateCodec(['slave_joint1', 'slave_joint2'])
        other = JointStateCodec(['master_joint1', 'master_joint2'])
        q = cfg.slave.q0
        delay = round(cfg.forward_delay * 1e9)
        while not self.stop.is_set():
            now = time.time_ns()
            js.publish(own.encode(now, q[0], q[1], 0.0, 0.0, 0.0, 0.0))
            if self.remote.is_set():
                rs.publish(other.encode(now - delay, *self.q_remote, 0.1, -0.1, 0.0, 0.0))
            time.sleep(0.005)


def test_impedance_side_sends_the_law_while_tracking_and_effort_in_hold(
        tmp_path: Path, kernels: None) -> None:
    domain = 162
    config = load_config(CONFIG)
    stats = tmp_path / 'slave.json'
    slave = Proc('slave', node_argv(
        'teleop_slave.slave', 'slave:arm:=driver', 'slave:driver_command:=impedance',
        'start_time_ns:=0', 'safety.remote_timeout:=0.2', 'safety.state_timeout:=0.2',
        f'stats_file:={stats}'), tmp_path / 'slave.log')
    with probe(domain) as pr, processes([slave], domain):
        imp = pr.subscribe('/slave/impedance_controller/commands', Float64MultiArray)
        eff = pr.subscribe('/slave/effort_controller/commands', Float64MultiArray)
        pr.wait_for_publishers(['/slave/impedance_controller/commands',
                                '/slave/effort_controller/commands'], 30.0, [slave])
        feeder = _Feeder(pr, config)
        feeder.thread.start()
        try:
            pr.wait_for(lambda: len(imp.data) > 20, 30.0, 'impedance commands')
            n_eff = len(eff.data)
            n_imp = len(imp.data)
            pr.wait_for(lambda: len(imp.data) > n_imp + 100, 30.0, 'more impedance commands')
            tracking_eff = len(eff.data) - n_eff
            feeder.remote.clear()  # the link goes silent: the side holds
            pr.wait_for(lambda: len(eff.data) > n_eff + tracking_eff + 50, 30.0,
                        'effort commands of the hold')
            n_imp_hold = len(imp.data)
            time.sleep(0.5)
            imp_in_hold = len(imp.data) - n_imp_hold
        finally:
            feeder.stop.set()
            feeder.thread.join(5.0)
        assert slave.stop() == 0, slave.output()
    assert tracking_eff == 0  # while tracking, only the law is sent
    assert imp_in_hold == 0   # while holding, only effort
    cmds = _arrays(imp, n_imp)
    c = {name: cmds[:, i] for i, name in enumerate(COMMAND_FIELDS)}
    np.testing.assert_array_equal(c['q_ref1'], feeder.q_remote[0])
    np.testing.assert_array_equal(c['q_ref2'], feeder.q_remote[1])
    np.testing.assert_array_equal(c['qd_ref1'], 0.1)
    np.testing.assert_array_equal(c['lambda'], config.controller.sliding_lambda)
    assert np.all(c['gain'] >= config.controller.k)
    assert np.all(np.isfinite(cmds))
    assert np.all(c['d_hat'] >= 0.0)
    assert np.all((c['eps'] > 0.0) & (c['eps'] <= 1.0))
    msg = deserialize_message(imp.data[-1], Float64MultiArray)
    assert msg.layout.dim[0].label == ','.join(COMMAND_FIELDS)
    hold = _arrays(eff)
    assert np.all(np.isfinite(hold))
    assert np.max(np.abs(hold)) <= config.controller.torque_limit
    st = json.loads(stats.read_text())
    assert st['driver_command'] == 'impedance'
    assert st['impedance_commands'] == len(imp.data)
    assert st['safety']['mode'] == 'hold'


def test_a_side_behind_its_driver_uses_the_newest_measurement_not_a_backlog(
        tmp_path: Path, kernels: None) -> None:
    """A burst far faster than a controller pass: most measurements are skipped, none is stale.

    With a deep reader history the side would work through the whole burst, falling ever
    further behind the arm (what held the sides for the rest of a run on a loaded host).
    """
    domain, burst = 164, 3000
    stats = tmp_path / 'slave.json'
    slave = Proc('slave', node_argv('teleop_slave.slave', 'slave:arm:=driver',
                                    'start_time_ns:=0', f'stats_file:={stats}'),
                 tmp_path / 'slave.log')
    codec = JointStateCodec(['slave_joint1', 'slave_joint2'])
    q = load_config(CONFIG).slave.q0
    with probe(domain) as pr, processes([slave], domain):
        cmd = pr.subscribe('/slave/effort_controller/commands', Float64MultiArray)
        js = pr.publisher('/slave/joint_states', JointState)
        pr.wait_for_publishers(['/slave/effort_controller/commands'], 30.0, [slave])
        pr.wait_for_subscribers([js], 20.0, 'the side subscribing', settle=0.5)
        for _ in range(burst):
            js.publish(codec.encode(time.time_ns(), q[0], q[1], 0.0, 0.0, 0.0, 0.0))
        time.sleep(2.0)
        assert slave.stop() == 0, slave.output()
    st = json.loads(stats.read_text())
    used = st['ticks']['count']
    assert 1 <= used < burst // 2, st['ticks']
    assert st['refused']['by_input'].get('joint_states', 0) == 0, st['refused']
    assert len(cmd.data) >= used  # one command per measurement used (and the zero efforts)
