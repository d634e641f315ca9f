"""Node-only parameters of the teleop nodes: one frozen dataclass per node.

Each dataclass is the declaration, the way generate_parameter_library gives a node a typed
``Params`` struct: a field is a parameter (its annotation the type, its :func:`param` metadata
the description, unit, range and default), and a field whose type is itself a dataclass is a
group whose parameters are named ``<group>.<field>`` (``qos.depth``, ``topics.joint_states``).
:func:`node_params` lists what a node declares, :func:`fill` builds the dataclass from the
declared values; :func:`teleop_runtime.parameters.declare_params` does both on a node.

The shared scenario values (``teleop_core.schema.SCHEMA``) come from the ``/**`` section of
``config/teleop.yaml``; the values here are per node (``/master``, ``/channel``, ...) and all have
defaults, so a node runs without a section of its own. A ``{side}`` in a string default is the
node's side (topic defaults are relative names under ``master/`` and ``slave/``).
This module does not import rclpy.
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar, Union, get_args, get_origin, get_type_hints

from teleop_core.config import Side
from teleop_core.schema import Kind, ParamSpec, ParamValue
from teleop_core.topics import (
    CONTROLLER_STATE_RATE,
    DELAY_TOPIC,
    OPERATOR_FORCE_RATE,
    RECORDED_TOPICS,
)

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

__all__ = [
    'ARM_MODES',
    'DRIVER_COMMANDS',
    'RELIABILITIES',
    'START_UNSET',
    'ArmSimParams',
    'ChannelParams',
    'NodeParam',
    'OperatorParams',
    'QosParams',
    'RecorderParams',
    'SideParams',
    'all_node_param_names',
    'fill',
    'node_params',
    'param',
]

ARM_MODES = ('sim', 'driver')
DRIVER_COMMANDS = ('effort', 'impedance')
"""What a driver-mode side sends: a torque, or the law for the driver to run (docs/driver.md)."""
START_UNSET = -1
"""``start_time_ns`` value of a node that idles until the start time is set at run time."""
RELIABILITIES = ('reliable', 'best_effort')

P = TypeVar('P', bound='DataclassInstance')


@dataclass(frozen=True)
class NodeParam:
    """A node-only parameter: its spec, its default and whether it may change at run time."""

    spec: ParamSpec
    default: ParamValue
    read_only: bool = True


@dataclass(frozen=True)
class _Decl:
    """What :func:`param` attaches to a field (everything of the ParamSpec but name and kind)."""

    description: str
    default: ParamValue
    unit: str
    low: float | None
    high: float | None
    low_open: bool
    high_open: bool
    choices: tuple[str, ...]
    read_only: bool
    sides: tuple[Side, ...]


_DECL = 'teleop_param'


def param(description: str, default: ParamValue, *, unit: str = '', low: float | None = None,
          high: float | None = None, low_open: bool = False, high_open: bool = False,
          choices: tuple[str, ...] = (), read_only: bool = True,
          sides: tuple[Side, ...] = tuple(Side)) -> Any:
    """A parameter field: ``description`` is what ``ros2 param describe`` shows.

    ``sides`` limits it to the nodes of those sides (the field is then ``X | None``, None where it
    is not declared); the other arguments are those of :class:`ParamSpec`.
    """
    decl = _Decl(description, default, unit, low, high, low_open, high_open, choices, read_only,
                 sides)
    return dataclasses.field(metadata={_DECL: decl})


_KINDS: dict[object, Kind] = {float: Kind.DOUBLE, int: Kind.INTEGER, str: Kind.STRING,
                              tuple[str, ...]: Kind.STRING_ARRAY}


def _unoptional(hint: object) -> tuple[object, bool]:
    """(the type, whether it was ``X | None``) of a field annotation."""
    if get_origin(hint) in (Union, types.UnionType):
        args = [a for a in get_args(hint) if a is not type(None)]
        if len(args) == 1:
            return args[0], True
    return hint, False


def _spec(name: str, hint: object, decl: _Decl) -> ParamSpec:
    base, optional = _unoptional(hint)
    kind = _KINDS.get(base)
    if kind is None:
        raise TypeError(f'parameter {name}: unsupported field type {hint!r}')
    if optional != (decl.sides != tuple(Side)):
        raise TypeError(f'parameter {name}: a field limited to some sides is X | None, '
                        'and only such a field')
    return ParamSpec(name, kind, decl.description, decl.unit, decl.low, decl.high,
                     decl.low_open, decl.high_open, choices=decl.choices)


def _default(decl: _Decl, side: Side | None) -> ParamValue:
    if isinstance(decl.default, str) and '{side}' in decl.default:
        if side is None:
            raise TypeError(f'default {decl.default!r} needs a side')
        return decl.default.format(side=side.value)
    return decl.default


def _walk(cls: type[DataclassInstance], prefix: str = ''
          ) -> list[tuple[str, dataclasses.Field[Any], object]]:
    """(ROS name, field, annotation) of every field of ``cls``, groups included."""
    hints = get_type_hints(cls)
    return [(prefix + f.name, f, hints[f.name]) for f in dataclasses.fields(cls)]


def node_params(cls: type[DataclassInstance], side: Side | None = None) -> list[NodeParam]:
    """The parameters that a node with parameters ``cls`` declares (of ``side``, if it has one).

    :raises TypeError: a field of ``cls`` is not a parameter this module can declare.
    """
    return _params(cls, side, '')


def _params(cls: type[DataclassInstance], side: Side | None, prefix: str) -> list[NodeParam]:
    out: list[NodeParam] = []
    for name, f, hint in _walk(cls, prefix):
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            out += _params(hint, side, name + '.')
            continue
        decl: _Decl | None = f.metadata.get(_DECL)
        if decl is None:
            raise TypeError(f'{cls.__name__}.{f.name} is neither a param() nor a group')
        spec = _spec(name, hint, decl)
        if side is None or side in decl.sides:
            out.append(NodeParam(spec, _default(decl, side), decl.read_only))
    return out


def fill(cls: type[P], values: Mapping[str, ParamValue], prefix: str = '') -> P:
    """The parameters ``cls`` filled from checked ``values`` (ROS name to value).

    A name absent from ``values`` is a parameter not declared for this side: None.
    String arrays become tuples (the dataclass is frozen all the way down).
    """
    kwargs: dict[str, object] = {}
    for name, f, hint in _walk(cls, prefix):
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            kwargs[f.name] = fill(hint, values, name + '.')
            continue
        value = values.get(name)
        kwargs[f.name] = tuple(value) if isinstance(value, list) else value
    return cls(**kwargs)


# ---- parameters several nodes have ------------------------------------------------------------

def _start_time() -> Any:
    return param('ROS time of the scenario start t = 0, shared by all nodes of a run; 0 = when '
                 'the node starts; -1 = idle until it is set at run time, once (teleop-launch '
                 'sets it after discovery)', 0, unit='ns',
                 low=START_UNSET, high=2**63 - 1, read_only=False)


def _stats_file() -> Any:
    return param("JSON file written at shutdown with the node's run statistics; '' = none", '')


@dataclass(frozen=True, kw_only=True)
class QosParams:
    """``qos.*``: the QoS of a node's data topics."""

    reliability: str = param('QoS reliability of the data topics', 'reliable',
                             choices=RELIABILITIES)
    depth: int = param('QoS history depth (keep last) of the data topics', 1000,
                       unit='messages', low=1, high=100000)


# ---- side node ------------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class SideTopics:
    """``topics.*`` of a side node."""

    joint_states: str = param('arm state: published in sim mode, subscribed in driver mode',
                              '{side}/joint_states')
    remote_state: str = param('delayed state of the other side, from the channel',
                              '{side}/remote_state')
    controller_state: str = param('controller state, std_msgs/Float64MultiArray (its '
                                  'layout label names the fields)', '{side}/controller_state')
    command: str = param('driver mode: effort command to the arm driver',
                         '{side}/effort_controller/commands')
    impedance_command: str = param('driver mode with driver_command impedance: the law the '
                                   'driver runs, std_msgs/Float64MultiArray (its layout label '
                                   'names the fields)', '{side}/impedance_controller/commands')
    operator_force: str | None = param('operator force on the master end effector',
                                       'master/operator_force', sides=(Side.MASTER,))
    delays: str = param("the channel's delay in force per line, diagnostic_msgs/"
                        'DiagnosticStatus (transient-local: the changes before the side started '
                        'too)', DELAY_TOPIC)


@dataclass(frozen=True, kw_only=True)
class SideParams:
    """Parameters of the side node (``master`` or ``slave``)."""

    arm: str = param("arm backend: 'sim' (the built-in arm model, in this process) or 'driver' "
                     '(an external arm over the ros2_control topic interface)', 'sim',
                     choices=ARM_MODES)
    start_time_ns: int = _start_time()
    # The arm and controller step at timing.dt whatever this rate; an input is applied at the
    # step at which it arrived, however late the loop takes it (docs/timing.md).
    loop_rate: float = param('sim mode: wake-up rate of the loop; a sample is published up to '
                             'one period after its stamp, so keep the period well below the '
                             'delays', 250.0, unit='Hz', low=1.0, high=100000.0)
    controller_state_rate: float = param('rate of controller_state, rounded to a whole number '
                                         'of joint_states periods', CONTROLLER_STATE_RATE,
                                         unit='Hz', low=0.0, low_open=True, high=100000.0)
    # The prediction integrates the arm model under the torque it holds, over the measurement's
    # age plus this lead (docs/driver.md).
    driver_prediction_lead: float = param('driver mode: expected command transit; each '
                                          'measurement is predicted to its age plus this lead '
                                          'before the command is computed; -1 = no prediction',
                                          0.0005, unit='s', low=-1.0, high=0.1)
    # At 1 kHz with a DDS round trip the sampled k r chatters for k >= 100; the impedance
    # command runs it at the driver's own step instead (docs/driver.md).
    driver_command: str = param("driver mode: 'effort' (the controller's torque on "
                                "topics.command) or 'impedance' (the feedback law's reference "
                                'and gains on topics.impedance_command; the driver evaluates '
                                'it at its own rate on its own measurement)', 'effort',
                                choices=DRIVER_COMMANDS)
    topics: SideTopics
    qos: QosParams
    stats_file: str = _stats_file()


# ---- stand-alone arm simulator --------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class ArmSimTopics:
    """``topics.*`` of the arm simulator."""

    joint_states: str = param('arm state, published at timing.publish_rate',
                              '{side}/joint_states')
    command: str = param('effort command, std_msgs/Float64MultiArray [tau1, tau2]',
                         '{side}/effort_controller/commands')
    impedance_command: str = param('impedance command (teleop_core.impedance.COMMAND_FIELDS), '
                                   'evaluated at every timing.dt step; the latest command of '
                                   'either kind is held', '{side}/impedance_controller/commands')
    operator_force: str | None = param('operator force on the end effector',
                                       'master/operator_force', sides=(Side.MASTER,))


@dataclass(frozen=True, kw_only=True)
class ArmSimParams:
    """Parameters of the stand-alone simulated arm (``master_arm`` or ``slave_arm``)."""

    start_time_ns: int = _start_time()
    loop_rate: float = param('rate of the timer that integrates the arm up to the clock (at '
                             'timing.dt; every command also does)', 500.0, unit='Hz', low=1.0,
                             high=100000.0)
    # Used to measure the latency the closed loop tolerates (docs/driver.md).
    command_latency: float = param('latency added to every received command before it acts',
                                   0.0, unit='s', low=0.0, high=1.0)
    command_timeout: float = param('a held command older than this is dropped (zero effort) '
                                   'until the next one, as a driver watchdog does; 0 = hold '
                                   'forever', 0.005, unit='s', low=0.0, high=10.0)
    topics: ArmSimTopics
    qos: QosParams
    stats_file: str = _stats_file()


# ---- delay channel --------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class ChannelTopics:
    """``topics.*`` of the channel."""

    master_state: str = param('master joint_states (input of the forward line)',
                              'master/joint_states')
    slave_state: str = param('slave joint_states (input of the backward line)',
                             'slave/joint_states')
    to_slave: str = param('forward line output, delayed by channel.forward_delay',
                          'slave/remote_state')
    to_master: str = param('backward line output, delayed by channel.backward_delay',
                           'master/remote_state')
    delays: str = param('delay per line at start and at every accepted change, '
                        'diagnostic_msgs/DiagnosticStatus, reliable and transient-local',
                        DELAY_TOPIC)


@dataclass(frozen=True, kw_only=True)
class ChannelParams:
    """Parameters of the delay channel (the delays are the shared ``channel.*`` values)."""

    # The default is the median hop from the channel to a receiver measured on the development
    # machine, about 0.3 ms (docs/timing.md).
    delivery_lead: float = param('a sample is published this much before stamp + T, so that '
                                 'the delay measured at the receiver, one DDS hop later, is '
                                 'centred on T', 0.0003, unit='s', low=0.0, high=0.01)
    input_poll_period: float = param('longest time between two takes of the input samples '
                                     '(they are also taken at every delivery); keep it well '
                                     'below the delays', 0.001, unit='s', low=1e-5, high=0.1)
    # All threads sleep to the same due times and the first one awake publishes, so that one
    # stalled CPU does not hold a delivery up (docs/timing.md).
    delivery_threads: int = param('delivery threads, each pinned to a CPU of its own (at most '
                                  'one per CPU); 1 = one thread, not pinned', 2, low=1, high=64)
    # Bounds the memory a flood can take; 10 s of samples at the default rate.
    queue_limit: int = param('most samples queued on each line; a sample arriving at a full '
                             'line is dropped and counted', 10000, unit='messages', low=1,
                             high=10_000_000)
    # Read-only on purpose: bypassing the certificate is a decision taken at start.
    # Not the launcher's start handshake: only the impairments need it, and a channel without it
    # counts from the first sample it relays (the sides' step 0, stamped at the start).
    start_time_ns: int = param('ROS time of the scenario start t = 0; sample i of a line is the '
                               'one stamped start + i / publish_rate (its impairment fate); -1 '
                               '= the stamp of the first sample relayed', START_UNSET, unit='ns',
                               low=START_UNSET, high=2**63 - 1)
    allow_uncertified: int = param('1 = accept a run-time delay update the LMI does not certify '
                                   '(logged at WARN, recorded in the statistics); 0 = refuse it '
                                   'with the verdict', 0, low=0, high=1)
    topics: ChannelTopics
    qos: QosParams
    stats_file: str = _stats_file()


# ---- operator --------------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class OperatorTopics:
    """``topics.*`` of the operator node."""

    operator_force: str = param('operator force, geometry_msgs/WrenchStamped',
                                'master/operator_force')


@dataclass(frozen=True, kw_only=True)
class OperatorParams:
    """Parameters of the operator node (the force profile is the shared ``operator.*``)."""

    start_time_ns: int = _start_time()
    publish_rate: float = param('rate of operator_force', OPERATOR_FORCE_RATE, unit='Hz',
                                low=0.0, low_open=True, high=100000.0)
    frame_id: str = param('frame of the wrench (task space of the master)', 'master_base')
    topics: OperatorTopics
    qos: QosParams
    stats_file: str = _stats_file()


# ---- recorder --------------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class RecorderParams:
    """Parameters of the bag recorder."""

    bag: str = param('directory of the new bag (must not exist)', '')
    topics: tuple[str, ...] = param('topics to record', list(RECORDED_TOPICS))
    types: tuple[str, ...] = param("message type of each topic, same order ('pkg/msg/Type')",
                                   list(RECORDED_TOPICS.values()))
    # [''] rather than []: rclpy takes an empty list for a byte array.
    custom_data: tuple[str, ...] = param("entries 'key=value' stored in the bag metadata's "
                                         'custom_data', [''])
    take_rate: float = param('rate at which the arrived messages are taken and written; '
                             'qos.depth must hold what a topic receives in between', 100.0,
                             unit='Hz', low=1.0, high=10000.0)
    start_time_ns: int = _start_time()
    qos: QosParams
    stats_file: str = _stats_file()


def all_node_param_names() -> frozenset[str]:
    """Every node-only parameter name some teleop node declares (of either side)."""
    classes = (SideParams, ArmSimParams, ChannelParams, OperatorParams, RecorderParams)
    return frozenset(p.spec.name for cls in classes for side in Side
                     for p in node_params(cls, side))
