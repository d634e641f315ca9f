"""Two sites over a real network: one launcher per network namespace, a veth pair between them.

The master site (coordinator: master, operator, channel, recorder) runs in one namespace, the
slave site in the other; they meet over DDS across the veth link (static peers, or a Fast DDS
discovery server at the coordinator). Skipped, with the reason, where network namespaces cannot
be made (not root, or no ``ip``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from teleop_core.config import load_config
from teleop_core.report import scan_bag
from teleop_runtime.cdr import decode_joint_state
from tests.ros_harness import CONFIG, Proc, launcher_argv, processes

pytestmark = [pytest.mark.ros, pytest.mark.slow]

MASTER_IP, SLAVE_IP = '10.231.0.1', '10.231.0.2'
DURATION = 7.0
WAIT = 240.0  # s a launcher may take in all on a loaded 2-core machine


@dataclass(frozen=True)
class Hosts:
    """Two network namespaces joined by a veth pair."""

    master: str
    slave: str
    master_if: str

    def rx_bytes(self) -> int:
        """Bytes the master namespace received over the veth link."""
        out = _ip('-n', self.master, '-j', '-s', 'link', 'show', self.master_if)
        return int(json.loads(out)[0]['stats64']['rx']['bytes'])


def _ip(*args: str) -> str:
    return subprocess.run(['ip', *args], check=True, capture_output=True, text=True,
                          timeout=30).stdout


@pytest.fixture(scope='module')
def hosts() -> Iterator[Hosts]:
    """Make the two namespaces (deleted at the end, also on failure), or skip with why not."""
    if shutil.which('ip') is None:
        pytest.skip('no ip command (iproute2) to make network namespaces')
    tag = str(os.getpid())
    h = Hosts(f'teleop-{tag}-m', f'teleop-{tag}-s', f'tv{tag}m')
    try:
        _ip('netns', 'add', h.master)
    except subprocess.CalledProcessError as exc:
        pytest.skip(f'ip netns is not permitted here: {exc.stderr.strip()}')
    try:
        _ip('netns', 'add', h.slave)
        _ip('link', 'add', h.master_if, 'type', 'veth', 'peer', 'name', f'tv{tag}s')
        _ip('link', 'set', h.master_if, 'netns', h.master)
        _ip('link', 'set', f'tv{tag}s', 'netns', h.slave)
        for ns, dev, addr in ((h.master, h.master_if, MASTER_IP),
                              (h.slave, f'tv{tag}s', SLAVE_IP)):
            _ip('-n', ns, 'addr', 'add', f'{addr}/24', 'dev', dev)
            _ip('-n', ns, 'link', 'set', dev, 'up')
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
        yield h
    finally:
        for ns in (h.master, h.slave):
            subprocess.run(['ip', 'netns', 'del', ns], check=False, capture_output=True,
                           timeout=30)


@dataclass
class TwoSites:
    """What the two launchers gave."""

    codes: tuple[int | None, int | None]
    out: tuple[str, str]
    bag: Path
    rx_bytes: int

    @property
    def report(self) -> dict[str, Any]:
        """teleop_run.json of the coordinator (both launchers must have ended well)."""
        assert self.codes == (0, 0), self.out
        report: dict[str, Any] = json.loads((self.bag / 'teleop_run.json').read_text())
        return report


def _run(hosts: Hosts, tmp: Path, domain: int, master_args: list[str],
         slave_args: list[str]) -> TwoSites:
    """The coordinator (master site) and the slave site, each in its namespace."""
    bag = tmp / 'bag'
    common = ['--config', str(CONFIG), '--duration', str(DURATION), '--domain-id', str(domain)]
    coord = Proc('coordinator', ['ip', 'netns', 'exec', hosts.master, *launcher_argv(
        *common, '--site', 'master', '--coordinator', '--bag', str(bag), *master_args)],
        tmp / 'coordinator.log')
    other = Proc('slave_site', ['ip', 'netns', 'exec', hosts.slave, *launcher_argv(
        *common, '--site', 'slave', *slave_args)], tmp / 'slave_site.log')
    before = hosts.rx_bytes()
    with processes([coord, other], domain):
        codes = (coord.wait(WAIT), other.wait(WAIT))
    return TwoSites(codes, (coord.output(), other.output()), bag, hosts.rx_bytes() - before)


@pytest.fixture(scope='module')
def static_peers(hosts: Hosts, tmp_path_factory: pytest.TempPathFactory,
                 kernels: None) -> TwoSites:
    """A run over subnet discovery with each site naming the other as its static peer."""
    return _run(hosts, tmp_path_factory.mktemp('static_peers'), 101,
                ['--peers', SLAVE_IP], ['--peers', MASTER_IP])


def test_both_sites_finish_and_the_report_holds_both(static_peers: TwoSites) -> None:
    report = static_peers.report
    sites = report['sites']
    assert sites['coordinator'] == 'master'
    assert sorted(sites['master']['nodes']) == ['channel', 'master', 'operator', 'recorder']
    assert sites['slave']['nodes'] == ['slave']
    assert sites['slave']['outcome'] == 'done'
    assert set(report['nodes']) == {'channel', 'master', 'operator', 'recorder', 'slave'}
    clock = sites['clock']
    assert abs(clock['offset_ms']) <= clock['bound_ms'], clock  # one kernel clock: ~0
    assert 'clock offset of the other site' in static_peers.out[0]


def test_the_samples_crossed_the_veth_link(static_peers: TwoSites) -> None:
    """The slave's joint states reach the master site's channel and recorder over the link."""
    received = static_peers.report['nodes']['master']['remote']['received']
    assert static_peers.rx_bytes > 2 * 100 * received, static_peers.rx_bytes


@pytest.mark.parametrize('side', ['master', 'slave'])
def test_nothing_is_lost_between_the_sites(static_peers: TwoSites, side: str) -> None:
    config = load_config(CONFIG)
    remote = static_peers.report['nodes'][side]['remote']
    assert remote['lost'] == 0, remote
    assert remote['reordered'] == 0, remote
    assert remote['received'] > 0.9 * DURATION * config.publish_rate, remote
    scan = scan_bag(static_peers.bag)
    for name, js in scan.joint_states.items():
        assert js['missing_at_start'] == 0, (name, js)
        assert js['lost'] == 0, (name, js)
    assert scan.remote_lost == {'master': 0, 'slave': 0}, scan.remote_lost


def test_the_slave_follows_the_master_across_the_link(static_peers: TwoSites) -> None:
    """Synchronization as on one host: |e1| below 0.05 rad after 4 s."""
    start = static_peers.report['start_time_ns']
    series: dict[str, dict[int, float]] = {'/master/joint_states': {}, '/slave/joint_states': {}}
    with Reader(static_peers.bag) as reader:
        conns = [c for c in reader.connections if c.topic in series]
        for conn, _, raw in reader.messages(connections=conns):
            stamp, q, _, _ = decode_joint_state(bytes(raw))
            series[conn.topic][stamp] = q[0]
    m, s = series['/master/joint_states'], series['/slave/joint_states']
    common = sorted(k for k in set(m) & set(s) if k - start >= 4e9)
    assert len(common) > 0.9 * (DURATION - 4.0) * load_config(CONFIG).publish_rate
    e1 = np.array([m[k] - s[k] for k in common])
    assert np.max(np.abs(e1)) < 0.05, np.max(np.abs(e1))


def test_a_discovery_server_at_the_coordinator_joins_the_sites(
        hosts: Hosts, tmp_path: Path, kernels: None) -> None:
    """--discovery server: the coordinator runs the server, the slave site is its client."""
    run = _run(hosts, tmp_path, 102, ['--discovery', 'server', '--server-port', '11888'],
               ['--discovery', 'server', '--peers', MASTER_IP, '--server-port', '11888'])
    report = run.report
    assert 'starting the discovery server on UDP port 11888' in run.out[0]
    assert report['sites']['discovery'] == 'server'
    for side in ('master', 'slave'):
        assert report['nodes'][side]['remote']['lost'] == 0, report['nodes'][side]
    assert scan_bag(run.bag).remote_lost == {'master': 0, 'slave': 0}


def test_a_clock_offset_above_the_bound_stops_both_sites(
        hosts: Hosts, tmp_path: Path, kernels: None) -> None:
    """A bound of 0 ms: any measured offset is above it; both launchers refuse (exit 3)."""
    run = _run(hosts, tmp_path, 103, ['--peers', SLAVE_IP, '--max-clock-offset', '0'],
               ['--peers', MASTER_IP])
    assert run.codes == (3, 3), run.out
    assert 'above the bound, refusing to start' in run.out[0]
    assert 'the coordinator did not start: clock offset' in run.out[1]
    assert not run.bag.exists() or not (run.bag / 'teleop_run.json').exists()
