"""The whole distributed system over DDS, started by the launcher (real processes).

One run of the launcher (the ``system`` fixture) serves the property tests that follow it; the
tests after those start runs of their own.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from teleop_bringup.dds_profile import PROFILE_ENV
from teleop_core.config import load_config
from teleop_core.report import scan_bag
from teleop_runtime.cdr import decode_joint_state
from tests.ros_harness import (
    CONFIG,
    Proc,
    Received,
    children_of,
    cmdline,
    launcher_argv,
    probe,
    processes,
    realtime_privilege,
)

pytestmark = [pytest.mark.ros, pytest.mark.slow]

PROFILE = CONFIG.parent / 'fastdds.xml'


def _series(rec_data: list[bytes]) -> dict[int, tuple[float, float]]:
    out = {}
    for data in rec_data:
        stamp, q, _, _ = decode_joint_state(data)
        out[stamp] = (q[0], q[1])
    return out


JOINT_TOPICS = ['/master/joint_states', '/slave/joint_states', '/master/remote_state',
                '/slave/remote_state']
STALL_MONITOR_PRIORITY = 11
"""SCHED_FIFO priority of the launcher's host-stall monitor: --realtime-priority (10) + 1."""


@dataclass
class SystemRun:
    """One launcher run of the whole system, watched by a probe while it ran."""

    duration: float
    bag: Path
    code: int | None
    out: str
    remote: Received
    """What the probe took on /slave/remote_state (a second receiver of a delayed stream)."""
    node_threads: list[set[str]]
    """Thread names of every node process, while it ran."""
    node_profiles: set[str | None]
    """FASTRTPS_DEFAULT_PROFILES_FILE of every node process."""

    @property
    def report(self) -> dict[str, Any]:
        """teleop_run.json of the run."""
        assert self.code == 0, self.out
        report: dict[str, Any] = json.loads((self.bag / 'teleop_run.json').read_text())
        return report


@pytest.fixture(scope='module')
def system(tmp_path_factory: pytest.TempPathFactory, kernels: None) -> SystemRun:
    """The launcher runs the system once for 8 s; the tests below check what it gave."""
    domain, duration = 41, 8.0
    tmp = tmp_path_factory.mktemp('system')
    bag = tmp / 'bag'
    launcher = Proc('launcher', launcher_argv('--config', str(CONFIG), '--duration',
                                              str(duration), '--bag', str(bag), '--domain-id',
                                              str(domain), '--diagnostics'),
                    tmp / 'launcher.log')
    with probe(domain) as pr, processes([launcher], domain):
        # The probe is a second receiver of one delayed stream (more would load the 2 cores).
        remote = pr.subscribe('/slave/remote_state', JointState)
        cs = [pr.subscribe(t, Float64MultiArray) for t in
              ['/master/controller_state', '/slave/controller_state']]
        pr.wait_for_publishers(JOINT_TOPICS, 30.0, [launcher])
        # Active phase: while it runs, samples flow.
        pr.wait_for(lambda: len(remote.times) > 500 and all(len(r.times) > 20 for r in cs),
                    20.0, 'samples on remote_state and controller_state')
        kids = children_of(launcher.pid)
        threads = [_dds_threads(k) for k in kids]
        profiles = {_environ(k).get(PROFILE_ENV) for k in kids}
        code = launcher.wait(duration + 40.0)
    return SystemRun(duration, bag, code, launcher.output(), remote, threads, profiles)


@pytest.fixture(scope='module')
def recorded(system: SystemRun) -> dict[str, Any]:
    """What the bag holds: message counts, QoS, joint states, metadata."""
    data: dict[str, list[bytes]] = {'/master/joint_states': [], '/slave/joint_states': []}
    assert system.code == 0, system.out
    with Reader(system.bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        duration = reader.duration
        conns = [c for c in reader.connections if c.topic in data]
        for conn, _, raw in reader.messages(connections=conns):
            data[conn.topic].append(bytes(raw))
    meta = yaml.safe_load((system.bag / 'metadata.yaml').read_text())
    return {'counts': counts, 'qos': qos, 'duration': duration, 'data': data,
            'meta': meta['rosbag2_bagfile_information']}


def test_launcher_exits_cleanly_and_prints_the_metrics(system: SystemRun) -> None:
    assert system.code == 0, system.out
    assert re.search(r'mean_abs_e1\s+[0-9.]+', system.out), system.out


def test_nodes_run_the_default_transport_and_the_project_profile(
        system: SystemRun, recorded: dict[str, Any]) -> None:
    """Shared memory plus UDP (rmw_fastrtps on localhost), config/fastdds.xml everywhere."""
    assert system.node_threads
    assert all('dds.shm' in names for names in system.node_threads)
    assert system.node_profiles == {str(PROFILE)}, system.node_profiles
    assert system.report['dds_profile'] == str(PROFILE), system.report['dds_profile']
    custom = recorded['meta']['custom_data']
    assert custom['teleop.dds_profile'] == str(PROFILE), custom


def test_host_stall_monitor_covers_the_run_on_every_cpu(system: SystemRun) -> None:
    stalls = system.report['host_stalls']
    assert stalls['wakeups'] > 0.5 * system.duration * 1000, stalls  # it ran the whole run
    assert stalls['count'] == len(stalls['intervals_ns']), stalls
    assert stalls['cpus'] == sorted(os.sched_getaffinity(0)), stalls  # one thread per CPU
    assert sorted(int(c) for c in stalls['per_cpu']) == stalls['cpus'], stalls
    assert sum(v['count'] for v in stalls['per_cpu'].values()) == stalls['count'], stalls


def test_host_stall_monitor_runs_above_every_node(system: SystemRun) -> None:
    """Only a monitor above every node tells host stalls from the run's own lateness."""
    if not realtime_privilege(STALL_MONITOR_PRIORITY):
        pytest.skip(f'no real-time privilege here (SCHED_FIFO {STALL_MONITOR_PRIORITY} is '
                    'refused): the monitor falls back to normal scheduling')
    stalls = system.report['host_stalls']
    assert stalls['scheduling'].startswith('SCHED_FIFO'), stalls


@pytest.mark.parametrize('side', ['master', 'slave'])
def test_remote_state_is_lossless_ordered_and_on_time(system: SystemRun, side: str) -> None:
    config = load_config(CONFIG)
    report, duration = system.report, system.duration
    stalls = report['host_stalls']
    remote = report['nodes'][side]['remote']
    assert remote['lost'] == 0, remote
    assert remote['reordered'] == 0, remote
    assert remote['duplicates'] == 0, remote
    assert remote['received'] > 0.9 * duration * config.publish_rate, remote
    err = remote['delay_error_ms']
    # Every sample more than 1 ms off is listed and classified against the host stalls.
    assert len(remote['late']) == round((1 - err['within_1']) * err['count']), remote
    assert remote['late_in_run'] + remote['late_after_run'] == len(remote['late'])
    assert remote['late_during_host_stalls'] + remote['late_unexplained'] == \
        remote['late_in_run']
    # Within 1 ms of the configured delay. "Every message" does not hold on 2 shared cores:
    # the host takes a virtual CPU away for a few to 25 ms, up to a quarter of the time when
    # loaded (README, "Host stalls"). Outside those stalls at least 98 % of the samples are
    # within 1 ms (measured: 99.94-100 % on a calm host, at least 99.76 % with a CPU
    # stalled 25 % of the run), and the median is under 0.5 ms unless a CPU stalls for a
    # tenth of the run.
    assert remote['late_unexplained'] <= 0.02 * remote['received'], remote
    if stalls['total_ms'] < 0.1 * duration * 1e3:
        assert err['median'] < 0.5, (err, stalls)
    assert report['nodes'][side]['step_rate_hz'] > 0.99 / config.dt, report['nodes'][side]


def test_a_second_receiver_measures_the_configured_delay(system: SystemRun) -> None:
    """The probe's own measurement of the delay on /slave/remote_state: the line's.

    The channel delivers one sample period before the configured delay, which the receiver's
    interpolation reads one period late.
    """
    rec, delay = system.remote, load_config(CONFIG).line_delay_to('slave')
    stamps = np.array([decode_joint_state(d)[0] for d in rec.data])
    assert np.all(np.diff(stamps) > 0), 'reordered or duplicated'
    measured = (np.array(rec.times) - stamps) * 1e-9
    assert abs(np.median(measured) - delay) < 1e-3, np.median(measured)


def test_bag_opens_and_holds_every_topic(system: SystemRun, recorded: dict[str, Any]) -> None:
    """The bag opens with rosbags (MCAP, version 9) and holds every topic, with its QoS."""
    counts = recorded['counts']
    assert recorded['duration'] > 0
    for topic, qos in recorded['qos'].items():
        assert qos, topic
    assert recorded['meta']['version'] == 9
    assert recorded['meta']['storage_identifier'] == 'mcap'
    for topic in [*JOINT_TOPICS, '/master/controller_state', '/slave/controller_state',
                  '/master/operator_force']:
        assert counts.get(topic, 0) > 0, (topic, counts)
    assert counts['/slave/remote_state'] >= len(system.remote.times) - 5


def test_bag_holds_every_sample_from_the_start(system: SystemRun) -> None:
    """Nothing lost at start-up on either side or delayed line.

    A reader matched late gets the first samples late or never.
    """
    assert system.code == 0, system.out
    scan = scan_bag(system.bag)
    for side, js in scan.joint_states.items():
        assert js['missing_at_start'] == 0, (side, js)
        assert js['lost'] == 0, (side, js)
    assert scan.remote_lost == {'master': 0, 'slave': 0}, scan.remote_lost


def test_slave_follows_the_master(system: SystemRun, recorded: dict[str, Any]) -> None:
    """Synchronization: |e1| below 0.05 rad after 4 s, from what the sides published."""
    config, duration = load_config(CONFIG), system.duration
    start = system.report['start_time_ns']
    m = _series(recorded['data']['/master/joint_states'])
    s = _series(recorded['data']['/slave/joint_states'])
    common = sorted(k for k in set(m) & set(s) if k - start >= 4e9)
    assert len(common) > 0.9 * (duration - 4.0) * config.publish_rate
    e1 = np.array([m[k][0] - s[k][0] for k in common])
    assert np.max(np.abs(e1)) < 0.05, np.max(np.abs(e1))


def _environ(pid: int) -> dict[str, str]:
    raw = Path(f'/proc/{pid}/environ').read_bytes().split(b'\0')
    return dict(e.decode().partition('=')[::2] for e in raw if b'=' in e)


def _dds_threads(pid: int) -> set[str]:
    names = set()
    for task in Path(f'/proc/{pid}/task').iterdir():
        with contextlib.suppress(OSError):
            names.add((task / 'comm').read_text().strip().rsplit('.', 1)[0])
    return names


def test_transport_option_takes_effect(tmp_path: Path, kernels: None) -> None:
    """--transport UDPv4 leaves every node without a shared-memory port (default: with one)."""
    domain = 55
    launcher = Proc('launcher', launcher_argv('--config', str(CONFIG), '--duration', '3',
                                              '--domain-id', str(domain), '--diagnostics',
                                              '--transport', 'UDPv4', '--dds-profile', 'none'),
                    tmp_path / 'launcher.log')
    with processes([launcher], domain):
        launcher.wait_for_output('running for', 40.0)
        kids = children_of(launcher.pid)
        threads = {cmdline(k).split(' -m ')[-1].split()[0]: _dds_threads(k) for k in kids}
        profiles = [_environ(k).get(PROFILE_ENV) for k in kids]
        code = launcher.wait(40.0)
    assert code == 0, launcher.output()
    assert 'DDS profile: none' in launcher.output()
    assert profiles == [None] * len(kids), profiles  # --dds-profile none: Fast DDS defaults
    assert len(threads) == 5, threads
    for node, names in threads.items():
        assert 'dds.udp' in names, (node, names)
        assert 'dds.shm' not in names, (node, names)


def test_launcher_stops_everything_and_names_a_dead_node(tmp_path: Path, kernels: None) -> None:
    """Killing the channel makes the launcher stop the rest and exit non-zero naming it."""
    domain = 42
    launcher = Proc('launcher', launcher_argv('--config', str(CONFIG), '--duration', '60',
                                              '--domain-id', str(domain)),
                    tmp_path / 'launcher.log')
    with processes([launcher], domain):
        launcher.wait_for_output('running for', 30.0)
        kids = children_of(launcher.pid)
        channel = [k for k in kids if 'teleop_channel.channel_node' in cmdline(k)]
        assert channel, [cmdline(k) for k in kids]
        os.kill(channel[0], signal.SIGKILL)
        code = launcher.wait(30.0)
        out = launcher.output()
        assert code == 3, out
        assert "node 'channel' died" in out
        assert all(not cmdline(k) for k in kids), 'a node outlived the launcher'


def test_uncertified_delays_are_refused_before_any_node_starts(tmp_path: Path) -> None:
    """A configuration whose delays the LMI does not certify never starts a node."""
    domain = 43
    launcher = Proc('launcher', launcher_argv('--config', str(CONFIG), '--duration', '2',
                                              '--domain-id', str(domain), '--set',
                                              'channel.forward_delay=1.0', '--set',
                                              'channel.backward_delay=1.0'),
                    tmp_path / 'launcher.log')
    with probe(domain) as pr, processes([launcher], domain):
        code = launcher.wait(60.0)
        out = launcher.output()
        assert code == 1, out
        assert 'NOT CERTIFIED' in out
        assert 'started' not in out
        assert not children_of(launcher.pid)
        assert pr.node.get_node_names() == ['test_probe'] or 'master' not in \
            pr.node.get_node_names()


def test_forced_run_records_the_warning_in_the_bag(tmp_path: Path, kernels: None) -> None:
    """--force starts an uncertified run and stores the loud warning in the bag metadata."""
    domain = 44
    bag = tmp_path / 'bag'
    launcher = Proc('launcher', launcher_argv('--config', str(CONFIG), '--duration', '2',
                                              '--bag', str(bag), '--domain-id', str(domain),
                                              '--force', '--set', 'channel.forward_delay=1.0'),
                    tmp_path / 'launcher.log')
    with processes([launcher], domain):
        code = launcher.wait(60.0)
    out = launcher.output()
    assert code == 0, out
    assert 'WARNING: FORCED RUN' in out
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    custom = meta.get('custom_data') or {}
    assert custom.get('teleop.certified') == 'false'
    assert 'FORCED RUN' in custom.get('teleop.warning', '')
