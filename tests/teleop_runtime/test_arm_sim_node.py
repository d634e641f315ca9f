"""The arm_sim node over DDS: it runs an impedance command's law on its own state, fail-safe."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from teleop_core.config import load_config
from teleop_core.impedance import COMMAND_FIELDS
from teleop_runtime.cdr import decode_joint_state
from tests.ros_harness import CONFIG, Proc, Received, node_argv, probe, processes

pytestmark = [pytest.mark.ros, pytest.mark.slow]

LIMIT = load_config(CONFIG).controller.torque_limit


def _command(values: list[float]) -> Float64MultiArray:
    return Float64MultiArray(data=[float(v) for v in values])


def _states(rec: Received, since: int = 0) -> np.ndarray:
    """[q1, q2, qd1, qd2, tau1, tau2] of every joint state received from index ``since``."""
    return np.array([[*d[1], *d[2], *d[3]] for d in map(decode_joint_state, rec.data[since:])])


def _law(cmd: list[float], x: np.ndarray) -> np.ndarray:
    """The impedance law written out independently of teleop_core (d_hat = 0 here)."""
    c = dict(zip(COMMAND_FIELDS, cmd, strict=True))
    r = np.array([c['qd_ref1'] - x[2] + c['lambda'] * (c['q_ref1'] - x[0]),
                  c['qd_ref2'] - x[3] + c['lambda'] * (c['q_ref2'] - x[1])])
    return np.clip(c['gain'] * r, -LIMIT, LIMIT)


def test_arm_sim_runs_the_impedance_law_refuses_bad_commands_and_times_out(
        tmp_path: Path, kernels: None) -> None:
    """The effort it reports is the law at its own state; bad commands are refused.

    A silent controller leaves the arm at zero effort after command_timeout.
    """
    domain = 160
    stats = tmp_path / 'arm.json'
    arm = Proc('slave_arm', node_argv('teleop_slave.arm_sim', 'start_time_ns:=0',
                                      'slave_arm:command_timeout:=0.3', f'stats_file:={stats}'),
               tmp_path / 'arm.log')
    q0 = load_config(CONFIG).slave.q0
    good = [q0[0] + 0.2, q0[1] - 0.1, 0.0, 0.0, 5.0, 20.0, 0.0, 0.0]
    bad = [good[:7], [math.nan, *good[1:]], [*good[:5], -1.0, *good[6:]],
           [9.0, *good[1:]], [*good[:2], 60.0, *good[3:]]]
    with probe(domain) as pr, processes([arm], domain):
        js = pr.subscribe('/slave/joint_states', JointState)
        pub = pr.publisher('/slave/impedance_controller/commands', Float64MultiArray)
        pr.wait_for_publishers(['/slave/joint_states'], 30.0, [arm])
        pr.wait_for_subscribers([pub], 20.0, 'arm_sim subscribing')
        for values in bad:
            pub.publish(_command(values))
        n0 = len(js.data)
        for _ in range(60):  # 0.6 s of the same command, well within the timeout
            pub.publish(_command(good))
            time.sleep(0.01)
        n1 = len(js.data)
        # Silent now: after command_timeout (0.3 s) the arm is at zero effort.
        time.sleep(1.0)
        n2 = len(js.data)
        assert arm.stop() == 0, arm.output()
    following = _states(js, n0)[: n1 - n0]
    law = np.array([_law(good, x) for x in following[:, :4]])
    active = np.abs(following[:, 4]) > 1.0
    assert active.sum() > 100  # the law acts (0.2 rad off the reference: about 20 N m)
    # The reported effort is the one applied over the step before the sample: one 0.25 ms
    # step of the arm apart from the law at the sample's state (up to 10 % while the spring
    # pulls the arm fastest). A held torque would stay put while the arm moves.
    np.testing.assert_allclose(following[active, 4:], law[active], rtol=0.15, atol=1.0)
    assert np.ptp(following[active, 4]) > 5.0
    after = _states(js, n2 - 200)
    np.testing.assert_array_equal(after[:, 4:], 0.0)
    st = json.loads(stats.read_text())
    assert st['rejected'] == len(bad)
    assert st['impedance_commands'] >= 50
    assert st['command_timeouts'] >= 1
    assert st['impedance_faults'] == 0


def test_arm_sim_saturates_an_impedance_command_of_any_gain(tmp_path: Path,
                                                            kernels: None) -> None:
    domain = 161
    arm = Proc('master_arm', node_argv('teleop_master.arm_sim', 'start_time_ns:=0',
                                       'master_arm:command_timeout:=0.0'), tmp_path / 'arm.log')
    q0 = load_config(CONFIG).master.q0
    cmd = [q0[0] + 0.5, q0[1] - 0.5, 0.0, 0.0, 5.0, 1e12, 0.0, 0.0]
    with probe(domain) as pr, processes([arm], domain):
        js = pr.subscribe('/master/joint_states', JointState)
        pub = pr.publisher('/master/impedance_controller/commands', Float64MultiArray)
        pr.wait_for_publishers(['/master/joint_states'], 30.0, [arm])
        pr.wait_for_subscribers([pub], 20.0, 'arm_sim subscribing')
        pub.publish(_command(cmd))
        pr.wait_for(lambda: len(js.data) > 0 and _states(js, len(js.data) - 1)[0, 4] != 0.0,
                    20.0, 'the command acting')
        n = len(js.data)
        pr.wait_for(lambda: len(js.data) > n + 300, 20.0, 'joint states under the command')
        assert arm.stop() == 0, arm.output()
    tau = _states(js, n)[:, 4:]
    assert np.all(np.isfinite(tau))
    assert np.max(np.abs(tau)) == LIMIT
    assert np.all(np.abs(tau) <= LIMIT)
