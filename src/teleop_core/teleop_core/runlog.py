"""What a run records: topics, message types and layouts.

Shared by the nodes, the recorder, ``teleop-sim --bag`` and ``teleop-report``.

Every name here is relative (the default root namespace gives ``/master/joint_states``).
"""

from __future__ import annotations

__all__ = [
    'CONTROLLER_STATE_FIELDS',
    'CONTROLLER_STATE_RATE',
    'CUSTOM_CERTIFICATE',
    'CUSTOM_CERTIFIED',
    'CUSTOM_CONFIG',
    'CUSTOM_DDS_PROFILE',
    'CUSTOM_DURATION',
    'CUSTOM_GAINS',
    'CUSTOM_SOURCE',
    'CUSTOM_START_NS',
    'CUSTOM_WARNING',
    'FLOAT64_ARRAY',
    'JOINT_STATE',
    'OPERATOR_FORCE_RATE',
    'RUN_TOPICS',
    'WRENCH_STAMPED',
    'joint_names',
]

JOINT_STATE = 'sensor_msgs/msg/JointState'
FLOAT64_ARRAY = 'std_msgs/msg/Float64MultiArray'
WRENCH_STAMPED = 'geometry_msgs/msg/WrenchStamped'

CONTROLLER_STATE_FIELDS = ('t', 'r1', 'r2', 'e1', 'e2', 'theta_hat', 'd_hat', 'sigma_sq',
                           'tau1', 'tau2', 'saturated')
"""Layout of ``<side>/controller_state`` (std_msgs/Float64MultiArray, label = ','.join(...))."""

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


def joint_names(side: str) -> list[str]:
    """Joint names of ``side`` in its JointState messages."""
    return [f'{side}_joint1', f'{side}_joint2']
