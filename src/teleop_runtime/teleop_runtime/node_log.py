"""The typed logger of a teleop node (rclpy's logger methods are not annotated)."""

from __future__ import annotations

import os
import sys
import time

from rclpy.impl import rcutils_logger
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.node import Node

__all__ = ['Log', 'log']

# rclpy names a message's caller by its first calling frame outside rclpy; registered here, this
# file is skipped too, so the caller is the node's call site, not Log.error.
rcutils_logger._internal_callers.append(os.path.realpath(__file__))


_LAST_EMITTED: dict[tuple[str, str, int], int] = {}
"""Monotonic time (ns) of the last throttled message of each (logger, file, line)."""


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
        """Log at ERROR, at most once per ``throttle_duration_sec`` per call site when given.

        The throttle is decided here, before rclpy: rclpy finds the calling frame's source
        line for every throttled call, about 3 ms here, so that a node refusing every sample
        of a 1 kHz stream spent all its time logging, fell further behind and refused the next.
        """
        if throttle_duration_sec is None:
            self._logger.error(msg)  # type: ignore[no-untyped-call]
            return
        caller = sys._getframe(1)
        key = (self._logger.name, caller.f_code.co_filename, caller.f_lineno)
        now = time.monotonic_ns()
        last = _LAST_EMITTED.get(key)
        if last is not None and now - last < throttle_duration_sec * 1e9:
            return
        _LAST_EMITTED[key] = now
        self._logger.error(msg)  # type: ignore[no-untyped-call]


def log(node: Node) -> Log:
    """Return the typed logger of ``node``."""
    return Log(node)
