"""The ``driver`` arm backend end to end: side nodes plus stand-alone arm_sim nodes over topics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from teleop_core.bag import BagReader, stamp_ns
from teleop_core.config import load_config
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
        # One command per measurement used; a side behind its driver skips to the newest
        # measurement (keep-last 1), so on a loaded host the rate is below the 1 kHz of states.
        assert st['commands']['rate_hz'] > 500, st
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


def _impedance_config(tmp_path: Path) -> Path:
    """The default configuration with ``driver_command: impedance`` on both sides."""
    doc = yaml.safe_load(CONFIG.read_text())
    for node in ('/master', '/slave'):
        doc[node]['ros__parameters']['driver_command'] = 'impedance'
    path = tmp_path / 'impedance.yaml'
    path.write_text(yaml.safe_dump(doc))
    return path


def _saturated_share(bag: Path, start: int, after_s: float, limit: float) -> float:
    """Share of joint states (both arms) stamped after ``after_s`` with a joint at the limit."""
    flags = []
    with BagReader(bag) as reader:
        for _, _, msg in reader.messages(['master/joint_states', 'slave/joint_states']):
            if stamp_ns(msg) - start >= after_s * 1e9:
                flags.append(bool(np.any(np.abs(np.asarray(msg.effort)) >= limit)))
    assert len(flags) > 1000
    return float(np.mean(flags))


def test_impedance_command_holds_the_baseline_preset_at_1_khz(tmp_path: Path,
                                                              kernels: None) -> None:
    """With the law run by the arm at its own step, baseline (k = 100) tracks over DDS.

    Sending the torque instead, baseline saturates in most samples after the transient at this
    rate (docs/driver.md); here the arms' torque stays off the limit and the slave follows.
    """
    domain, duration = 163, 8.0
    bag = tmp_path / 'bag'
    launcher = Proc('launcher', launcher_argv(
        '--config', str(_impedance_config(tmp_path)), '--duration', str(duration), '--bag',
        str(bag), '--arm', 'driver', '--gains', 'baseline', '--domain-id', str(domain),
        '--dds-profile', str(CONFIG.parent / 'fastdds.xml'),  # not beside the copied config
        '--set', 'safety.remote_timeout=0.2', '--set', 'safety.state_timeout=0.2'),
        tmp_path / 'l.log')
    with processes([launcher], domain):
        code = launcher.wait(duration + 50.0)
    assert code == 0, launcher.output()
    report = json.loads((bag / 'teleop_run.json').read_text())
    for side in ('master', 'slave'):
        st, arm = report['nodes'][side], report['nodes'][f'{side}_arm']
        assert st['driver_command'] == 'impedance'
        assert st['impedance_commands'] > 0.5 * duration * 1000, st
        assert arm['impedance_commands'] > 0.5 * duration * 1000, arm
        assert arm['rejected'] == 0
        assert arm['impedance_faults'] == 0
    limit = load_config(CONFIG).controller.torque_limit
    assert _saturated_share(bag, report['start_time_ns'], 1.0, limit) < 0.05
    assert report['metrics']['mean_abs_e1'] < 0.05, report['metrics']
