"""A run-time delay change over DDS: on the record, in the bag, and in force at the side."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

from teleop_core.config import load_config
from teleop_core.report import scan_bag
from tests.ros_harness import CONFIG, Probe, Proc, node_argv, probe, processes

pytestmark = [pytest.mark.ros, pytest.mark.slow]

MS = 1_000_000
LEAD_MS = load_config(CONFIG).reconstruction_lead * 1e3
"""The channel delivers this much before the delay (the receiver interpolates one period late)."""


def _set_delay(pr: Probe, value: float) -> tuple[bool, str]:
    client = pr.node.create_client(SetParameters, '/channel/set_parameters')
    assert client.wait_for_service(timeout_sec=20.0)
    req = SetParameters.Request()
    req.parameters = [Parameter('channel.forward_delay', Parameter.Type.DOUBLE,  # type: ignore[no-untyped-call]
                                value).to_parameter_msg()]
    fut = client.call_async(req)
    # The certificate is computed on the first update (cvxpy loads then): seen 45 s under load.
    deadline = time.monotonic() + 180.0
    while not fut.done():
        assert time.monotonic() < deadline, 'no answer from /channel/set_parameters'
        time.sleep(0.05)
    res = fut.result().results[0]  # type: ignore[union-attr]
    return bool(res.successful), str(res.reason)


def test_a_delay_change_is_recorded_and_the_side_measures_against_it(
        tmp_path: Path, kernels: None) -> None:
    """Forward delay 0.1 s -> 0.15 s mid-run.

    The bag holds the change; the slave's statistics and the report count the samples after it
    against 0.15 s (not late), those before against 0.1 s; the backward line is untouched.
    """
    domain = 123
    start = time.time_ns() + 4_000_000_000
    bag = tmp_path / 'bag'
    # A long timeout tests the mechanism, not the host's stalls. The run lasts until the nodes
    # are stopped, however long the update takes.
    timeout = 'safety.remote_timeout:=0.2'
    long = 'scenario.duration:=600.0'
    sides = [Proc(s, node_argv(f'teleop_{s}.{s}', f'start_time_ns:={start}', timeout, long,
                               f'stats_file:={tmp_path / s}.json'), tmp_path / f'{s}.log')
             for s in ('slave', 'master')]
    recorder = Proc('recorder', node_argv('teleop_recorder.recorder', f'bag:={bag}',
                                          f'start_time_ns:={start}', long,
                                          'custom_data:=["teleop.forward_delay=0.1",'
                                          '"teleop.backward_delay=0.1"]'), tmp_path / 'rec.log')
    channel = Proc('channel', node_argv('teleop_channel.channel_node', timeout, long),
                   tmp_path / 'ch.log')
    with probe(domain) as pr, processes([recorder, channel, *sides], domain, realtime=True):
        cs = pr.subscribe('/slave/controller_state', Float64MultiArray)
        pr.wait_for(lambda: len(cs.data) > 100, 60.0, 'the slave running')
        ok, reason = _set_delay(pr, 0.15)
        assert ok, reason
        changed = time.time_ns()
        n = len(cs.data)
        pr.wait_for(lambda: len(cs.data) > n + 100, 30.0, 'two more seconds of the run')
        codes = [p.stop() for p in (*reversed(sides), channel, recorder)]
    assert codes == [0, 0, 0, 0], [p.output()[-2000:] for p in (*sides, channel, recorder)]
    stats = json.loads((tmp_path / 'slave.json').read_text())['remote']
    (t_change, new_ms), = stats['delay_changes'][-1:]
    assert new_ms == pytest.approx(150.0 - LEAD_MS)  # the line's: the channel delivers early
    assert t_change < changed
    # Late entries: [stamp, error ms] of samples more than 1 ms off the delay in force.
    late_after = [s for s, _ in stats['late'] if s > t_change]
    report = scan_bag(bag)
    updates = [c for c in report.delay_changes if c['reason'] == 'update']
    assert [(c['line'], c['old_s'], c['new_s']) for c in updates] == [('forward', 0.1, 0.15)]
    _check_report_sides_of_the_change(bag, t_change, len(late_after))


def _check_report_sides_of_the_change(bag: Path, t_change: int, side_late: int) -> None:
    """Delays measured in the bag: 0.1 s before the change, 0.15 s after; few of either late."""
    from teleop_core.bag import BagReader, stamp_ns

    arrivals = []
    with BagReader(bag) as reader:
        for _, ns, msg in reader.messages(['slave/remote_state']):
            arrivals.append((ns, ns - stamp_ns(msg)))
    a = np.array(arrivals, dtype=np.int64)
    before, after = a[a[:, 0] < t_change - 10 * MS], a[a[:, 0] > t_change + 200 * MS]
    assert len(before) > 500
    assert len(after) > 500
    lead = round(LEAD_MS * MS)
    assert abs(np.median(before[:, 1]) - (100 * MS - lead)) < 1 * MS
    assert abs(np.median(after[:, 1]) - (150 * MS - lead)) < 1 * MS
    report = scan_bag(bag)
    # Against the delay in force the samples after the change are on time (the host's stalls
    # aside); against the old one every one of them would be 50 ms late. Before it, the start
    # (both sides catching up with the clock) makes some late whatever the delay.
    late_before = int(np.sum(np.abs(before[:, 1] - (100 * MS - lead)) > 1 * MS))
    late_after_old = int(np.sum(np.abs(after[:, 1] - (100 * MS - lead)) > 1 * MS))
    assert late_after_old == len(after)
    assert report.late['slave'] < late_before + 0.05 * len(after) + 200  # 200 ms of transition
    assert side_late < 0.05 * len(after)
