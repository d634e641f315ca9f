"""The SROS2 policy: generated from the nodes' declarations; what a running system really uses."""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest

from teleop_bringup.plan import PlanOptions, node_plan
from teleop_bringup.security import (
    FOLLOWER_NODE,
    LAUNCHER_PROBE,
    NodeAccess,
    enclave_of,
    main,
    policy_xml,
    run_access,
)
from tests.ros_harness import CONFIG, Proc, launcher_argv, probe, processes

REPO = Path(__file__).resolve().parents[2]
POLICIES = {arm: REPO / 'config' / 'sros2' / f'teleop_{arm}.policy.xml'
            for arm in ('sim', 'driver')}


def _parsed(text: str) -> dict[str, dict[str, set[str]]]:
    """Node -> {'publish'|'subscribe'|'reply'|'request': names}, read back from a policy."""
    out: dict[str, dict[str, set[str]]] = {}
    for profile in ET.fromstring(text).iter('profile'):
        rules: dict[str, set[str]] = {}
        for group in profile:
            for rule in ('publish', 'subscribe', 'reply', 'request'):
                if group.get(rule) == 'ALLOW':
                    rules.setdefault(rule, set()).update(e.text or '' for e in group)
        out[profile.get('node', '')] = rules
    return out


@pytest.mark.parametrize('arm', ['sim', 'driver'])
def test_committed_policy_is_the_generated_one(arm: str, capsys: pytest.CaptureFixture[str]
                                               ) -> None:
    """config/sros2 holds exactly what the module generates (regenerate with its command)."""
    assert main(['--arm', arm]) == 0
    assert capsys.readouterr().out == POLICIES[arm].read_text(encoding='utf-8')


@pytest.mark.parametrize('arm', ['sim', 'driver'])
def test_every_planned_node_has_an_enclave(arm: str) -> None:
    access = run_access(arm)
    planned = {n.name for n in node_plan(PlanOptions(bag='bag', arm=arm))}
    assert {enclave_of(n) for n in planned} | {enclave_of('launcher')} == set(access)


def test_the_side_topics_follow_the_arm_backend() -> None:
    """In sim mode a side publishes its joint states; in driver mode it takes them and commands."""
    sim = _parsed(policy_xml(run_access('sim')))
    driver = _parsed(policy_xml(run_access('driver')))
    assert '/master/joint_states' in sim['master']['publish']
    assert '/master/effort_controller/commands' not in sim['master']['publish']
    assert '/master/joint_states' not in driver['master']['publish']
    assert '/master/joint_states' in driver['master']['subscribe']
    assert '/master/joint_states' not in driver['master_inbox']['subscribe']
    assert '/master/effort_controller/commands' in driver['master']['publish']
    assert '/master/effort_controller/commands' in driver['master_arm']['subscribe']
    assert '/master/impedance_controller/commands' in driver['master']['publish']
    assert '/master/impedance_controller/commands' in driver['master_arm']['subscribe']
    assert '/master/impedance_controller/commands' not in sim['master']['publish']
    assert 'master_arm' not in sim


def test_the_launchers_of_two_sites_may_exchange_the_hand_over_only() -> None:
    """Coordinator and follower: each publishes its half of the hand-over, subscribes the other."""
    from teleop_bringup import site_link

    profiles = {a.node: a for a in run_access('sim')['/teleop/launcher']}
    coordinator, follower = profiles[site_link.COORDINATOR_NODE], profiles[site_link.FOLLOWER_NODE]
    mine = {site_link.PING_TOPIC, site_link.START_TOPIC}
    theirs = {site_link.HELLO_TOPIC, site_link.PONG_TOPIC, site_link.STATS_TOPIC}
    assert set(coordinator.publish) == {'/parameter_events', *mine}
    assert set(coordinator.subscribe) == theirs
    assert set(follower.publish) == {'/parameter_events', *theirs}
    assert set(follower.subscribe) == mine
    assert coordinator.request == follower.request  # each sets the start on its site's nodes


def test_unknown_arm_refused() -> None:
    with pytest.raises(ValueError, match="arm must be one of sim, driver, got 'both'"):
        run_access('both')


def test_names_are_escaped() -> None:
    text = policy_xml({'/teleop/x': [NodeAccess('a<b', ('/t&u',), (), ())]})
    assert _parsed(text) == {'a<b': {'publish': {'/t&u'}}}


def test_policy_passes_the_sros2_schema(tmp_path: Path) -> None:
    """The real SROS2 tools load the policy (skipped where sros2 is not installed)."""
    policy = pytest.importorskip('sros2.policy', reason='sros2 is not installed (not on PyPI)')
    for path in POLICIES.values():
        policy.load_policy(str(path))


def _graph(node: Any) -> dict[str, dict[str, set[str]]]:
    """Node -> what it publishes, subscribes and serves, as the graph shows it now."""
    out: dict[str, dict[str, set[str]]] = {}
    for name, ns in node.get_node_names_and_namespaces():
        out[name] = {
            'publish': {t for t, _ in node.get_publisher_names_and_types_by_node(name, ns)},
            'subscribe': {t for t, _ in node.get_subscriber_names_and_types_by_node(name, ns)},
            'reply': {s for s, _ in node.get_service_names_and_types_by_node(name, ns)}}
    return out


@pytest.mark.ros
@pytest.mark.parametrize(('arm', 'domain'), [('sim', 62), ('driver', 63)])
def test_a_running_system_uses_exactly_what_the_policy_allows(tmp_path: Path, kernels: None,
                                                               arm: str, domain: int) -> None:
    """Every node of a real run publishes, subscribes and serves exactly its policy's names."""
    allowed = _parsed(POLICIES[arm].read_text(encoding='utf-8'))
    launcher = Proc('launcher', launcher_argv(
        '--config', str(CONFIG), '--duration', '4', '--bag', str(tmp_path / 'bag'),
        '--domain-id', str(domain), '--arm', arm,
        # driver mode: low is the preset the driver certificate passes at 1 kHz
        *(['--gains', 'low'] if arm == 'driver' else [])), tmp_path / 'launcher.log')
    with probe(domain) as pr, processes([launcher], domain):
        launcher.wait_for_output('running for', 60.0)
        time.sleep(1.0)
        seen = _graph(pr.node)
        assert launcher.wait(60.0) == 0, launcher.output()
    # The launchers' own nodes are checked by the profile test above: a one-host run has no
    # follower, and its probe uses the hand-over topics only in a two-site run.
    launchers = {LAUNCHER_PROBE, FOLLOWER_NODE}
    nodes = {n for n in seen if n not in ('test_probe', *launchers)}
    assert nodes == set(allowed) - launchers
    for node in nodes:
        for rule in ('publish', 'subscribe', 'reply'):
            assert seen[node][rule] == allowed[node].get(rule, set()), (node, rule)
