"""Node-only parameters of the teleop nodes.

They are declared with the same :class:`ParamSpec` as the shared scenario
(``teleop_core.schema.SCHEMA``).

The shared scenario values come from the ``/**`` section of ``config/teleop.yaml``; the values
here are per node (``/master``, ``/channel``, ...) and have defaults, so a node runs without a
section of its own. Topic defaults are relative names under ``master/`` and ``slave/``.
This module does not import rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass

from teleop_core.config import Side
from teleop_core.schema import Kind, ParamSpec, ParamValue
from teleop_core.topics import CONTROLLER_STATE_RATE, OPERATOR_FORCE_RATE, RUN_TOPICS

__all__ = [
    'ARM_MODES',
    'RELIABILITIES',
    'START_UNSET',
    'NodeParam',
    'arm_sim_params',
    'channel_params',
    'operator_params',
    'recorder_params',
    'side_params',
]

ARM_MODES = ('sim', 'driver')
RELIABILITIES = ('reliable', 'best_effort')

_D, _I, _S = Kind.DOUBLE, Kind.INTEGER, Kind.STRING


@dataclass(frozen=True)
class NodeParam:
    """A node-only parameter: its spec, its default and whether it may change at run time."""

    spec: ParamSpec
    default: ParamValue
    read_only: bool = True


START_UNSET = -1
"""``start_time_ns`` value meaning: idle until the start time is set at run time (once)."""


def _start() -> NodeParam:
    return NodeParam(ParamSpec(
        'start_time_ns', _I, 'ROS time of the scenario start t = 0 (all nodes of a run share it); '
        '0 = the moment the node starts; -1 = idle until it is set at run time, once (what '
        'teleop-launch does after discovery)', 'ns', low=-1, high=2**63 - 1), 0,
        read_only=False)


def _qos(prefix: str = 'qos') -> list[NodeParam]:
    return [
        NodeParam(ParamSpec(f'{prefix}.reliability', _S, 'QoS reliability of the data topics',
                            choices=RELIABILITIES), 'reliable'),
        NodeParam(ParamSpec(f'{prefix}.depth', _I, 'QoS history depth (keep last) of the data '
                            'topics', 'messages', low=1, high=100000), 1000),
    ]


def _stats() -> NodeParam:
    return NodeParam(ParamSpec('stats_file', _S, 'JSON file written at shutdown with the '
                               "achieved rates, CPU time and link statistics; '' = none"), '')


def _topic(name: str, description: str, default: str) -> NodeParam:
    return NodeParam(ParamSpec(f'topics.{name}', _S, description), default)


def side_params(side: Side) -> list[NodeParam]:
    """Parameters of the side node of ``side`` (``master`` or ``slave``)."""
    s = side.value
    params = [
        NodeParam(ParamSpec('arm', _S, "arm backend: 'sim' (the built-in arm model in this "
                            "process) or 'driver' (an external arm over the ros2_control topic "
                            'interface)', choices=ARM_MODES), 'sim'),
        _start(),
        NodeParam(ParamSpec('loop_rate', _D, 'sim mode: wake-up rate of the loop thread that '
                            'takes the arrived inputs and advances the stepper to the clock (the '
                            'arm and controller still step at timing.dt and each input is applied '
                            'at its arrival step); samples are published up to one period late, '
                            'so keep the period well below the delays', 'Hz', low=1.0,
                            high=100000.0), 250.0),
        NodeParam(ParamSpec('controller_state_rate', _D, 'rate of controller_state; rounded to '
                            'a whole number of joint_states periods', 'Hz', low=0.0,
                            low_open=True, high=100000.0), CONTROLLER_STATE_RATE),
        NodeParam(ParamSpec('driver_prediction_lead', _D, 'driver mode: before computing a '
                            'command, the measured state is predicted with the arm model to '
                            'when the command will act: its age plus this expected command '
                            'transit; -1 = no prediction (control on the measurement as is)', 's',
                            low=-1.0, high=0.1), 0.0005),
        _topic('joint_states', 'arm state (published in sim mode, subscribed in driver mode)',
               f'{s}/joint_states'),
        _topic('remote_state', 'delayed state of the other side, from the channel',
               f'{s}/remote_state'),
        _topic('controller_state', 'controller state, Float64MultiArray (layout in the README)',
               f'{s}/controller_state'),
        _topic('command', 'effort command to the arm driver (driver mode)',
               f'{s}/effort_controller/commands'),
        *_qos(),
        _stats(),
    ]
    if side is Side.MASTER:
        params.append(_topic('operator_force', 'operator force on the master end effector '
                             '(sim mode)', 'master/operator_force'))
    return params


def arm_sim_params(side: Side) -> list[NodeParam]:
    """Parameters of the stand-alone simulated arm of ``side``."""
    s = side.value
    params = [
        _start(),
        NodeParam(ParamSpec('loop_rate', _D, 'rate of the catch-up timer integrating the arm at '
                            'timing.dt (every arriving command also catches up)', 'Hz', low=1.0,
                            high=100000.0), 500.0),
        NodeParam(ParamSpec('command_latency', _D, 'extra latency added to every received '
                            'command before it acts (to measure the stability margin)', 's',
                            low=0.0, high=1.0), 0.0),
        NodeParam(ParamSpec('command_timeout', _D, 'a held command older than this is dropped '
                            '(zero effort) until the next one, as a driver watchdog does; '
                            '0 = hold forever', 's', low=0.0, high=10.0), 0.005),
        _topic('joint_states', 'arm state published at timing.publish_rate', f'{s}/joint_states'),
        _topic('command', 'effort command, std_msgs/Float64MultiArray [tau1, tau2]',
               f'{s}/effort_controller/commands'),
        *_qos(),
        _stats(),
    ]
    if side is Side.MASTER:
        params.append(_topic('operator_force', 'operator force on the end effector',
                             'master/operator_force'))
    return params


def channel_params() -> list[NodeParam]:
    """Parameters of the delay channel (the delays are the shared channel.* values)."""
    return [
        NodeParam(ParamSpec('delivery_lead', _D, 'the channel publishes a sample this much '
                            'before stamp + T, compensating the one DDS hop from the channel to '
                            'the receiver (measured median about 0.3 ms here), so that the '
                            'delay measured at the receiver is centred on T', 's', low=0.0,
                            high=0.01), 0.0003),
        NodeParam(ParamSpec('input_poll_period', _D, 'longest time between two takes of the '
                            'input samples by the delivery thread (it also takes them at every '
                            'delivery); keep it well below the delays', 's', low=1e-5,
                            high=0.1), 0.001),
        NodeParam(ParamSpec('delivery_threads', _I, 'delivery threads, each pinned to its own '
                            'CPU (at most one per CPU the process may use); all sleep to the '
                            'same due times and the first awake publishes, so one stalled CPU '
                            'does not hold a delivery up; 1 = one thread, not pinned', low=1,
                            high=64), 2),
        _topic('master_state', 'master joint_states (input of the forward line)',
               'master/joint_states'),
        _topic('slave_state', 'slave joint_states (input of the backward line)',
               'slave/joint_states'),
        _topic('to_slave', 'forward line output, delayed by channel.forward_delay',
               'slave/remote_state'),
        _topic('to_master', 'backward line output, delayed by channel.backward_delay',
               'master/remote_state'),
        *_qos(),
        _stats(),
    ]


def operator_params() -> list[NodeParam]:
    """Parameters of the operator node (the profile is the shared operator.* values)."""
    return [
        _start(),
        NodeParam(ParamSpec('publish_rate', _D, 'rate of operator_force', 'Hz', low=0.0,
                            low_open=True, high=100000.0), OPERATOR_FORCE_RATE),
        NodeParam(ParamSpec('frame_id', _S, 'frame of the wrench (task space of the master)'),
                  'master_base'),
        _topic('operator_force', 'operator force, geometry_msgs/WrenchStamped',
               'master/operator_force'),
        *_qos(),
        _stats(),
    ]


def recorder_params() -> list[NodeParam]:
    """Parameters of the bag recorder."""
    return [
        NodeParam(ParamSpec('bag', _S, 'directory of the new bag (must not exist)'), ''),
        NodeParam(ParamSpec('topics', Kind.STRING_ARRAY, 'topics to record'),
                  list(RUN_TOPICS)),
        NodeParam(ParamSpec('types', Kind.STRING_ARRAY, 'message type of each topic, same order '
                            "('pkg/msg/Type')"), list(RUN_TOPICS.values())),
        NodeParam(ParamSpec('custom_data', Kind.STRING_ARRAY, "entries 'key=value' stored in "
                            "the bag metadata's custom_data"), ['']),
        NodeParam(ParamSpec('take_rate', _D, 'rate at which the arrived messages are taken and '
                            'written; qos.depth must hold what a topic receives in between',
                            'Hz', low=1.0, high=10000.0), 100.0),
        _start(),
        *_qos(),
        _stats(),
    ]
