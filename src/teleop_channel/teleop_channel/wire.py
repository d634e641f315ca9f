"""Small ROS helpers shared by the nodes: QoS from parameters, CDR header stamps, run statistics.

The CDR helpers read the ``std_msgs/Header`` stamp that opens a serialized message (JointState,
WrenchStamped) so that the channel and the recorder can handle the bytes as received, without a
decode/encode round trip.
"""

from __future__ import annotations

import json
import os
import struct
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.impl import rcutils_logger
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from teleop_channel.errors import NodeConfigError

__all__ = [
    'LISTED_MAX',
    'CpuClock',
    'Log',
    'RateStats',
    'header_stamp_ns',
    'listed',
    'log',
    'make_qos',
    'prefaulted',
    'ros_clock_ns',
    'summary',
    'to_time',
    'write_stats',
]

_LE = struct.Struct('<iI')
_BE = struct.Struct('>iI')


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


def to_time(t_ns: int) -> Time:
    """builtin_interfaces/Time of a ROS time in ns."""
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def log(node: Node) -> Log:
    """Return the typed logger of ``node``."""
    return Log(node)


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


def make_qos(reliability: object, depth: object) -> QoSProfile:
    """Keep-last profile of ``depth`` with the given reliability ('reliable' or 'best_effort')."""
    if not isinstance(depth, int) or isinstance(depth, bool):
        raise NodeConfigError(f"qos.depth must be an integer, got {depth!r}")
    rel = {'reliable': ReliabilityPolicy.RELIABLE,
           'best_effort': ReliabilityPolicy.BEST_EFFORT}.get(str(reliability))
    if rel is None:
        raise NodeConfigError(f"qos.reliability must be 'reliable' or 'best_effort', "
                              f'got {reliability!r}')
    return QoSProfile(  # type: ignore[no-untyped-call]
        history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=rel)


def header_stamp_ns(data: bytes) -> int:
    """Header stamp (ns) of a serialized message whose first field is a ``std_msgs/Header``.

    :raises ValueError: too short, or an unknown CDR encapsulation.
    """
    if len(data) < 12:
        raise ValueError(f'serialized message too short for a header: {len(data)} bytes')
    kind = data[1]
    if kind in (0x01, 0x03):
        sec, nsec = _LE.unpack_from(data, 4)
    elif kind in (0x00, 0x02):
        sec, nsec = _BE.unpack_from(data, 4)
    else:
        raise ValueError(f'unknown CDR encapsulation 0x{data[0]:02x}{data[1]:02x}')
    return int(sec) * 1_000_000_000 + int(nsec)


def prefaulted(n: int) -> np.ndarray:
    """Return an int64 buffer of ``n`` zeros with every page already touched.

    ``np.zeros`` maps pages lazily; on this VM the first write to each 4 KiB page (every 512
    samples at 1 kHz) cost milliseconds, which showed as a periodic 5 ms delivery stall.
    """
    buf = np.empty(n, dtype=np.int64)
    buf.fill(0)
    return buf


LISTED_MAX = 100_000
"""Most samples :func:`listed` puts into a statistics file."""


def listed(stamps: np.ndarray, values: np.ndarray, where: np.ndarray) -> list[list[float]]:
    """[stamp ns, value] of the samples where ``where`` holds, at most :data:`LISTED_MAX`.

    ``where`` is a boolean mask over the samples or an array of their indices; the lists go into
    the statistics files (late samples, the worst ones) for the launcher to match by stamp.
    """
    idx = np.flatnonzero(where) if where.dtype == bool else where
    return [[int(stamps[i]), float(values[i])] for i in idx[:LISTED_MAX]]


def summary(values: np.ndarray) -> dict[str, float]:
    """Median, p99, max of |values|, the mean, and the fraction with |value| <= 1 (ms)."""
    if values.size == 0:
        return {'count': 0, 'median': 0.0, 'p99': 0.0, 'max': 0.0, 'mean': 0.0,
                'within_1': 1.0}
    a = np.abs(values)
    return {'count': int(values.size), 'median': float(np.median(a)),
            'p99': float(np.percentile(a, 99)), 'max': float(a.max()),
            'mean': float(np.mean(values)), 'within_1': float(np.mean(a <= 1.0))}


class RateStats:
    """Counts events and the intervals between them in a preallocated buffer."""

    def __init__(self, capacity: int = 1 << 19):
        self._stamps = prefaulted(capacity)
        self.count = 0

    def mark(self, t_ns: int) -> None:
        """Record one event at ``t_ns``."""
        if self.count < self._stamps.size:
            self._stamps[self.count] = t_ns
        self.count += 1

    def to_dict(self) -> dict[str, Any]:
        """Count, mean rate and interval statistics (ms)."""
        n = min(self.count, self._stamps.size)
        s = self._stamps[:n]
        if n < 2:
            return {'count': self.count, 'rate_hz': 0.0}
        d = np.diff(s) * 1e-6
        span = (s[-1] - s[0]) * 1e-9
        return {'count': self.count, 'rate_hz': float((n - 1) / span) if span > 0 else 0.0,
                'interval_ms': {'median': float(np.median(d)),
                                'p99': float(np.percentile(d, 99)), 'max': float(d.max())}}


class CpuClock:
    """Process CPU time and wall time since construction."""

    def __init__(self) -> None:
        self.cpu0 = time.process_time()
        self.wall0 = time.monotonic()

    def to_dict(self) -> dict[str, float]:
        """CPU seconds, wall seconds and their ratio (share of one core)."""
        cpu = time.process_time() - self.cpu0
        wall = time.monotonic() - self.wall0
        return {'cpu_s': cpu, 'wall_s': wall, 'cpu_share': cpu / wall if wall > 0 else 0.0}


def write_stats(path: str, stats: dict[str, Any]) -> None:
    """Write ``stats`` as JSON to ``path`` (nothing when ``path`` is empty)."""
    if path:
        Path(path).write_text(json.dumps(stats, indent=2, sort_keys=True), encoding='utf-8')
