"""Parameter declarations of the nodes (no DDS: descriptors and specs only)."""

from __future__ import annotations

import pytest
from rcl_interfaces.msg import ParameterType

from teleop_core.config import Side
from teleop_core.errors import ConfigError
from teleop_core.schema import SCHEMA, Kind, ParamSpec
from teleop_runtime.node_schema import (
    arm_sim_params,
    channel_params,
    operator_params,
    recorder_params,
    side_params,
)
from teleop_runtime.parameters import descriptor

ALL_NODE_PARAMS = [*side_params(Side.MASTER), *side_params(Side.SLAVE),
                   *arm_sim_params(Side.MASTER), *arm_sim_params(Side.SLAVE),
                   *channel_params(), *operator_params(), *recorder_params()]


@pytest.mark.parametrize('spec', list(SCHEMA.values()), ids=list(SCHEMA))
def test_every_shared_parameter_gets_a_faithful_descriptor(spec: ParamSpec) -> None:
    """Type, unit and range reach the ROS descriptor; a ROS range exactly when it is closed."""
    d = descriptor(spec)
    assert d.name == spec.name
    assert d.read_only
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


@pytest.mark.parametrize('param', ALL_NODE_PARAMS, ids=[p.spec.name for p in ALL_NODE_PARAMS])
def test_node_parameter_defaults_pass_their_own_spec(param: object) -> None:
    """Every default is valid, so a node runs without a section of its own."""
    from teleop_runtime.node_schema import NodeParam

    assert isinstance(param, NodeParam)
    param.spec.check(param.default)


def test_only_the_start_time_is_writable_among_node_parameters() -> None:
    """Run-time changes are limited to what the nodes apply safely."""
    writable = {p.spec.name for p in ALL_NODE_PARAMS if not p.read_only}
    assert writable == {'start_time_ns'}


def test_string_array_spec_checks_its_elements() -> None:
    """The string-array kind accepts lists of strings only, naming the parameter otherwise."""
    spec = ParamSpec('topics', Kind.STRING_ARRAY, 'topics to record')
    assert spec.check(['a', 'b']) == ['a', 'b']
    with pytest.raises(ConfigError, match="'topics'"):
        spec.check(['a', 3])
    with pytest.raises(ConfigError, match="'topics'"):
        spec.check('a')
