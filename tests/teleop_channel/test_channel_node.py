"""The channel node alone: delay, order, stamps, and the logged run-time delay update."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.srv import DescribeParameters, SetParameters
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from teleop_channel.channel_node import DELAY_UPDATE_RULE, delivery_pins
from teleop_core.config import load_config
from teleop_runtime.cdr import JointStateCodec, decode_joint_state
from tests.ros_harness import CONFIG, Proc, node_argv, probe, processes

LEAD = load_config(CONFIG).reconstruction_lead
"""The channel delivers this much before the delay: the receiver interpolates one period late."""

pytestmark = pytest.mark.ros


def _set(pr: object, name: str, value: float, timeout: float = 10.0) -> tuple[bool, str]:
    client = pr.node.create_client(SetParameters, '/channel/set_parameters')  # type: ignore[attr-defined]
    assert client.wait_for_service(timeout_sec=10.0)
    req = SetParameters.Request()
    req.parameters = [Parameter(name, Parameter.Type.DOUBLE, value).to_parameter_msg()]
    fut = client.call_async(req)
    deadline = time.monotonic() + timeout
    while not fut.done():
        assert time.monotonic() < deadline, 'no answer from /channel/set_parameters'
        time.sleep(0.02)
    res = fut.result().results[0]
    return res.successful, res.reason


def test_channel_delays_keeps_stamps_and_order_and_logs_updates(tmp_path: Path) -> None:
    """Samples come out at stamp + T, in order, with their own stamps.

    T changes only by a logged parameter update, and an invalid value is refused with a reason.
    """
    domain = 45
    stats_file = tmp_path / 'channel.json'
    channel = Proc('channel', node_argv('teleop_channel.channel_node',
                                        'channel.forward_delay:=0.05',
                                        'channel.backward_delay:=0.02',
                                        f'stats_file:={stats_file}'), tmp_path / 'ch.log')
    codec = JointStateCodec(['master_joint1', 'master_joint2'])
    with probe(domain) as pr, processes([channel], domain):
        out = pr.subscribe('/slave/remote_state', JointState)
        back = pr.subscribe('/master/remote_state', JointState)
        pub_m = pr.publisher('/master/joint_states', JointState)
        pub_s = pr.publisher('/slave/joint_states', JointState)
        pr.wait_for_publishers(['/slave/remote_state'], 20.0, [channel])
        # Settled: a sample reaching the channel later than T + safety.remote_timeout is dropped.
        pr.wait_for_subscribers([pub_m, pub_s], 10.0, 'the channel subscribing', settle=1.0)
        sent: list[int] = []

        def burst(n: int) -> None:
            for i in range(n):
                stamp = time.time_ns()
                sent.append(stamp)
                pub_m.publish(codec.encode(stamp, float(i), 0.0, 0.0, 0.0, 0.0, 0.0))
                pub_s.publish(codec.encode(stamp, float(i), 0.0, 0.0, 0.0, 0.0, 0.0))
                time.sleep(0.005)

        pub_m.publish(b'\x00\x01\x00')  # too short for a header: refused, not forwarded
        burst(200)
        pr.wait_for(lambda: len(out.times) >= 200 and len(back.times) >= 200, 10.0,
                    'the delayed samples')
        stamps = np.array([decode_joint_state(d)[0] for d in out.data[:200]])
        assert list(stamps) == sent[:200]  # original stamps, same order, nothing lost
        delay = (np.array(out.times[:200]) - stamps) * 1e-9
        assert abs(np.median(delay) - (0.05 - LEAD)) < 1e-3
        bstamps = np.array([decode_joint_state(d)[0] for d in back.data[:200]])
        assert abs(np.median((np.array(back.times[:200]) - bstamps) * 1e-9) - (0.02 - LEAD)) < 1e-3

        ok, reason = _set(pr, 'channel.forward_delay', -1.0)
        assert not ok
        assert 'channel.forward_delay' in reason
        ok, _ = _set(pr, 'channel.forward_delay', 0.1)
        assert ok
        burst(100)
        pr.wait_for(lambda: len(out.times) >= 300, 10.0, 'samples after the update')
        stamps = np.array([decode_joint_state(d)[0] for d in out.data[200:300]])
        assert np.all(np.diff(stamps) > 0)
        delay = (np.array(out.times[200:300]) - stamps) * 1e-9
        assert abs(np.median(delay) - (0.1 - LEAD)) < 1e-3
        code = channel.stop()
    assert code == 0, channel.output()
    log = channel.output()
    assert 'parameter update: channel.forward_delay changed from 0.05 s to 0.1 s' in log
    assert '/master/joint_states: sample dropped (malformed)' in log
    stats = json.loads(stats_file.read_text())
    assert stats['refused'] == 1
    assert stats['forward']['received'] == stats['forward']['delivered'] == 300
    # Deliveries more than 0.5 ms after stamp + T - lead are listed with their stamps.
    lead_ms = 0.3
    assert all(err + lead_ms > 0.5 and stamp in sent for stamp, err in stats['forward']['late'])
    # Input latency: the stamp (taken just before publishing) to the DDS reception.
    assert 0.0 < stats['forward']['input_latency_ms']['median'] < 5.0


def test_two_domains_never_see_each_other(tmp_path: Path) -> None:
    """An operator node on one ROS_DOMAIN_ID is invisible from another."""
    operator = Proc('operator', node_argv('teleop_master.operator_node', 'start_time_ns:=0'),
                    tmp_path / 'op.log')
    with probe(46) as same, probe(47) as other, processes([operator], 46):
        seen = same.subscribe('/master/operator_force', WrenchStamped)
        unseen = other.subscribe('/master/operator_force', WrenchStamped)
        same.wait_for(lambda: len(seen.times) > 50, 20.0, 'operator_force in its own domain')
        time.sleep(1.0)
        assert not unseen.times
        assert other.node.count_publishers('/master/operator_force') == 0
        assert 'operator' not in other.node.get_node_names()
        code = operator.stop()
    assert code == 0, operator.output()


def _pinned_tasks(pid: int) -> list[str]:
    """CPU lists of the process's threads that may run on fewer CPUs than the process."""
    allowed = len(os.sched_getaffinity(pid))
    out = []
    for task in Path(f'/proc/{pid}/task').iterdir():
        cpus = os.sched_getaffinity(int(task.name))
        if len(cpus) < allowed:
            out.append(','.join(str(c) for c in sorted(cpus)))
    return sorted(out)


def test_delivery_threads_are_pinned_one_per_cpu(tmp_path: Path) -> None:
    """Default: one delivery thread pinned to each of two CPUs; delivery_threads:=1: none."""
    cpus = sorted(os.sched_getaffinity(0))
    two = Proc('channel2', node_argv('teleop_channel.channel_node'), tmp_path / 'two.log')
    one = Proc('channel1', node_argv('teleop_channel.channel_node',
                                        'channel:delivery_threads:=1'),
               tmp_path / 'one.log')
    with processes([two, one], 57):
        for channel in (two, one):
            channel.wait_for_output('channel: forward', 20.0)
        pinned_two, pinned_one = _pinned_tasks(two.pid), _pinned_tasks(one.pid)
        codes = two.stop(), one.stop()
    assert codes == (0, 0), (two.output(), one.output())
    expected = [str(c) for c in cpus[:2]] if len(cpus) > 1 else []
    assert pinned_two == expected, pinned_two
    assert pinned_one == [], pinned_one


def test_delivery_pins_at_most_one_thread_per_cpu() -> None:
    assert delivery_pins(2, {0, 1}) == [0, 1]
    assert delivery_pins(4, {3, 1}) == [1, 3]  # no second thread on a CPU
    assert delivery_pins(2, {5}) == [None]  # one CPU: a single, unpinned thread
    assert delivery_pins(1, {0, 1}) == [None]
    with pytest.raises(ValueError, match='at least one'):
        delivery_pins(0, {0})


def _describe(pr: object, names: list[str]) -> list[Any]:
    client = pr.node.create_client(DescribeParameters, '/channel/describe_parameters')  # type: ignore[attr-defined]
    assert client.wait_for_service(timeout_sec=10.0)
    fut = client.call_async(DescribeParameters.Request(names=names))
    deadline = time.monotonic() + 10.0
    while not fut.done():
        assert time.monotonic() < deadline, 'no answer from /channel/describe_parameters'
        time.sleep(0.02)
    return list(fut.result().descriptors)


@pytest.mark.parametrize(('allow', 'domain'), [(0, 52), (1, 53)])
def test_a_runtime_delay_update_goes_through_the_certificate(tmp_path: Path, allow: int,
                                                              domain: int) -> None:
    """An uncertified delay is refused with the verdict unless overridden (logged, recorded).

    A certified one is accepted either way.
    """
    stats_file = tmp_path / 'channel.json'
    channel = Proc('channel', node_argv('teleop_channel.channel_node',
                                        f'allow_uncertified:={allow}',
                                        f'stats_file:={stats_file}'), tmp_path / 'ch.log')
    with probe(domain) as pr, processes([channel], domain):
        pr.wait_for_publishers(['/slave/remote_state'], 20.0, [channel])
        # What ros2 param describe shows: the delays writable, with the rule; the rest read-only.
        fwd, bwd, dt = _describe(pr, ['channel.forward_delay', 'channel.backward_delay',
                                      'timing.dt'])
        for d in (fwd, bwd):
            assert not d.read_only
            assert d.additional_constraints == DELAY_UPDATE_RULE
        assert dt.read_only
        assert not dt.additional_constraints
        ok, reason = _set(pr, 'channel.forward_delay', 0.12, timeout=60.0)
        assert ok, reason
        ok, reason = _set(pr, 'channel.forward_delay', 1.0, timeout=60.0)
        assert ok is bool(allow), reason
        if not allow:
            assert 'not certified' in reason
            assert 'allow_uncertified' in reason
        code = channel.stop()
    assert code == 0, channel.output()
    stats = json.loads(stats_file.read_text())
    assert len(stats['uncertified_updates']) == allow
    assert stats['forward']['delay_ms'] == pytest.approx(1000.0 if allow else 120.0)
    # The line delivers one sample period early (the receiver interpolates one period late).
    assert stats['forward']['line_delay_ms'] == pytest.approx(999.0 if allow else 119.0)
    if allow:
        assert 'uncertified delay update accepted' in channel.output()
