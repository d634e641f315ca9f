"""The slave entry point alone: rates, message layout, parameter checks, clean shutdown."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from teleop_core.topics import CONTROLLER_STATE_FIELDS
from teleop_runtime.cdr import JointStateCodec
from tests.ros_harness import Proc, node_argv, probe, processes

pytestmark = pytest.mark.ros


def test_slave_publishes_state_and_controller_state_then_stops_cleanly(
        tmp_path: Path, kernels: None) -> None:
    """joint_states at the publish rate on a 1 ms grid; controller_state with its layout."""
    domain = 51
    stats = tmp_path / 'slave.json'
    slave = Proc('slave', node_argv('teleop_slave.slave', 'start_time_ns:=0',
                                    f'stats_file:={stats}'), tmp_path / 'slave.log')
    with probe(domain) as pr, processes([slave], domain):
        js = pr.subscribe('/slave/joint_states', JointState)
        cs = pr.subscribe('/slave/controller_state', Float64MultiArray)
        pr.wait_for_publishers(['/slave/joint_states', '/slave/controller_state'], 20.0,
                               [slave])
        pr.wait_for(lambda: len(js.times) > 1500 and len(cs.times) > 20, 15.0, 'samples')
        code = slave.stop(signal.SIGTERM)
    assert code == 0, slave.output()
    msgs = [deserialize_message(d, JointState) for d in js.data[:1000]]
    assert list(msgs[0].name) == ['slave_joint1', 'slave_joint2']
    assert all(len(m.position) == len(m.velocity) == len(m.effort) == 2 for m in msgs)
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs])
    assert set(np.diff(stamps)) == {1_000_000}  # every sample, on the 1 kHz grid, in order
    c = deserialize_message(cs.data[-1], Float64MultiArray)
    assert c.layout.dim[0].label.split(',') == list(CONTROLLER_STATE_FIELDS)
    assert len(c.data) == len(CONTROLLER_STATE_FIELDS)
    report = json.loads(stats.read_text())
    assert report['step_rate_hz'] > 3900
    assert report['published']['rate_hz'] > 990


@pytest.mark.parametrize(('param', 'name'), [('controller.torque_limit:=-5.0',
                                              'controller.torque_limit'),
                                             ('slave:arm:=hydraulic', 'arm'),
                                             ('slave:loop_rate:=0.5', 'loop_rate')])
def test_invalid_parameter_is_refused_naming_it(tmp_path: Path, param: str, name: str) -> None:
    """A bad value stops the node at start with exit code 2 and a message naming the key."""
    domain = 52
    slave = Proc('slave', node_argv('teleop_slave.slave', param), tmp_path / 'slave.log')
    with processes([slave], domain):
        code = slave.wait(30.0)
    out = slave.output()
    assert code == 2, out
    assert f"'{name}'" in out


def test_malformed_remote_samples_are_refused_and_the_slave_keeps_running(
        tmp_path: Path, kernels: None) -> None:
    """Truncated bytes and a non-finite sample are refused with an error; nothing stops."""
    domain = 54
    stats = tmp_path / 'slave.json'
    slave = Proc('slave', node_argv('teleop_slave.slave', 'start_time_ns:=0',
                                    f'stats_file:={stats}'), tmp_path / 'slave.log')
    codec = JointStateCodec(['master_joint1', 'master_joint2'])
    with probe(domain) as pr, processes([slave], domain):
        js = pr.subscribe('/slave/joint_states', JointState)
        remote = pr.publisher('/slave/remote_state', JointState)
        pr.wait_for_publishers(['/slave/joint_states'], 20.0, [slave])
        pr.wait_for_subscribers([remote], 10.0, 'the slave subscribing', settle=1.0)
        good = 20
        for _ in range(good):
            remote.publish(codec.encode(time.time_ns(), 0.1, 0.2, 0.0, 0.0, 0.0, 0.0))
            time.sleep(0.002)
        remote.publish(b'\x00\x01\x00\x00\x00\x00')  # truncated CDR
        remote.publish(codec.encode(time.time_ns(), float('nan'), 0.2, 0.0, 0.0, 0.0, 0.0))
        n = len(js.times)
        pr.wait_for(lambda: len(js.times) > n + 500, 10.0, 'joint_states after the bad samples')
        code = slave.stop(signal.SIGINT)
    assert code == 0, slave.output()
    out = slave.output()
    assert 'remote_state sample refused' in out, out
    link = json.loads(stats.read_text())['remote']
    assert link['refused'] == 2, link
    assert link['received'] == good, link
