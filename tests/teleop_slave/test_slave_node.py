"""The slave entry point alone: rates, message layout, parameter checks, clean shutdown."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from teleop_core.runlog import CONTROLLER_STATE_FIELDS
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
