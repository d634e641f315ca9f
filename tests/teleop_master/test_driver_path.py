"""The ``driver`` arm backend end to end: side nodes plus stand-alone arm_sim nodes over topics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from teleop_core.bag import BagReader, stamp_ns
from tests.ros_harness import CONFIG, Proc, launcher_argv, processes

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_driver_backend_with_arm_sim_synchronizes(tmp_path: Path, kernels: None) -> None:
    """Effort commands and joint_states cross DDS every millisecond and the slave still follows.

    The controller is sampled at the command rate (1 kHz, plus a DDS round trip) instead of at
    timing.dt, so this runs the low gain preset: the sampling limit is near 1.3 ms at k = 100
    and 0.4 ms at k = 300 (docs/driver.md, with the measured limits).
    """
    domain, duration = 49, 8.0
    bag = tmp_path / 'bag'
    launcher = Proc('launcher', launcher_argv(
        '--config', str(CONFIG), '--duration', str(duration), '--bag', str(bag), '--arm',
        'driver', '--gains', 'low', '--domain-id', str(domain),
        # The subject is the driver path, not the watchdog: timeouts above this shared host's
        # occasional tens-of-ms stalls (the watchdog has its own tests).
        '--set', 'safety.remote_timeout=0.2', '--set', 'safety.state_timeout=0.2'),
        tmp_path / 'l.log')
    with processes([launcher], domain):
        code = launcher.wait(duration + 50.0)
    out = launcher.output()
    assert code == 0, out
    report = json.loads((bag / 'teleop_run.json').read_text())
    for arm in ('master_arm', 'slave_arm'):
        st = report['nodes'][arm]
        assert st['rejected'] == 0
        assert st['commands']['rate_hz'] > 900, st
    channel = report['nodes']['channel']
    for side, line in (('master', 'backward'), ('slave', 'forward')):
        node = report['nodes'][side]
        assert node['arm'] == 'driver'
        # A sample later than safety.remote_timeout is dropped, never applied: every loss is
        # such a counted drop, and they stay rare.
        dropped = (channel[line]['refused']['total']
                   + node['refused']['by_input'].get('remote_state', 0))
        assert node['remote']['lost'] <= dropped, (node['remote'], channel[line]['refused'])
        assert node['remote']['lost'] <= 0.02 * node['remote']['received'], node['remote']
    start = report['start_time_ns']
    series: dict[str, dict[int, float]] = {'master/joint_states': {}, 'slave/joint_states': {}}
    with BagReader(bag) as reader:
        for topic, _, msg in reader.messages(list(series)):
            series[topic][stamp_ns(msg)] = float(msg.position[0])
    m, s = series['master/joint_states'], series['slave/joint_states']
    common = sorted(k for k in set(m) & set(s) if 4e9 <= k - start <= duration * 1e9)
    assert len(common) > 0.9 * (duration - 4.0) * 1000
    e1 = np.abs(np.array([m[k] - s[k] for k in common]))
    # The low preset is at the edge of the sampling limit over DDS on 2 shared cores
    # (docs/driver.md):
    # the slave follows on average and stays bounded, but it is not as tight as the sim path.
    assert np.mean(e1) < 0.05, np.mean(e1)
    assert np.max(e1) < 0.3, np.max(e1)
