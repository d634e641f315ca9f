"""The typed logger of a teleop node (rclpy's logger methods are not annotated)."""

from __future__ import annotations

import os

from rclpy.impl import rcutils_logger
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.node import Node

__all__ = ['Log', 'log']

# rclpy keys a throttled message by its first calling frame outside rclpy; registered here, this
# file is skipped too, so each call site keeps its own throttle instead of all sharing Log.error's.
rcutils_logger._internal_callers.append(os.path.realpath(__file__))


class Log:
    """Typed front of a node's logger (the rclpy logger methods are not annotated)."""

    def __init__(self, node: Node):
        self._logger: RcutilsLogger = node.get_logger()  # type: ignore[no-untyped-call]

    def info(self, msg: str) -> None:
        """Log at INFO."""
        self._logger.info(msg)  # type: ignore[no-untyped-call]

    def warning(self, msg: str) -> None:
        """Log at WARN."""
        self._logger.warning(msg)  # type: ignore[no-untyped-call]

    def error(self, msg: str, *, throttle_duration_sec: float | None = None) -> None:
        """Log at ERROR, at most once per ``throttle_duration_sec`` when given."""
        if throttle_duration_sec is None:
            self._logger.error(msg)  # type: ignore[no-untyped-call]
        else:
            self._logger.error(  # type: ignore[no-untyped-call]
                msg, throttle_duration_sec=throttle_duration_sec)


def log(node: Node) -> Log:
    """Return the typed logger of ``node``."""
    return Log(node)
