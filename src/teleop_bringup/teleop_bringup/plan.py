"""The node plan of a run: which nodes, with which parameters and environment, in which order.

Built once, by :func:`node_plan`, for both ways of starting the system: ``teleop-launch`` turns
each entry into ``python -m <module> --ros-args --params-file CONFIG -p <node>:<key>:=<value>``
(:func:`ros_args`), the launch file into a ``launch_ros.actions.Node`` with
``parameters=[CONFIG, entry.parameters]`` and ``additional_env=entry.env``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

from teleop_bringup.sites import DEFAULT_CHANNEL_AT, SITE_ALL, SITE_CHOICES, SITES, site_of
from teleop_core.schema import ParamValue
from teleop_runtime.node_schema import ARM_MODES, START_UNSET
from teleop_runtime.runner import RT_PRIORITY_ENV

__all__ = ['RECORDER', 'PlanError', 'PlanOptions', 'PlannedNode', 'node_plan', 'ros_args',
           'stop_order']


_T = TypeVar('_T')

RECORDER = 'recorder'
"""Name of the recorder node: started first, stopped last."""


class PlanError(ValueError):
    """A plan option is out of its range (an unknown arm backend)."""


@dataclass(frozen=True)
class PlannedNode:
    """One node of a run."""

    name: str
    """Node name (graph name, parameter-file section, statistics and log file name)."""
    package: str
    executable: str
    """Console script of ``package`` (what ``ros2 run`` and the launch file start)."""
    module: str
    """Module of that entry point (what ``teleop-launch`` runs as ``python -m``)."""
    parameters: dict[str, ParamValue]
    """Values on top of the parameter file."""
    env: dict[str, str]
    """Variables on top of the inherited environment."""
    timed: bool
    """Whether it runs the scenario clock and so gets the common ``start_time_ns``."""


@dataclass(frozen=True)
class _Role:
    name: str
    package: str
    executable: str
    module: str
    timed: bool = True
    driver_only: bool = False


_ROLES = (  # start order: the recorder first, so that it sees every topic from its start
    _Role(RECORDER, 'teleop_recorder', 'recorder', 'teleop_recorder.recorder'),
    _Role('channel', 'teleop_channel', 'channel', 'teleop_channel.channel_node', timed=False),
    _Role('master_arm', 'teleop_master', 'arm_sim', 'teleop_master.arm_sim', driver_only=True),
    _Role('slave_arm', 'teleop_slave', 'arm_sim', 'teleop_slave.arm_sim', driver_only=True),
    _Role('slave', 'teleop_slave', 'slave', 'teleop_slave.slave'),
    _Role('master', 'teleop_master', 'master', 'teleop_master.master'),
    _Role('operator', 'teleop_master', 'operator', 'teleop_master.operator_node'),
)


@dataclass(frozen=True)
class PlanOptions:
    """What the plan depends on."""

    bag: str
    """Directory of the new bag (the recorder's)."""
    custom_data: Sequence[str] = ()
    """``key=value`` entries of the bag's custom_data."""
    arm: str = 'sim'
    """Arm backend of the sides; 'driver' adds one arm_sim node per side."""
    gains: str | None = None
    duration: float | None = None
    overrides: Mapping[str, ParamValue] = field(default_factory=dict)
    """Further scenario values (``--set``)."""
    arm_latency: float = 0.0
    """Extra command latency of the arm_sim nodes, s."""
    start_time_ns: int = START_UNSET
    """The timed nodes' start; -1: set once after discovery (what teleop-launch does)."""
    stats_dir: Path | None = None
    """Each node writes ``<name>.json`` here at shutdown (None: no statistics file)."""
    realtime_priority: int = 10
    """SCHED_RR priority of every node process (0: normal scheduling)."""
    env: Mapping[str, str] = field(default_factory=dict)
    """DDS variables of every node (:func:`teleop_bringup.dds_env.dds_environment`)."""
    site: str = SITE_ALL
    """Which nodes: every one ('all'), or those of the 'master' or the 'slave' site."""
    channel_at: str = DEFAULT_CHANNEL_AT
    """Site of the channel."""
    recorder_at: str = 'master'
    """Site of the recorder (the coordinating one)."""


def node_plan(options: PlanOptions) -> list[PlannedNode]:
    """The nodes of a run in start order (:func:`stop_order` reverses it).

    :raises PlanError: unknown arm backend or site.
    """
    _check_choice('arm', options.arm, ARM_MODES)
    _check_choice('site', options.site, SITE_CHOICES)
    _check_choice('channel_at', options.channel_at, SITES)
    _check_choice('recorder_at', options.recorder_at, SITES)
    env = {**options.env, **_priority_env(options.realtime_priority)}
    return [PlannedNode(role.name, role.package, role.executable, role.module,
                        _parameters(role, options), dict(env), role.timed)
            for role in _ROLES if _selected(role, options)]


def _check_choice(what: str, value: str, choices: Sequence[str]) -> None:
    """:raises PlanError: ``value`` is not one of ``choices``."""
    if value not in choices:
        raise PlanError(f"{what} {value!r} is not one of {', '.join(choices)}")


def _selected(role: _Role, options: PlanOptions) -> bool:
    """Whether the run of ``options`` starts ``role`` (its arm backend, its site)."""
    if role.driver_only and options.arm != 'driver':
        return False
    return options.site == SITE_ALL or \
        site_of(role.name, options.channel_at, options.recorder_at) == options.site


def _parameters(role: _Role, options: PlanOptions) -> dict[str, ParamValue]:
    """Every node gets the scenario values; the rest depends on its role."""
    out: dict[str, ParamValue] = {}
    if options.gains:
        out['gains'] = options.gains
    if options.duration is not None:
        out['scenario.duration'] = float(options.duration)
    out.update(options.overrides)
    if role.timed:
        out['start_time_ns'] = options.start_time_ns
    if role.name == RECORDER:
        out['bag'] = options.bag
        # An empty list has no parameter type: [''] is the recorder's "nothing".
        out['custom_data'] = list(options.custom_data) or ['']
    elif role.executable == 'arm_sim':
        out['command_latency'] = float(options.arm_latency)
    elif role.name in ('master', 'slave'):
        out['arm'] = options.arm
    if options.stats_dir is not None:
        out['stats_file'] = str(options.stats_dir / f'{role.name}.json')
    return out


def _priority_env(prio: int) -> dict[str, str]:
    """Scheduling of a node process: SCHED_RR at ``prio``, every node alike.

    All at one level: a priority difference between DDS participants delayed their endpoint
    matching by 0.5-2 s here (the recorder one level below missed up to 1.2 s of the start of a
    topic), and a lower-priority writer on the shared-memory transport can hold a port lock that
    real-time threads then wait on.
    """
    return {RT_PRIORITY_ENV: str(min(99, prio))} if prio > 0 else {}


def ros_args(node: PlannedNode, params_file: str | Path) -> list[str]:
    """``--ros-args --params-file FILE -p <node>:<key>:=<value> ...`` of ``node``.

    Every value is scoped to the node (``<node>:<key>``): a plain ``-p key:=value`` applies to
    all nodes and loses against a node's own section of the parameter file. Values are written
    as JSON, which the ROS argument parser reads as YAML with the same value and type.
    """
    return ['--ros-args', '--params-file', str(params_file), *param_args(node)]


def param_args(node: PlannedNode) -> list[str]:
    """``-p <node>:<key>:=<value> ...``: the node's values, above its parameter-file section.

    They must come after the parameter file: rcl lets the later one win. The launch file passes
    both as the Node's ``ros_arguments``, in that order: launch_ros would put a ``parameters``
    file after them, and writes a ``parameters`` dict under ``/**``, which the node's own section
    of the file beats (an ``arm: sim`` there beat ``arm:=driver``).
    """
    out: list[str] = []
    for key, value in node.parameters.items():
        out += ['-p', f'{node.name}:{key}:={json.dumps(value)}']
    return out


def stop_order(started: Sequence[_T]) -> list[_T]:
    """Nodes (or their processes), given in start order, in stop order (the reverse).

    The operator stops first and the recorder last, so that the bag holds the whole run.
    """
    return list(reversed(started))
