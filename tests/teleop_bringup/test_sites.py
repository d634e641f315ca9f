"""Sites of a run: option combinations, the node plan of each site, the discovery variables."""

from __future__ import annotations

import pytest

from teleop_bringup import cli
from teleop_bringup.dds_env import (
    PEERS_ENV,
    RANGE_ENV,
    SERVER_ENV,
    SUPER_CLIENT_ENV,
    Discovery,
    DiscoveryError,
    dds_environment,
)
from teleop_bringup.plan import PlanError, PlanOptions, node_plan
from teleop_bringup.sites import (
    DEFAULT_CHANNEL_AT,
    SITES,
    SiteOptionError,
    SiteRun,
    parse_peers,
    site_domain,
    site_of,
)

BASE = ['--config', 'c.yaml']


def _refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as done:
        cli.parse_args([*BASE, *argv])
    assert done.value.code == 2
    return capsys.readouterr().err


@pytest.mark.parametrize(('argv', 'says'), [
    (['--site', 'master', '--discovery', 'localhost'], 'cannot reach the other site'),
    (['--site', 'all', '--coordinator'], '--coordinator is for --site master|slave'),
    (['--peers', 'h1'], '--peers needs --discovery subnet or server'),
    (['--site', 'all', '--max-clock-offset', '2'], 'are for two sites'),
    (['--site', 'slave', '--allow-clock-offset'], 'belong to the coordinator'),
    (['--site', 'slave', '--discovery', 'server'], 'needs --peers HOST'),
    (['--site', 'slave', '--discovery', 'server', '--peers', 'a,b'], 'needs --peers HOST'),
    (['--site', 'master', '--coordinator', '--discovery', 'server', '--peers', 'a'],
     'the coordinator runs the server itself'),
    (['--site', 'slave', '--peers', 'a b'], "'a b' is not a host name"),
    (['--site', 'slave', '--peers', 'a,,b'], "'' is not a host name"),
    (['--site', 'slave', '--bag', 'b'], '--bag belongs to the coordinator'),
    (['--site', 'slave', '--force'], '--force belongs to the coordinator'),
    (['--site', 'master', '--coordinator', '--max-clock-offset', '-1'], 'must be >= 0'),
    (['--site', 'master', '--domain-id', '300'], 'domain id 300 is out of range'),
    (['--server-port', '0'], '--server-port 0 must be > 0'),
    (['--site', 'both'], "invalid choice: 'both'"),
    (['--site', 'master', '--channel-at', 'all'], "invalid choice: 'all'"),
])
def test_combinations_that_cannot_work_are_refused_with_what_to_do(
        argv: list[str], says: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert says in _refused(argv, capsys)


def test_defaults_one_host_localhost_a_site_subnet() -> None:
    one = cli.parse_args(BASE)
    assert (one.site, one.discovery, one.discovery_explicit) == ('all', 'localhost', False)
    assert one.domain_id is None  # a random one, picked at the start
    site = cli.parse_args([*BASE, '--site', 'slave', '--peers', '10.0.0.1,h2'])
    assert (site.discovery, site.peers, site.channel_at) == ('subnet', ('10.0.0.1', 'h2'),
                                                             DEFAULT_CHANNEL_AT)
    assert site.max_clock_offset == 5.0
    # The other side of each boundary: what the refusals above refuse, one step away, passes.
    cli.parse_args([*BASE, '--site', 'master', '--discovery', 'subnet'])
    cli.parse_args([*BASE, '--site', 'slave', '--discovery', 'server', '--peers', 'h'])
    cli.parse_args([*BASE, '--site', 'master', '--coordinator', '--discovery', 'server',
                    '--max-clock-offset', '0', '--allow-clock-offset', '--bag', 'b'])
    cli.parse_args([*BASE, '--site', 'master', '--domain-id', '232'])


def test_a_site_takes_the_domain_from_the_environment_else_the_ros_default() -> None:
    assert site_domain(None, {'ROS_DOMAIN_ID': '7'}, 'master', 99) == 7
    assert site_domain(None, {}, 'slave', 99) == 0
    assert site_domain(3, {'ROS_DOMAIN_ID': '7'}, 'slave', 99) == 3
    assert site_domain(None, {'ROS_DOMAIN_ID': '7'}, 'all', 99) == 99  # isolated, random
    with pytest.raises(SiteOptionError, match="'x' is not a number"):
        site_domain(None, {'ROS_DOMAIN_ID': 'x'}, 'master', 0)
    with pytest.raises(SiteOptionError, match='out of range'):
        site_domain(-1, {}, 'master', 0)


def _names(**options: str) -> set[str]:
    return {n.name for n in node_plan(PlanOptions(bag='b', arm='driver', **options))}


@pytest.mark.parametrize('channel_at', SITES)
@pytest.mark.parametrize('recorder_at', SITES)
def test_the_two_sites_split_the_plan_without_overlap(channel_at: str, recorder_at: str) -> None:
    every = _names()
    master = _names(site='master', channel_at=channel_at, recorder_at=recorder_at)
    slave = _names(site='slave', channel_at=channel_at, recorder_at=recorder_at)
    assert master | slave == every
    assert not master & slave
    assert {'master', 'operator', 'master_arm'} <= master
    assert {'slave', 'slave_arm'} <= slave
    assert 'channel' in (master if channel_at == 'master' else slave)
    assert 'recorder' in (master if recorder_at == 'master' else slave)
    for name in every:
        assert name in (master if site_of(name, channel_at, recorder_at) == 'master' else slave)


def test_unknown_sites_are_refused_by_the_plan() -> None:
    for key in ('site', 'channel_at', 'recorder_at'):
        with pytest.raises(PlanError, match=f"{key} 'moon'"):
            node_plan(PlanOptions(bag='b', **{key: 'moon'}))  # type: ignore[arg-type]


def test_the_recorder_runs_at_the_coordinating_site() -> None:
    assert SiteRun('master', coordinator=True).recorder_at == 'master'
    assert SiteRun('slave', coordinator=False).recorder_at == 'master'
    assert SiteRun('slave', coordinator=True).recorder_at == 'slave'
    assert not SiteRun().split
    assert SiteRun('slave').split


def test_peers_are_host_names_or_addresses() -> None:
    assert parse_peers(None) == ()
    assert parse_peers('10.1.2.3, host-b.lab') == ('10.1.2.3', 'host-b.lab')
    with pytest.raises(SiteOptionError, match="'a;b'"):
        parse_peers('a;b')  # the ROS list separator is not accepted inside a name


def test_subnet_sets_static_peers_and_keeps_the_callers_without_peers() -> None:
    env = {PEERS_ENV: 'old', SERVER_ENV: 'srv:1'}
    dds = dds_environment('default', None, env, Discovery('subnet', ('a', 'b'), True))
    assert dds.values[RANGE_ENV] == 'SUBNET'
    assert dds.values[PEERS_ENV] == 'a;b'  # the option beats the environment
    assert SERVER_ENV in dds.unset  # a stale server would make every node its client
    assert any(SERVER_ENV in note for note in dds.notes)
    kept = dds_environment('default', None, env, Discovery('subnet', (), True))
    assert kept.values[PEERS_ENV] == 'old'  # documented ROS variable, no option: kept
    assert PEERS_ENV not in dds_environment('default', None, {}, Discovery('subnet')).values


def test_localhost_removes_what_would_reach_other_hosts() -> None:
    env = {PEERS_ENV: 'a', SERVER_ENV: 's:1', SUPER_CLIENT_ENV: 'TRUE', RANGE_ENV: 'SUBNET'}
    implicit = dds_environment('default', None, env, Discovery('localhost'))
    assert implicit.values[RANGE_ENV] == 'SUBNET'  # not chosen: the caller's range is kept
    assert {PEERS_ENV, SERVER_ENV, SUPER_CLIENT_ENV} <= set(implicit.unset)
    chosen = dds_environment('default', None, env, Discovery('localhost', explicit=True))
    assert chosen.values[RANGE_ENV] == 'LOCALHOST'


def test_server_sets_the_server_and_removes_static_peers() -> None:
    dds = dds_environment('default', None, {PEERS_ENV: 'a'},
                          Discovery('server', ('10.0.0.1:11811',), True))
    assert dds.values[SERVER_ENV] == '10.0.0.1:11811'
    assert dds.values[RANGE_ENV] == 'SUBNET'  # LOCALHOST would cut the nodes off the server
    assert PEERS_ENV in dds.unset
    assert SUPER_CLIENT_ENV in dds.unset  # the nodes stay plain clients
    with pytest.raises(DiscoveryError, match="'mdns'"):
        dds_environment('default', None, {}, Discovery('mdns'))
