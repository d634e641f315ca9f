"""The launch file of teleop_bringup against teleop-launch: same nodes, parameters, environment.

``launch`` and ``launch_ros`` are not installable here, so the file runs against minimal
stand-ins that record what it asks for (the actions it builds and their arguments); what is
checked is the file's own logic (the LMI gate, the node set, the parameter files, the shared
start time, the environment of every node) and that it asks for what ``teleop-launch`` puts on
its node command lines.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import time
import types
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from itertools import pairwise
from pathlib import Path
from typing import Any

import pytest
import yaml

from teleop_bringup import steps
from teleop_bringup.cli import parse_args
from teleop_bringup.dds_env import RANGE_ENV, TRANSPORT_ENV, dds_environment
from teleop_bringup.dds_profile import PROFILE_ENV
from teleop_bringup.sites import SiteOptionError
from teleop_runtime.runner import RT_PRIORITY_ENV

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / 'config' / 'teleop.yaml'
TIMED = {'recorder', 'operator', 'master', 'slave', 'master_arm', 'slave_arm'}
"""The nodes that run the scenario clock (the channel only forwards, at stamp + delay)."""


@dataclass
class _Node:
    package: str
    executable: str
    name: str
    parameters: list[Any] = field(default_factory=list)
    ros_arguments: list[str] = field(default_factory=list)
    additional_env: dict[str, str] = field(default_factory=dict)
    output: str = 'log'
    on_exit: Any = None


def _values(node: _Node) -> dict[str, Any]:
    """The node's own values: its ``-p <node>:<key>:=<value>`` ros_arguments, read back as YAML.

    They follow the parameter file, the first of the ros_arguments (the later one wins in rcl).
    """
    assert node.ros_arguments[0] == '--params-file', node.ros_arguments
    args = node.ros_arguments[2:]
    assert args[::2] == ['-p'] * (len(args) // 2), args
    out: dict[str, Any] = {}
    for item in args[1::2]:
        scoped, _, raw = item.partition(':=')
        owner, _, key = scoped.partition(':')
        assert owner == node.name, item  # scoped to the node, above its file section
        out[key] = yaml.safe_load(raw)
    return out


@dataclass
class _Shutdown:
    reason: str = ''


@dataclass
class _Timer:
    period: float
    actions: list[Any]


@dataclass
class _Arg:
    name: str
    default_value: str = ''
    description: str = ''


@dataclass
class _Opaque:
    function: Any


@dataclass
class _Unset:
    name: str


class _Config:
    def __init__(self, name: str):
        self.name = name

    def perform(self, context: dict[str, str]) -> str:
        return context[self.name]


@pytest.fixture
def launch_file(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    """The launch file, imported against stand-ins of launch and launch_ros."""
    stubs = {
        'launch': {'LaunchDescription': list},
        'launch.actions': {'DeclareLaunchArgument': _Arg, 'OpaqueFunction': _Opaque,
                           'Shutdown': _Shutdown, 'TimerAction': _Timer,
                           'UnsetEnvironmentVariable': _Unset},
        'launch.substitutions': {'LaunchConfiguration': _Config},
        'launch_ros': {},
        'launch_ros.actions': {'Node': _Node},
    }
    for name, attrs in stubs.items():
        module = types.ModuleType(name)
        for key, value in attrs.items():
            setattr(module, key, value)
        monkeypatch.setitem(sys.modules, name, module)
    path = REPO / 'src' / 'teleop_bringup' / 'launch' / 'teleop.launch.py'
    spec = importlib.util.spec_from_file_location('teleop_launch_file', path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _entities(launch_file: types.ModuleType, monkeypatch: pytest.MonkeyPatch,
              **overrides: str) -> list[Any]:
    """What the launch file's OpaqueFunction returns for these launch arguments."""
    monkeypatch.delenv(PROFILE_ENV, raising=False)
    entities = launch_file.generate_launch_description()
    context = {e.name: e.default_value for e in entities if isinstance(e, _Arg)}
    context.update({'config': str(CONFIG), **overrides})
    (opaque,) = [e for e in entities if isinstance(e, _Opaque)]
    out: list[Any] = opaque.function(context)
    return out


def _nodes(launch_file: types.ModuleType, monkeypatch: pytest.MonkeyPatch,
           **overrides: str) -> list[_Node]:
    return [e for e in _entities(launch_file, monkeypatch, **overrides) if isinstance(e, _Node)]


def _launcher_nodes(tmp_path: Path, *argv: str) -> dict[str, dict[str, Any]]:
    """What teleop-launch would start, read back from its node command lines (no process)."""
    args = parse_args(['--config', str(CONFIG), *argv])
    prep = steps.prepare(args)
    dds = dds_environment(args.transport, prep.profile, os.environ)
    plan = steps.launcher_plan(prep, tmp_path, tmp_path / 'bag', dds)
    out = {}
    for node, proc in zip(plan, steps.node_processes(plan, args.config, tmp_path), strict=True):
        argv_ = proc.argv
        values = {}
        for flag, item in pairwise(argv_):
            if flag == '-p':
                scoped, _, raw = item.partition(':=')
                assert scoped.startswith(f'{proc.name}:'), item  # scoped to its own node
                values[scoped.partition(':')[2]] = yaml.safe_load(raw)
        out[proc.name] = {'module': argv_[argv_.index('-m') + 1],
                          'params_file': argv_[argv_.index('--params-file') + 1],
                          'values': values, 'env': node.env}
    return out


def _module(package: str, executable: str) -> str:
    """Module that ``ros2 run <package> <executable>`` runs (the console-script entry point)."""
    (ep,) = [e for e in entry_points(group='console_scripts')
             if e.name == executable and e.value.split('.')[0] == package]
    return ep.value.split(':')[0]


# The driver case runs the sampled-loop certificate (2 s): in the full suite only.
@pytest.mark.parametrize(('arm', 'gains'), [('sim', ''), pytest.param('driver', 'low',
                                                                 marks=pytest.mark.slow)])
def test_same_nodes_as_teleop_launch(launch_file: types.ModuleType,
                                     monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                     arm: str, gains: str) -> None:
    nodes = _nodes(launch_file, monkeypatch, arm=arm, gains=gains)
    launcher = _launcher_nodes(tmp_path, '--arm', arm, *(['--gains', gains] if gains else []))
    # The same nodes, and each starts the module its entry point names (what ros2 run runs).
    assert {(n.name, _module(n.package, n.executable)) for n in nodes} == \
        {(name, n['module']) for name, n in launcher.items()}
    assert {'master_arm', 'slave_arm'} <= set(launcher) if arm == 'driver' else \
        not {'master_arm', 'slave_arm'} & set(launcher)
    starts = set()
    for node in nodes:
        assert node.parameters == [], node  # everything in ros_arguments, in order (_values)
        assert node.ros_arguments[1] == str(CONFIG), node  # the one parameter file
        values = _values(node)
        if node.name in TIMED:
            starts.add(values['start_time_ns'])
        else:
            assert 'start_time_ns' not in values, node
        if node.name in ('master', 'slave'):
            assert values['arm'] == arm
        if gains:
            assert values['gains'] == gains
        # Every node at the same real-time level, with the project's Fast DDS profile.
        assert node.additional_env[RT_PRIORITY_ENV] == '10', node
        assert node.additional_env[PROFILE_ENV] == str(REPO / 'config' / 'fastdds.xml'), node
        # What teleop-launch passes on the command line, apart from what only it does: nodes
        # idle until the start time after discovery, statistics files, its own bag and source.
        ours = launcher[node.name]
        assert Path(ours['params_file']) == CONFIG
        assert node.additional_env == ours['env'], node.name
        mine = dict(ours['values'])
        if node.name in TIMED:
            assert mine.pop('start_time_ns') == -1
        assert Path(mine.pop('stats_file')) == tmp_path / f'{node.name}.json'
        if node.name == 'recorder':
            assert mine.pop('bag') == str(tmp_path / 'bag')
            values.pop('bag')
            values['custom_data'] = [c for c in values['custom_data']
                                     if not c.startswith('teleop.source=')]
            mine['custom_data'] = [c for c in mine['custom_data']
                                   if not c.startswith('teleop.source=')]
        values.pop('start_time_ns', None)
        assert values == mine, node.name
    assert len(starts) == 1  # one common scenario start
    assert starts.pop() > 0


def test_gate_refuses_uncertified_delays_unless_forced(launch_file: types.ModuleType,
                                                       monkeypatch: pytest.MonkeyPatch,
                                                       tmp_path: Path) -> None:
    slow = tmp_path / 'slow.yaml'
    slow.write_text(CONFIG.read_text().replace('forward_delay: 0.1', 'forward_delay: 1.0'))
    assert slow.read_text() != CONFIG.read_text()
    with pytest.raises(RuntimeError, match='not certified'):
        _nodes(launch_file, monkeypatch, config=str(slow))
    nodes = _nodes(launch_file, monkeypatch, config=str(slow), force='true')
    (recorder,) = [n for n in nodes if n.name == 'recorder']
    custom = _values(recorder)['custom_data']
    assert 'teleop.certified=false' in custom
    assert any(c.startswith('teleop.warning=WARNING: FORCED RUN') for c in custom)
    # A certified run carries no warning, and the bag says what started it and how.
    (recorder,) = [n for n in _nodes(launch_file, monkeypatch) if n.name == 'recorder']
    custom = _values(recorder)['custom_data']
    assert not any(c.startswith('teleop.warning') for c in custom)
    assert 'teleop.source=ros2 launch' in custom
    assert f"teleop.dds_profile={REPO / 'config' / 'fastdds.xml'}" in custom
    assert f'teleop.config={CONFIG}' in custom


def test_dds_profile_none_leaves_fast_dds_defaults(launch_file: types.ModuleType,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    entities = _entities(launch_file, monkeypatch, dds_profile='none')
    nodes = [e for e in entities if isinstance(e, _Node)]
    assert nodes
    assert all(PROFILE_ENV not in n.additional_env for n in nodes)
    # ... and a profile named in the caller's environment is unset before any node starts.
    assert entities.index(_Unset(PROFILE_ENV)) < entities.index(nodes[0])


@pytest.mark.parametrize('transport', ['default', 'UDPv4', 'SHM'])
def test_transport_as_in_teleop_launch(launch_file: types.ModuleType,
                                       monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                       transport: str) -> None:
    monkeypatch.delenv(RANGE_ENV, raising=False)
    nodes = _nodes(launch_file, monkeypatch, transport=transport)
    launcher = _launcher_nodes(tmp_path, '--diagnostics', '--transport', transport)
    for node in nodes:
        assert node.additional_env == launcher[node.name]['env'], node.name
        if transport == 'default':  # what rmw_fastrtps picks, on localhost only
            assert TRANSPORT_ENV not in node.additional_env
            assert node.additional_env[RANGE_ENV] == 'LOCALHOST'
        else:
            assert node.additional_env[TRANSPORT_ENV] == transport
            assert node.additional_env[RANGE_ENV] == 'SUBNET'


def test_unknown_transport_stops_the_launch(launch_file: types.ModuleType,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ValueError, match="transport 'DEFAULT' is not one of"):
        _nodes(launch_file, monkeypatch, transport='DEFAULT')


def test_launch_shuts_down_when_a_node_exits_or_the_scenario_ends(
        launch_file: types.ModuleType, monkeypatch: pytest.MonkeyPatch) -> None:
    """No node runs on alone: any exit shuts everything down, and so does the scenario end."""
    entities = _entities(launch_file, monkeypatch, startup='5.0', duration='12.5')
    nodes = [e for e in entities if isinstance(e, _Node)]
    assert len(nodes) == 5
    for node in nodes:
        assert isinstance(node.on_exit, _Shutdown), node.name
        assert node.name in node.on_exit.reason
    (timer,) = [e for e in entities if isinstance(e, _Timer)]
    assert [type(a) for a in timer.actions] == [_Shutdown]
    # After the scenario end (startup + duration), but not much later.
    assert 5.0 + 12.5 < timer.period <= 5.0 + 12.5 + 2.0
    values = _values(nodes[0])
    assert values['scenario.duration'] == 12.5  # the nodes run the same length


def test_the_kernels_are_loaded_before_the_start_time_is_fixed(
        launch_file: types.ModuleType, monkeypatch: pytest.MonkeyPatch) -> None:
    """As in teleop-launch: a cold compile must not eat the sides' startup time."""
    warmed: list[int] = []
    monkeypatch.setattr(launch_file, 'warm_kernels',
                        lambda config: warmed.append(time.time_ns()))
    nodes = _nodes(launch_file, monkeypatch, startup='5.0')
    assert len(warmed) == 1
    starts = {_values(n)['start_time_ns'] for n in nodes if 'start_time_ns' in _values(n)}
    (start,) = starts
    assert start >= warmed[0] + 5_000_000_000


@pytest.mark.ros
def test_node_scoped_arguments_beat_the_file_section_and_a_wildcard_dict_does_not(
        tmp_path: Path) -> None:
    """What rcl does with the ways a launch file can pass a value (real rclpy).

    launch_ros writes a ``parameters`` dict under ``/**``: it loses against the node's own
    section of the parameter file (``/slave: arm: sim``). A ``-p slave:arm:=driver`` wins when
    it comes after the file, not before (launch_ros puts ``parameters`` files after the
    ros_arguments). The launch file passes the file, then the values, as ros_arguments.
    """
    import rclpy
    from rclpy.context import Context

    wildcard = tmp_path / 'wildcard.yaml'
    wildcard.write_text("/**:\n  ros__parameters:\n    arm: driver\n")

    def arm(*extra: str, before: tuple[str, ...] = ()) -> str:
        ctx = Context()
        rclpy.init(context=ctx, domain_id=88,
                   args=['--ros-args', *before, '--params-file', str(CONFIG), *extra])
        try:
            node = rclpy.create_node('slave', context=ctx, start_parameter_services=False,
                                     enable_rosout=False)
            value = str(node.declare_parameter('arm', 'unset').value)
            node.destroy_node()
            return value
        finally:
            rclpy.shutdown(context=ctx)

    assert arm() == 'sim'  # the file's /slave section
    assert arm('--params-file', str(wildcard)) == 'sim'  # the /** dict loses
    assert arm('-p', 'slave:arm:=driver') == 'driver'
    assert arm(before=('-p', 'slave:arm:=driver')) == 'sim'  # before the file: the file wins


@pytest.mark.parametrize(('site', 'channel_at'), [('master', 'master'), ('slave', 'master'),
                                                  ('slave', 'slave')])
def test_a_site_starts_the_nodes_teleop_launch_starts_there(
        launch_file: types.ModuleType, monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
        site: str, channel_at: str) -> None:
    """site:= selects with the plan of teleop-launch --site (recorder at the master site)."""
    coordinator = ['--coordinator'] if site == 'master' else []
    launcher = _launcher_nodes(tmp_path, '--site', site, '--channel-at', channel_at,
                               *coordinator)
    nodes = _nodes(launch_file, monkeypatch, site=site, channel_at=channel_at,
                   peers='10.0.0.9', start_time_ns='1700000000000000000')
    assert {n.name for n in nodes} == set(launcher)
    assert ('channel' in launcher) == (channel_at == site)
    assert ('recorder' in launcher) == (site == 'master')
    for node in nodes:
        # Subnet discovery with the static peer, and the one start time both hosts were given.
        assert node.additional_env[RANGE_ENV] == 'SUBNET', node
        assert node.additional_env['ROS_STATIC_PEERS'] == '10.0.0.9', node
        if node.name in TIMED:
            assert _values(node)['start_time_ns'] == 1700000000000000000


def test_a_site_with_localhost_discovery_stops_the_launch(
        launch_file: types.ModuleType, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(SiteOptionError, match='cannot reach the other site'):
        _nodes(launch_file, monkeypatch, site='slave', discovery='localhost')
    assert _nodes(launch_file, monkeypatch, site='slave', discovery='subnet')
