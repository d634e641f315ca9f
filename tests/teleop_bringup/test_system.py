"""The whole distributed system over DDS, started by the launcher (real processes)."""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
from pathlib import Path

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
    children_of,
    cmdline,
    launcher_argv,
    probe,
    processes,
)

pytestmark = [pytest.mark.ros, pytest.mark.slow]

PROFILE = CONFIG.parent / 'fastdds.xml'

def _series(rec_data: list[bytes]) -> dict[int, tuple[float, float]]:
    out = {}
    for data in rec_data:
        stamp, q, _, _ = decode_joint_state(data)
        out[stamp] = (q[0], q[1])
    return out


def test_full_system_synchronizes_delivers_on_time_and_records(tmp_path: Path,
                                                               kernels: None) -> None:
    """Slave follows the master, remote_state delays hold, nothing lost, the bag is complete."""
    domain, duration = 41, 8.0
    config = load_config(CONFIG)
    bag = tmp_path / 'bag'
    launcher = Proc('launcher', launcher_argv('--config', str(CONFIG), '--duration',
                                              str(duration), '--bag', str(bag), '--domain-id',
                                              str(domain), '--diagnostics'),
                    tmp_path / 'launcher.log')
    with probe(domain) as pr, processes([launcher], domain):
        topics = ['/master/joint_states', '/slave/joint_states', '/master/remote_state',
                  '/slave/remote_state']
        # The probe is a second receiver of one delayed stream (more would load the 2 cores).
        recs = {t: pr.subscribe(t, JointState) for t in ['/slave/remote_state']}
        cs = {t: pr.subscribe(t, Float64MultiArray) for t in
              ['/master/controller_state', '/slave/controller_state']}
        pr.wait_for_publishers(topics, 30.0, [launcher])
        # Active phase: while it runs, samples flow.
        pr.wait_for(lambda: all(len(r.times) > 500 for r in recs.values())
                    and all(len(r.times) > 20 for r in cs.values()), 20.0,
                    'samples on remote_state and controller_state')
        # The default transport (rmw_fastrtps on localhost): shared memory plus UDP.
        kids = children_of(launcher.pid)
        assert all('dds.shm' in _dds_threads(k) for k in kids)
        # Every node runs with the project's Fast DDS profile (config/fastdds.xml).
        profiles = {_environ(k).get(PROFILE_ENV) for k in kids}
        assert profiles == {str(PROFILE)}, profiles
        code = launcher.wait(duration + 40.0)
    out = launcher.output()
    assert code == 0, out
    # Post-shutdown phase: exit codes are the launcher's, nodes' reports are in the run report.
    report = json.loads((bag / 'teleop_run.json').read_text())
    assert report['dds_profile'] == str(PROFILE), report['dds_profile']
    start = report['start_time_ns']
    stalls = report['host_stalls']
    assert stalls['wakeups'] > 0.5 * duration * 1000, stalls  # the monitor ran the whole run
    assert stalls['count'] == len(stalls['intervals_ns']), stalls
    # Only a monitor above every node tells host stalls from the run's own lateness.
    assert stalls['scheduling'].startswith('SCHED_FIFO'), stalls
    assert stalls['cpus'] == sorted(os.sched_getaffinity(0)), stalls  # one thread per CPU
    assert sorted(int(c) for c in stalls['per_cpu']) == stalls['cpus'], stalls
    assert sum(v['count'] for v in stalls['per_cpu'].values()) == stalls['count'], stalls
    for side in ('master', 'slave'):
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
    # The probe's own measurement of the delay on remote_state (a second receiver).
    for topic, delay in (('/slave/remote_state', config.forward_delay),):
        rec = recs[topic]
        stamps = np.array([decode_joint_state(d)[0] for d in rec.data])
        assert np.all(np.diff(stamps) > 0), f'{topic}: reordered or duplicated'
        measured = (np.array(rec.times) - stamps) * 1e-9
        assert abs(np.median(measured) - delay) < 1e-3, (topic, np.median(measured))
    # The launcher printed the run's metrics.
    assert re.search(r'mean_abs_e1\s+[0-9.]+', out), out
    # The bag opens with rosbags and holds every topic.
    data: dict[str, list[bytes]] = {'/master/joint_states': [], '/slave/joint_states': []}
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert reader.duration > 0
        for conn in reader.connections:
            assert conn.ext.offered_qos_profiles, conn.topic
        conns = [c for c in reader.connections if c.topic in data]
        for conn, _, raw in reader.messages(connections=conns):
            data[conn.topic].append(bytes(raw))
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9
    assert meta['storage_identifier'] == 'mcap'
    assert meta['custom_data']['teleop.dds_profile'] == str(PROFILE), meta['custom_data']
    for topic in [*topics, '/master/controller_state', '/slave/controller_state',
                  '/master/operator_force']:
        assert counts.get(topic, 0) > 0, (topic, counts)
    assert counts['/slave/remote_state'] >= len(recs['/slave/remote_state'].times) - 5
    # Every sample from t = 0 on, on both sides and both delayed lines: nothing lost at start-up
    # (a reader matched late gets the first samples late or never).
    scan = scan_bag(bag)
    for side, js in scan.joint_states.items():
        assert js['missing_at_start'] == 0, (side, js)
        assert js['lost'] == 0, (side, js)
    assert scan.remote_lost == {'master': 0, 'slave': 0}, scan.remote_lost
    # Synchronization: |e1| below 0.05 rad after 4 s, from what the sides published.
    m = _series(data['/master/joint_states'])
    s = _series(data['/slave/joint_states'])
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
