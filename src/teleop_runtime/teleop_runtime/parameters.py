"""Declaring the parameters on an rclpy node, and the node's scenario start time.

Every shared scenario parameter of ``teleop_core.schema.SCHEMA`` and every node-only parameter of
:mod:`teleop_runtime.node_schema` becomes a ROS parameter with a ``ParameterDescriptor`` (its
description, unit and range, and a ``FloatingPointRange``/``IntegerRange`` when the range is closed
and finite). Values are checked again with :meth:`ParamSpec.check`, which also handles the open
bounds a ROS range cannot express.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from teleop_core.config import Side, TeleopConfig, build_config
from teleop_core.errors import ConfigError
from teleop_core.schema import SCHEMA, Kind, ParamSpec, ParamValue
from teleop_runtime.errors import NodeConfigError
from teleop_runtime.node_log import log
from teleop_runtime.node_schema import NodeParam, P, all_node_param_names, fill, node_params

__all__ = ['StartTime', 'declare_params', 'declare_scenario', 'descriptor', 'refuse_unknown',
           'validate_updates']

_ROS_TYPE = {
    Kind.DOUBLE: (ParameterType.PARAMETER_DOUBLE, Parameter.Type.DOUBLE),
    Kind.INTEGER: (ParameterType.PARAMETER_INTEGER, Parameter.Type.INTEGER),
    Kind.STRING: (ParameterType.PARAMETER_STRING, Parameter.Type.STRING),
    Kind.DOUBLE_ARRAY: (ParameterType.PARAMETER_DOUBLE_ARRAY, Parameter.Type.DOUBLE_ARRAY),
    Kind.STRING_ARRAY: (ParameterType.PARAMETER_STRING_ARRAY, Parameter.Type.STRING_ARRAY),
}


def descriptor(spec: ParamSpec, *, read_only: bool = True, constraints: str = ''
               ) -> ParameterDescriptor:
    """Build the ROS descriptor of ``spec``: type, description with unit and range, range.

    :param constraints: what else a value must satisfy (``additional_constraints``, shown by
        ``ros2 param describe``), e.g. the certificate a run-time delay update must pass.
    """
    text = spec.description
    if spec.unit:
        text += f' [{spec.unit}]'
    if spec.low is not None or spec.high is not None:
        text += f'; range {spec.bounds_text()}'
    if spec.choices:
        text += f"; one of {', '.join(spec.choices)}"
    d = ParameterDescriptor(name=spec.name, type=_ROS_TYPE[spec.kind][0], description=text,
                            read_only=read_only, additional_constraints=constraints)
    closed = (spec.low is not None and spec.high is not None
              and not spec.low_open and not spec.high_open)
    if closed and spec.low is not None and spec.high is not None:
        if spec.kind is Kind.DOUBLE:
            d.floating_point_range = [FloatingPointRange(
                from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
        elif spec.kind is Kind.INTEGER:
            d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                            step=0)]
    return d


def _declare(node: Node, name: str, value: Any, desc: ParameterDescriptor) -> None:
    try:
        node.declare_parameter(name, value, desc)
    except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
        msg = f"parameter '{name}' refused: {exc} (expected {desc.description})"
        raise NodeConfigError(msg) from exc


def _value(node: Node, name: str) -> Any:
    return node.get_parameter(name).value


def declare_scenario(node: Node, *, writable: Iterable[str] = (),
                     constraints: Mapping[str, str] | None = None) -> TeleopConfig:
    """Declare every shared scenario parameter on ``node`` and build the validated config.

    The values come from the parameter overrides (``--params-file config/teleop.yaml``, ``-p``).

    :param writable: names that may change at run time (all others are read-only).
    :param constraints: by name, what a run-time update must also pass (see :func:`descriptor`).
    :raises ConfigError: a value is missing or invalid; the message names the key.
    """
    writable = set(writable)
    constraints = constraints or {}
    for name, spec in SCHEMA.items():
        _declare(node, name, _ROS_TYPE[spec.kind][1],
                 descriptor(spec, read_only=name not in writable,
                            constraints=constraints.get(name, '')))
    raw = {}
    for name in SCHEMA:
        value = _value(node, name)
        if value is not None:
            raw[name] = list(value) if isinstance(value, (list, tuple)) else value
    return build_config(raw, source=f'parameters of node {node.get_fully_qualified_name()}')


def declare_params(node: Node, cls: type[P], side: Side | None = None) -> P:
    """Declare the node-only parameters ``cls`` on ``node``; return them filled and checked.

    :param side: the node's side, for a node that has one (``{side}`` defaults, side-only
        parameters).
    The node's parameters are then complete: a value given for a name it did not declare is
    refused (:func:`refuse_unknown`).

    :raises NodeConfigError: a value is invalid, or given for an undeclared name; the message
        names the key (and, for a misspelling, the closest declared names).
    """
    params = fill(cls, _declare_checked(node, node_params(cls, side)))
    refuse_unknown(node)
    return params


def refuse_unknown(node: Node) -> None:
    """Refuse a value given to ``node`` for a name it never declared (a misspelling).

    Such a value (its own parameter file section, ``-p``) would otherwise be ignored silently.

    The shared scenario names (the ``/**`` section) are not a node's own, whether it declares
    them or not; nor are the names of the other teleop nodes' parameters, which a launcher may
    give every node alike (``start_time_ns``): a misspelling is none of these.

    :raises NodeConfigError: naming the key and the closest declared names.
    """
    # rclpy keeps every override it was given, declared or not (no public accessor).
    given: dict[str, Any] = getattr(node, '_parameter_overrides', {})
    declared = set(node._parameters)  # the same: no public list of the declared names
    unknown = sorted(set(given) - declared - set(SCHEMA) - all_node_param_names())
    if not unknown:
        return
    hints = []
    for key in unknown:
        close = difflib.get_close_matches(key, sorted(declared), n=3, cutoff=0.6)
        hints.append(f"'{key}'" + (f" (did you mean {', '.join(map(repr, close))}?)"
                                   if close else ''))
    raise NodeConfigError(f'unknown parameter{"s" if len(unknown) > 1 else ""} of node '
                          f'{node.get_fully_qualified_name()}: {"; ".join(hints)}')


def _declare_checked(node: Node, params: Sequence[NodeParam]) -> dict[str, ParamValue]:
    """Declare ``params`` with their defaults and return their checked values."""
    out: dict[str, ParamValue] = {}
    for p in params:
        _declare(node, p.spec.name, p.default, descriptor(p.spec, read_only=p.read_only))
        value = _value(node, p.spec.name)
        if isinstance(value, (list, tuple)):
            value = list(value)
        try:
            out[p.spec.name] = p.spec.check(value)
        except ConfigError as exc:
            raise NodeConfigError(str(exc)) from exc
    return out


def validate_updates(parameters: Sequence[Parameter], specs: dict[str, ParamSpec]
                     ) -> SetParametersResult:
    """On-set callback body: accept only values that pass their spec, with a reason otherwise."""
    for param in parameters:
        spec = specs.get(param.name)
        if spec is None:
            continue
        try:
            spec.check(param.value)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
    return SetParametersResult(successful=True)


class StartTime:
    """The scenario start (t = 0, ROS time in ns) of a node, shared by all nodes of a run.

    Fixed by ``start_time_ns`` at launch, or, when that is -1, set once at run time through a
    parameter update (logged); until then :attr:`ns` is far in the future and the node idles.
    """

    UNSET_NS = 2**62

    def __init__(self, node: Node, value: int):
        self._node = node
        if value > 0:
            self.ns = value
        elif value == 0:
            self.ns = int(node.get_clock().now().nanoseconds)
        else:
            self.ns = self.UNSET_NS
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    @property
    def is_set(self) -> bool:
        """Whether the start time is known."""
        return self.ns != self.UNSET_NS

    def _validate(self, parameters: Sequence[Parameter]) -> SetParametersResult:
        for param in parameters:
            if param.name != 'start_time_ns':
                continue
            if self.is_set:
                return SetParametersResult(
                    successful=False, reason='start_time_ns is already set (it can be set once, '
                    'and only when the node was started with start_time_ns = -1)')
            if not isinstance(param.value, int) or param.value <= 0:
                return SetParametersResult(
                    successful=False, reason=f'start_time_ns must be a positive ROS time in ns, '
                    f'got {param.value!r}')
        return SetParametersResult(successful=True)

    def _apply(self, parameters: Sequence[Parameter]) -> None:
        for param in parameters:
            if param.name == 'start_time_ns':
                self.ns = int(param.value)
                lead = (self.ns - int(self._node.get_clock().now().nanoseconds)) * 1e-9
                log(self._node).info(f'parameter update: start_time_ns set, scenario '
                                             f'starts in {lead:.3f} s')
