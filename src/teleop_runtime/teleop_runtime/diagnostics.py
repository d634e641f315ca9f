"""A node's health on ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), one status per node.

Published at about 1 Hz, the way ROS drivers report (and the recorder keeps it in the bag): the
level (OK tracking, WARN holding or refusing samples, ERROR in fault), a one-line message and
key/value pairs (the mode, the link age, the refused samples per reason).
"""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from teleop_runtime.clock import to_time
from teleop_runtime.side_mode import Mode

__all__ = ['DIAGNOSTICS_PERIOD_S', 'diagnostic_array', 'status_level']

DIAGNOSTICS_PERIOD_S = 1.0
"""Period of a node's diagnostics, s."""


def status_level(mode: Mode, refusing: bool) -> bytes:
    """ERROR in fault, WARN holding or when samples were refused since the last report, else OK."""
    level: bytes = (DiagnosticStatus.ERROR if mode is Mode.FAULT else DiagnosticStatus.WARN
                    if mode is Mode.HOLD or refusing else DiagnosticStatus.OK)
    return level


def diagnostic_array(stamp_ns: int, name: str, level: bytes, message: str,
                     values: Mapping[str, str]) -> DiagnosticArray:
    """A DiagnosticArray of one status: ``name`` (the node), level, message and key/values."""
    msg = DiagnosticArray()
    msg.header.stamp = to_time(stamp_ns)
    msg.status = [DiagnosticStatus(level=level, name=name, message=message,
                                   hardware_id=name.lstrip('/'),
                                   values=[KeyValue(key=k, value=v) for k, v in values.items()])]
    return msg
