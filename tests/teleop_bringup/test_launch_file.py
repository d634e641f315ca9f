"""The launch file of teleop_bringup against teleop-launch: same nodes, parameters, environment.

``launch`` and ``launch_ros`` are not installable here, so the file runs against minimal
stand-ins that record what it asks for (the actions it builds and their arguments); what is
checked is the file's own logic: the LMI gate, the node set, the parameter files, the shared
start time and the environment of every node.
"""

from __future__ import annotations

import importlib.util
import sys
import types
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import pytest

from teleop_bringup.dds_profile import PROFILE_ENV
from teleop_bringup.launcher import TIMED_NODES, _parser, node_plan
from teleop_runtime.runner import RT_PRIORITY_ENV

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / 'config' / 'teleop.yaml'


@dataclass
class _Node:
    package: str
    executable: str
    name: str
    parameters: list[Any] = field(default_factory=list)
    additional_env: dict[str, str] = field(default_factory=dict)
    output: str = 'log'


@dataclass
class _Arg:
    name: str
    default_value: str = ''
    description: str = ''


@dataclass
class _Opaque:
    function: Any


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
        'launch.actions': {'DeclareLaunchArgument': _Arg, 'OpaqueFunction': _Opaque},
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


def _nodes(launch_file: types.ModuleType, monkeypatch: pytest.MonkeyPatch,
           **overrides: str) -> list[_Node]:
    monkeypatch.delenv(PROFILE_ENV, raising=False)
    entities = launch_file.generate_launch_description()
    context = {e.name: e.default_value for e in entities if isinstance(e, _Arg)}
    context.update({'config': str(CONFIG), **overrides})
    (opaque,) = [e for e in entities if isinstance(e, _Opaque)]
    nodes: list[_Node] = opaque.function(context)
    return nodes


def _module(package: str, executable: str) -> str:
    """Module that ``ros2 run <package> <executable>`` runs (the console-script entry point)."""
    (ep,) = [e for e in entry_points(group='console_scripts')
             if e.name == executable and e.value.split('.')[0] == package]
    return ep.value.split(':')[0]


@pytest.mark.parametrize('arm', ['sim', 'driver'])
def test_same_nodes_as_teleop_launch(launch_file: types.ModuleType,
                                     monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                     arm: str) -> None:
    nodes = _nodes(launch_file, monkeypatch, arm=arm)
    args = _parser().parse_args(['--config', str(CONFIG), '--arm', arm])
    plan = node_plan(args, str(CONFIG), tmp_path, tmp_path / 'bag', [])
    assert {(n.name, _module(n.package, n.executable)) for n in nodes} == \
        {(p.name, p.module) for p in plan}
    starts = set()
    for node in nodes:
        assert node.parameters[0] == str(CONFIG), node  # the one parameter file
        values = {k: v for p in node.parameters[1:] for k, v in p.items()}
        if node.name in TIMED_NODES:
            starts.add(values['start_time_ns'])
        else:
            assert 'start_time_ns' not in values, node
        if node.name in ('master', 'slave'):
            assert values['arm'] == arm
        # Every node at the same real-time level, with the project's Fast DDS profile.
        assert node.additional_env[RT_PRIORITY_ENV] == '10', node
        assert node.additional_env[PROFILE_ENV] == str(REPO / 'config' / 'fastdds.xml'), node
    assert len(starts) == 1  # one common scenario start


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
    custom = recorder.parameters[-1]['custom_data']
    assert 'teleop.certified=false' in custom
    assert any(c.startswith('teleop.warning=WARNING: FORCED RUN') for c in custom)
    # A certified run carries no warning, and the bag says what started it and how.
    (recorder,) = [n for n in _nodes(launch_file, monkeypatch) if n.name == 'recorder']
    custom = next(p for p in recorder.parameters if isinstance(p, dict) and 'custom_data' in p)[
        'custom_data']
    assert not any(c.startswith('teleop.warning') for c in custom)
    assert 'teleop.source=ros2 launch' in custom
    assert f"teleop.dds_profile={REPO / 'config' / 'fastdds.xml'}" in custom
    assert f'teleop.config={CONFIG}' in custom


def test_dds_profile_none_leaves_fast_dds_defaults(launch_file: types.ModuleType,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    nodes = _nodes(launch_file, monkeypatch, dds_profile='none')
    assert all(PROFILE_ENV not in n.additional_env for n in nodes)
