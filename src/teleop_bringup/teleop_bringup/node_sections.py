"""The per-node sections of the parameter file (``/master:``, ``/channel:`` ...), checked up front.

A ROS node ignores a parameter it does not declare, so a misspelled key in its own section
would be lost without a word, and a value out of range would only be refused by the node,
after the launcher had started every other one. Here every section is checked against the node
specs of :mod:`teleop_runtime.node_schema`, before any process starts: an unknown section or
key is refused naming the closest declared ones, a value out of range naming key, bound and
value. A shared scenario value (``teleop_core.schema.SCHEMA``) is refused in a node section:
it would override, for that node alone, what the LMI gate certified from ``/**``.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from teleop_core.config import SHARED_SECTION, Side, flatten
from teleop_core.errors import ConfigError
from teleop_core.schema import SCHEMA, Kind, ParamSpec
from teleop_runtime.node_schema import (
    ArmSimParams,
    ChannelParams,
    OperatorParams,
    RecorderParams,
    SideParams,
    node_params,
)

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

__all__ = ['NODE_PARAMS', 'check_node_sections', 'node_specs']

NODE_PARAMS: dict[str, tuple[type[DataclassInstance], Side | None]] = {
    'master': (SideParams, Side.MASTER),
    'slave': (SideParams, Side.SLAVE),
    'master_arm': (ArmSimParams, Side.MASTER),
    'slave_arm': (ArmSimParams, Side.SLAVE),
    'channel': (ChannelParams, None),
    'operator': (OperatorParams, None),
    'recorder': (RecorderParams, None),
}
"""Parameters of each node a run starts (teleop_bringup.plan), with its side."""


def node_specs(node: str) -> dict[str, ParamSpec]:
    """The node-only parameter specs of ``node``, by name."""
    cls, side = NODE_PARAMS[node]
    return {p.spec.name: p.spec for p in node_params(cls, side)}


def check_node_sections(path: str | Path) -> None:
    """Check every node section of the parameter file at ``path``.

    Call after :func:`teleop_core.config.load_config` has accepted the file (readable YAML
    with a ``/**`` section).

    :raises ConfigError: an unknown section or key, a shared value in a node section, or a
        value that its spec refuses; the message names section, key, bound and value.
    """
    doc = yaml.safe_load(Path(path).read_text(encoding='utf-8'))
    for section, body in doc.items():
        if section == SHARED_SECTION:
            continue
        node = _node_of(str(section))
        params = body['ros__parameters'] if isinstance(body, Mapping) else None
        if params is None:
            continue  # an empty section sets nothing
        if not isinstance(params, Mapping):
            raise ConfigError(f"section '{section}': 'ros__parameters' must be a mapping")
        specs = node_specs(node)
        for key, value in flatten(params).items():
            _check_value(section, key, value, specs)


def _node_of(section: str) -> str:
    """The node a section name addresses (``/master`` or ``master``).

    :raises ConfigError: no node of a run has that name.
    """
    node = section.removeprefix('/')
    if node not in NODE_PARAMS:
        close = difflib.get_close_matches(node, NODE_PARAMS, n=3)
        hint = f" (did you mean {', '.join(repr('/' + c) for c in close)}?)" if close else ''
        raise ConfigError(f"section '{section}' is not a node of the run{hint}; the nodes are "
                          + ', '.join('/' + n for n in NODE_PARAMS))
    return node


def _check_value(section: str, key: str, value: Any, specs: Mapping[str, ParamSpec]) -> None:
    """:raises ConfigError: ``key`` is not declared by the node, or ``value`` is refused."""
    spec = specs.get(key)
    if spec is None:
        if key in SCHEMA:
            raise ConfigError(f"section '{section}': '{key}' is a shared scenario parameter; "
                              "set it under '/**' (where the LMI gate checks it), not per node")
        close = difflib.get_close_matches(key, specs, n=3)
        hint = f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ''
        raise ConfigError(f"section '{section}': unknown parameter '{key}'{hint}")
    # A ROS double parameter refuses an integer value: the node would fail at its start.
    if spec.kind is Kind.DOUBLE and isinstance(value, int) and not isinstance(value, bool):
        raise ConfigError(f"section '{section}': parameter '{key}' must be a floating-point "
                          f'number (write {value}.0), got {value!r}')
    try:
        spec.check(value)
    except ConfigError as exc:
        raise ConfigError(f"section '{section}': {exc}") from None
