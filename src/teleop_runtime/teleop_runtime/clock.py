"""Reading a node's ROS time cheaply, and converting it to a message stamp."""

from __future__ import annotations

import time
from collections.abc import Callable

from builtin_interfaces.msg import Time
from rclpy.node import Node

__all__ = ['ros_clock_ns', 'to_time']


def ros_clock_ns(node: Node) -> Callable[[], int]:
    """Return a cheap reader of the node's ROS time in ns.

    Without ``use_sim_time`` ROS time is the system clock, read directly (a fraction of a
    microsecond instead of the several of ``node.get_clock().now()``, which the 1 kHz paths call
    several times per cycle); with simulated time it is the node's clock.
    """
    if node.get_parameter('use_sim_time').value:
        clock = node.get_clock()
        return lambda: int(clock.now().nanoseconds)
    return time.time_ns


def to_time(t_ns: int) -> Time:
    """builtin_interfaces/Time of a ROS time in ns."""
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
