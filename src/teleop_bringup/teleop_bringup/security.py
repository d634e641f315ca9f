"""SROS2 access-control policy of a run: every node, helper nodes included, with only what it needs.

The nodes are the plan's (``teleop_bringup.plan``), their topics the declared defaults of their
parameters (``teleop_bringup.node_sections.NODE_PARAMS``); which of them a node publishes and which
it subscribes is the table :data:`_DIRECTIONS`, per role and arm backend. Every node also
publishes ``/rosout`` and ``/parameter_events`` and answers its parameter services; the
batch-taking helper node ``<node>_inbox`` of a node (``teleop_runtime.inbox``) holds its
subscriptions and lives in the same process, so both are
profiles of one enclave ``/teleop/<node>``. The launcher's discovery probe (enclave
``/teleop/launcher``) calls the nodes' parameter services to hand out the common start time.

``python -m teleop_bringup.security --arm sim|driver`` prints the policy (SROS2 policy format
0.2.0); ``config/sros2/`` holds both, and a test checks that they are what this module generates
and that a running system uses exactly the topics they allow. Enforcement needs a Fast DDS built
with the security plugins, which the PyPI build is not (docs/security.md).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from xml.sax.saxutils import escape

from teleop_bringup.node_sections import NODE_PARAMS
from teleop_bringup.plan import PlanOptions, node_plan
from teleop_core.config import Side
from teleop_core.topics import DIAGNOSTICS_TOPIC
from teleop_runtime.node_schema import ARM_MODES, RecorderParams, node_params

__all__ = ['ENCLAVE_ROOT', 'NodeAccess', 'enclave_of', 'policy_xml', 'run_access']

ENCLAVE_ROOT = '/teleop'
"""Enclaves of a run: ``/teleop/<node>`` per node process, ``/teleop/launcher`` for the probe."""

PARAMETER_SERVICES = ('describe_parameters', 'get_parameter_types', 'get_parameters',
                      'get_type_description', 'list_parameters', 'set_parameters',
                      'set_parameters_atomically')
"""The services every rclpy node with parameter services offers (Jazzy)."""

LAUNCHER_PROBE = 'teleop_launch_probe'
FOLLOWER_NODE = 'teleop_launch_follower'
"""The node of the launcher of the site that does not coordinate a two-site run."""
HELLO_TOPIC = '/teleop_launch/hello'
PING_TOPIC = '/teleop_launch/clock_ping'
PONG_TOPIC = '/teleop_launch/clock_pong'
START_TOPIC = '/teleop_launch/start'
STATS_TOPIC = '/teleop_launch/site_stats'
COORDINATOR_PUBLISHES = (PING_TOPIC, START_TOPIC)
"""The hand-over of a two-site run (:mod:`teleop_bringup.site_link`): the coordinator publishes
these, and subscribes what the other site's launcher publishes."""
FOLLOWER_PUBLISHES = (HELLO_TOPIC, PONG_TOPIC, STATS_TOPIC)
"""Graph name of the launcher's discovery node (``teleop_bringup.supervise``)."""

# (role, arm) -> topic fields (published, subscribed by the node, taken by its inbox helper).
_DIRECTIONS: dict[tuple[str, str], tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]] = {
    ('side', 'sim'): (('joint_states', 'controller_state'), (),
                      ('remote_state', 'operator_force', 'delays')),
    ('side', 'driver'): (('command', 'impedance_command', 'controller_state'),
                         ('joint_states',), ('remote_state', 'operator_force', 'delays')),
    ('arm_sim', 'driver'): (('joint_states',), ('command', 'impedance_command',
                                                'operator_force'), ()),
    ('channel', 'sim'): (('to_slave', 'to_master', 'delays'), (), ('master_state', 'slave_state')),
    ('operator', 'sim'): (('operator_force',), (), ()),
}


@dataclass(frozen=True)
class NodeAccess:
    """What one node may do on the graph (absolute names)."""

    node: str
    publish: tuple[str, ...]
    subscribe: tuple[str, ...]
    reply: tuple[str, ...]
    request: tuple[str, ...] = ()


def enclave_of(node: str) -> str:
    """The SROS2 enclave of the process that runs ``node``."""
    return f'{ENCLAVE_ROOT}/{node}'


def _topics(params: type, side: Side | None) -> dict[str, str]:
    """``topics.*`` defaults of a node, as absolute names."""
    return {p.spec.name.removeprefix('topics.'): '/' + str(p.default).lstrip('/')
            for p in node_params(params, side) if p.spec.name.startswith('topics.')}


def _with_inbox(node: str, publish: Sequence[str], subscribe: Sequence[str],
                own_subscribe: Sequence[str] = ()) -> list[NodeAccess]:
    """A node and, when it takes inputs in batches, its ``<node>_inbox`` helper."""
    own = NodeAccess(node, tuple(sorted({*publish, '/rosout', '/parameter_events'})),
                     tuple(sorted(own_subscribe)),
                     tuple(f'/{node}/{s}' for s in PARAMETER_SERVICES))
    if not subscribe:
        return [own]
    inbox = f'{node}_inbox'
    return [own, NodeAccess(inbox, ('/parameter_events',), tuple(sorted(subscribe)),
                            (f'/{inbox}/get_type_description',))]


_ROLES = {'master': 'side', 'slave': 'side', 'master_arm': 'arm_sim', 'slave_arm': 'arm_sim',
          'channel': 'channel', 'operator': 'operator', 'recorder': 'recorder'}
"""The role of each node of the plan: which row of :data:`_DIRECTIONS` it follows."""


def _node_access(node: str, arm: str) -> list[NodeAccess]:
    """What ``node`` of the plan uses, from its declared parameters (``NODE_PARAMS``)."""
    role = _ROLES[node]
    if role == 'recorder':
        return _with_inbox(node, [], _recorded())
    params, side = NODE_PARAMS[node]
    topics = _topics(params, side)
    pub, own, inbox = _DIRECTIONS[(role, arm if role in ('side', 'arm_sim') else 'sim')]
    publish = [topics[k] for k in pub if k in topics]
    if role == 'side':
        publish.append('/' + DIAGNOSTICS_TOPIC)  # the side's health (teleop_runtime.diagnostics)
    return _with_inbox(node, publish, *([topics[k] for k in group if k in topics]
                                        for group in (inbox, own)))


def _recorded() -> list[str]:
    """The topics the recorder subscribes by default (absolute names)."""
    (topics,) = [p.default for p in node_params(RecorderParams) if p.spec.name == 'topics']
    assert isinstance(topics, list)
    return ['/' + str(t).lstrip('/') for t in topics]


def run_access(arm: str) -> dict[str, list[NodeAccess]]:
    """Enclave -> the access of its nodes, for a run with arm backend ``arm``.

    :raises ValueError: an unknown arm backend.
    """
    if arm not in ARM_MODES:
        raise ValueError(f"arm must be one of {', '.join(ARM_MODES)}, got {arm!r}")
    nodes = {n.name: _node_access(n.name, arm)
             for n in node_plan(PlanOptions(bag='bag', arm=arm))}
    # The probe's parameter clients open a client on each parameter service of every node.
    calls = tuple(f'/{node}/{s}' for node in sorted(nodes) for s in PARAMETER_SERVICES
                  if s != 'get_type_description')
    out = {enclave_of(name): access for name, access in nodes.items()}
    # The probe of one host is also the coordinator of a two-site run; the other site's
    # launcher runs the follower. Each sets the start time on its own site's nodes.
    out[enclave_of('launcher')] = [
        NodeAccess(name, ('/parameter_events', *sorted(ours)), tuple(sorted(theirs)),
                   (f'/{name}/get_type_description',), calls)
        for name, ours, theirs in ((LAUNCHER_PROBE, COORDINATOR_PUBLISHES, FOLLOWER_PUBLISHES),
                                   (FOLLOWER_NODE, FOLLOWER_PUBLISHES, COORDINATOR_PUBLISHES))]
    return out


def _lines(tag: str, rule: str, names: Sequence[str], item: str) -> list[str]:
    if not names:
        return []
    body = [f'            <{item}>{escape(n)}</{item}>' for n in names]
    return [f'          <{tag} {rule}="ALLOW">', *body, f'          </{tag}>']


def _profile(a: NodeAccess) -> list[str]:
    return [f'        <profile ns="/" node="{escape(a.node)}">',
            *_lines('topics', 'publish', a.publish, 'topic'),
            *_lines('topics', 'subscribe', a.subscribe, 'topic'),
            *_lines('services', 'reply', a.reply, 'service'),
            *_lines('services', 'request', a.request, 'service'),
            '        </profile>']


def policy_xml(access: dict[str, list[NodeAccess]]) -> str:
    """The SROS2 policy (format 0.2.0) of ``access``."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<!-- Generated by python -m teleop_bringup.security; do not edit. -->',
             '<policy version="0.2.0">', '  <enclaves>']
    for enclave in sorted(access):
        lines += [f'    <enclave path="{escape(enclave)}">', '      <profiles>']
        for a in access[enclave]:
            lines += _profile(a)
        lines += ['      </profiles>', '    </enclave>']
    return '\n'.join([*lines, '  </enclaves>', '</policy>', ''])


def main(argv: Sequence[str] | None = None) -> int:
    """Print the policy of a run with the given arm backend."""
    parser = argparse.ArgumentParser(prog='python -m teleop_bringup.security',
                                     description='Print the SROS2 policy of a teleop run.')
    parser.add_argument('--arm', choices=ARM_MODES, default='sim')
    args = parser.parse_args(argv)
    sys.stdout.write(policy_xml(run_access(args.arm)))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
