"""What a run records: its topics, their message types and layouts, and the bag's metadata keys.

Shared by the nodes, the recorder, ``teleop-sim --bag`` and ``teleop-report``: the topic names
and types (:data:`RUN_TOPICS`), the field layout of ``controller_state``, the publishing rates,
and the ``custom_data`` keys a bag carries (``CUSTOM_*``, filled by :func:`run_metadata`).

Every name here is relative (the default root namespace gives ``/master/joint_states``).
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from teleop_core.config import TeleopConfig

__all__ = [
    'CONTROLLER_STATE_FIELDS',
    'CONTROLLER_STATE_RATE',
    'CUSTOM_A',
    'CUSTOM_BACKWARD_DELAY',
    'CUSTOM_CERTIFICATE',
    'CUSTOM_CERTIFIED',
    'CUSTOM_CONFIG',
    'CUSTOM_DDS_PROFILE',
    'CUSTOM_DURATION',
    'CUSTOM_FORWARD_DELAY',
    'CUSTOM_GAINS',
    'CUSTOM_IMPAIRMENT',
    'CUSTOM_K',
    'CUSTOM_SOURCE',
    'CUSTOM_START_NS',
    'CUSTOM_WARNING',
    'DELAY_TOPIC',
    'DIAGNOSTICS_TOPIC',
    'DIAGNOSTIC_ARRAY',
    'DIAGNOSTIC_STATUS',
    'FLOAT64_ARRAY',
    'JOINT_STATE',
    'OPERATOR_FORCE_RATE',
    'RECORDED_TOPICS',
    'RUN_TOPICS',
    'WRENCH_STAMPED',
    'joint_names',
    'run_metadata',
]

JOINT_STATE = 'sensor_msgs/msg/JointState'
FLOAT64_ARRAY = 'std_msgs/msg/Float64MultiArray'
WRENCH_STAMPED = 'geometry_msgs/msg/WrenchStamped'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
DIAGNOSTIC_STATUS = 'diagnostic_msgs/msg/DiagnosticStatus'

DIAGNOSTICS_TOPIC = 'diagnostics'
"""Where every node reports its health (one DiagnosticStatus per node, about 1 Hz)."""

CONTROLLER_STATE_FIELDS = ('t', 'r1', 'r2', 'e1', 'e2', 'theta_hat', 'd_hat', 'sigma_sq',
                           'tau1', 'tau2', 'saturated', 'mode')
"""Layout of ``<side>/controller_state`` (std_msgs/Float64MultiArray, label = ','.join(...)).

``mode`` is the side's mode: 0 track, 1 hold, 2 fault (``teleop_runtime.side_mode.Mode``).
"""

CONTROLLER_STATE_RATE = 50.0
"""Hz, default rate of ``<side>/controller_state``."""
OPERATOR_FORCE_RATE = 100.0
"""Hz, default rate of ``master/operator_force``."""

RUN_TOPICS: dict[str, str] = {
    'master/joint_states': JOINT_STATE,
    'slave/joint_states': JOINT_STATE,
    'master/remote_state': JOINT_STATE,
    'slave/remote_state': JOINT_STATE,
    'master/controller_state': FLOAT64_ARRAY,
    'slave/controller_state': FLOAT64_ARRAY,
    'master/operator_force': WRENCH_STAMPED,
}
"""The topics of a simulated run and their types."""

DELAY_TOPIC = 'channel/delays'
"""The channel's delay per line at start and every accepted change (reliable, transient-local;
key/values of :class:`teleop_core.delay_changes.DelayChange`)."""

RECORDED_TOPICS: dict[str, str] = {**RUN_TOPICS, DIAGNOSTICS_TOPIC: DIAGNOSTIC_ARRAY,
                                   DELAY_TOPIC: DIAGNOSTIC_STATUS}
"""What the recorder keeps of a distributed run: its topics, the nodes' health, the delays."""

# Keys of the bag's custom metadata (metadata.yaml, custom_data).
CUSTOM_GAINS = 'teleop.gains'
CUSTOM_CONFIG = 'teleop.config'
CUSTOM_DDS_PROFILE = 'teleop.dds_profile'
"""Fast DDS XML profile the nodes ran with (a path, or none)."""
CUSTOM_CERTIFIED = 'teleop.certified'
CUSTOM_CERTIFICATE = 'teleop.certificate'
CUSTOM_WARNING = 'teleop.warning'
CUSTOM_SOURCE = 'teleop.source'
CUSTOM_START_NS = 'teleop.start_ns'
"""Stamp of the scenario start t = 0, ns; with CUSTOM_DURATION it bounds the metrics window."""
CUSTOM_DURATION = 'teleop.duration'
CUSTOM_K = 'teleop.k'
CUSTOM_A = 'teleop.a'
CUSTOM_FORWARD_DELAY = 'teleop.forward_delay'
CUSTOM_BACKWARD_DELAY = 'teleop.backward_delay'
CUSTOM_LEAD = 'teleop.reconstruction_lead'
"""s the channel delivered before the delay (the receiver interpolates one period late)."""
CUSTOM_IMPAIRMENT = 'teleop.impairment'
"""The channel's impairment settings and seed (JSON of ``Impairment.to_dict``)."""


def run_metadata(config: TeleopConfig, *, config_path: str, certified: str,
                 source: str) -> dict[str, str]:
    """The run configuration as bag ``custom_data``: the keys every bag carries.

    The launchers add the certificate, the Fast DDS profile and a forced run's warning; the
    recorder adds ``CUSTOM_START_NS`` when it closes the bag.
    """
    return {CUSTOM_GAINS: config.gains, CUSTOM_CONFIG: config_path,
            CUSTOM_CERTIFIED: certified, CUSTOM_SOURCE: source,
            CUSTOM_K: f'{config.controller.k:g}', CUSTOM_A: f'{config.controller.a:g}',
            CUSTOM_FORWARD_DELAY: f'{config.forward_delay:g}',
            CUSTOM_BACKWARD_DELAY: f'{config.backward_delay:g}',
            CUSTOM_DURATION: f'{config.duration:g}',
            CUSTOM_LEAD: f'{config.reconstruction_lead:g}',
            CUSTOM_IMPAIRMENT: json.dumps(config.impairment.to_dict(), sort_keys=True)}


def joint_names(side: str) -> list[str]:
    """Joint names of ``side`` in its JointState messages."""
    return [f'{side}_joint1', f'{side}_joint2']
