"""Parameter declarations of the nodes (no DDS: descriptors, specs and the typed dataclasses)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, get_type_hints

import pytest
from rcl_interfaces.msg import ParameterType

from teleop_channel.channel_node import DELAY_UPDATE_RULE
from teleop_core.config import Side
from teleop_core.errors import ConfigError
from teleop_core.schema import SCHEMA, Kind, ParamSpec
from teleop_runtime.node_schema import (
    ArmSimParams,
    ChannelParams,
    NodeParam,
    OperatorParams,
    RecorderParams,
    SideParams,
    fill,
    node_params,
    param,
)
from teleop_runtime.parameters import descriptor

NODES: list[tuple[str, type[Any], Side | None]] = [
    ('master', SideParams, Side.MASTER), ('slave', SideParams, Side.SLAVE),
    ('master_arm', ArmSimParams, Side.MASTER), ('slave_arm', ArmSimParams, Side.SLAVE),
    ('channel', ChannelParams, None), ('operator', OperatorParams, None),
    ('recorder', RecorderParams, None),
]
ALL_NODE_PARAMS = [p for _, cls, side in NODES for p in node_params(cls, side)]

_COMMON = {'qos.reliability', 'qos.depth', 'stats_file'}
_SIDE = {'arm', 'start_time_ns', 'loop_rate', 'controller_state_rate', 'driver_prediction_lead',
         'driver_command', 'topics.joint_states', 'topics.remote_state',
         'topics.controller_state', 'topics.command', 'topics.impedance_command',
         'topics.delays', *_COMMON}
_ARM = {'start_time_ns', 'loop_rate', 'command_latency', 'command_timeout',
        'topics.joint_states', 'topics.command', 'topics.impedance_command', *_COMMON}
# The names are public: the launcher, the launch file and users set them (-p node:name:=value).
PUBLIC_NAMES = {
    'master': _SIDE | {'topics.operator_force'},
    'slave': _SIDE,
    'master_arm': _ARM | {'topics.operator_force'},
    'slave_arm': _ARM,
    'channel': {'delivery_lead', 'input_poll_period', 'delivery_threads', 'queue_limit',
                'allow_uncertified', 'start_time_ns', 'topics.master_state',
                'topics.slave_state', 'topics.to_slave', 'topics.to_master', 'topics.delays',
                *_COMMON},
    'operator': {'start_time_ns', 'publish_rate', 'frame_id', 'topics.operator_force',
                 *_COMMON},
    'recorder': {'bag', 'topics', 'types', 'custom_data', 'take_rate', 'start_time_ns',
                 *_COMMON},
}
_PYTHON_TYPE = {Kind.DOUBLE: float, Kind.INTEGER: int, Kind.STRING: str,
                Kind.STRING_ARRAY: tuple}


@pytest.mark.parametrize('spec', list(SCHEMA.values()), ids=list(SCHEMA))
def test_every_shared_parameter_gets_a_faithful_descriptor(spec: ParamSpec) -> None:
    """Type, unit and range reach the ROS descriptor; a ROS range exactly when it is closed."""
    d = descriptor(spec)
    assert d.name == spec.name
    assert d.read_only
    assert not d.additional_constraints
    assert spec.description in d.description
    if spec.unit:
        assert f'[{spec.unit}]' in d.description
    closed = (spec.low is not None and spec.high is not None and not spec.low_open
              and not spec.high_open)
    if spec.kind is Kind.DOUBLE:
        assert d.type == ParameterType.PARAMETER_DOUBLE
        assert bool(d.floating_point_range) == closed
        if closed:
            r = d.floating_point_range[0]
            assert (r.from_value, r.to_value) == (spec.low, spec.high)
            spec.check(float(r.from_value))  # the edges themselves are valid
            spec.check(float(r.to_value))
    elif spec.kind is Kind.INTEGER:
        assert d.type == ParameterType.PARAMETER_INTEGER
        assert bool(d.integer_range) == closed


def test_a_writable_delay_describes_the_certificate_it_must_pass() -> None:
    """``ros2 param describe /channel channel.forward_delay`` tells what an update must pass."""
    d = descriptor(SCHEMA['channel.forward_delay'], read_only=False,
                   constraints=DELAY_UPDATE_RULE)
    assert not d.read_only
    assert d.additional_constraints == DELAY_UPDATE_RULE
    assert 'certificate' in DELAY_UPDATE_RULE
    assert 'allow_uncertified' in DELAY_UPDATE_RULE


@pytest.mark.parametrize('param', ALL_NODE_PARAMS, ids=[p.spec.name for p in ALL_NODE_PARAMS])
def test_node_parameter_defaults_pass_their_own_spec(param: NodeParam) -> None:
    """Every default is valid, so a node runs without a section of its own."""
    assert isinstance(param, NodeParam)
    param.spec.check(param.default)


@pytest.mark.parametrize(('node', 'cls', 'side'), NODES, ids=[n for n, _, _ in NODES])
def test_each_node_declares_its_public_parameter_names(node: str, cls: type[Any],
                                                       side: Side | None) -> None:
    names = [p.spec.name for p in node_params(cls, side)]
    assert len(names) == len(set(names))
    assert set(names) == PUBLIC_NAMES[node]


def _leaves(obj: object, prefix: str = '') -> dict[str, tuple[object, object]]:
    """(value, annotation) of every parameter field of a filled dataclass, by ROS name."""
    out: dict[str, tuple[object, object]] = {}
    hints = get_type_hints(type(obj))
    for f in dataclasses.fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out |= _leaves(value, f'{prefix}{f.name}.')
        else:
            out[prefix + f.name] = (value, hints[f.name])
    return out


@pytest.mark.parametrize(('node', 'cls', 'side'), NODES, ids=[n for n, _, _ in NODES])
def test_the_dataclass_and_the_declared_parameters_agree(node: str, cls: type[Any],
                                                         side: Side | None) -> None:
    """Filled from the declared defaults, every field holds its parameter's checked value.

    A field that is not declared on this side is None; every other field is declared, once,
    with the kind of the field's type.
    """
    params = node_params(cls, side)
    values = {p.spec.name: p.spec.check(p.default) for p in params}
    leaves = _leaves(fill(cls, values))
    assert set(values) <= set(leaves)
    for name, (value, _) in leaves.items():
        if name not in values:
            assert value is None, name
    for p in params:
        value, _ = leaves[p.spec.name]
        assert isinstance(value, _PYTHON_TYPE[p.spec.kind]), (p.spec.name, value)
        expected = values[p.spec.name]
        assert value == (tuple(expected) if isinstance(expected, list) else expected)


def test_topic_defaults_are_under_the_side() -> None:
    for side in Side:
        for cls in (SideParams, ArmSimParams):
            topics = {p.spec.name: p.default for p in node_params(cls, side)
                      if p.spec.name.startswith('topics.') and 'operator' not in p.spec.name
                      and p.spec.name != 'topics.delays'}  # the channel's, shared by both
            assert topics
            assert all(str(t).startswith(f'{side.value}/') for t in topics.values()), topics


def test_only_the_start_time_is_writable_among_node_parameters() -> None:
    """Run-time changes are limited to what the nodes apply safely."""
    writable = {p.spec.name for p in ALL_NODE_PARAMS if not p.read_only}
    assert writable == {'start_time_ns'}


def test_a_field_that_is_no_parameter_is_refused() -> None:
    """Every field needs its declaration; a side-only one must be able to hold None."""
    @dataclass(frozen=True, kw_only=True)
    class Undeclared:
        rate: float

    @dataclass(frozen=True, kw_only=True)
    class SideOnlyNotOptional:
        topic: str = param('a topic', 'x', sides=(Side.MASTER,))

    @dataclass(frozen=True, kw_only=True)
    class NeedsSide:
        topic: str = param('a topic', '{side}/x')

    with pytest.raises(TypeError, match='neither'):
        node_params(Undeclared)
    with pytest.raises(TypeError, match='None'):
        node_params(SideOnlyNotOptional, Side.MASTER)
    with pytest.raises(TypeError, match='needs a side'):
        node_params(NeedsSide)
    assert [p.default for p in node_params(NeedsSide, Side.SLAVE)] == ['slave/x']


def test_string_array_spec_checks_its_elements() -> None:
    """The string-array kind accepts lists of strings only, naming the parameter otherwise."""
    spec = ParamSpec('topics', Kind.STRING_ARRAY, 'topics to record')
    assert spec.check(['a', 'b']) == ['a', 'b']
    with pytest.raises(ConfigError, match="'topics'"):
        spec.check(['a', 3])
    with pytest.raises(ConfigError, match="'topics'"):
        spec.check('a')
