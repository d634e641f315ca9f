"""The launchers' own link in a two-site run: hand-over topics between the two ``teleop-launch``.

Each launcher has one rclpy node (:data:`COORDINATOR_NODE` or :data:`FOLLOWER_NODE`), which also
discovers and starts its own site's nodes. The messages are JSON in ``std_msgs/String``, all
reliable:

* :data:`HELLO_TOPIC` (other site -> coordinator, transient local): its site, channel site and
  nodes, ``state`` 'ready' once its nodes answer, then 'started' or 'failed';
* :data:`PING_TOPIC` / :data:`PONG_TOPIC`: the clock probes (:mod:`teleop_bringup.clock_offset`);
* :data:`START_TOPIC` (coordinator -> other site, transient local): the run id and the common
  ``start_time_ns``, or ``abort`` with the reason;
* :data:`STATS_TOPIC` (other site -> coordinator, transient local): its node statistics at the
  end, at most :data:`MAX_STATS_BYTES` (longer lists are cut, and say so).

Transient local: a late reader still gets the last message, as long as its writer lives; each
writer therefore waits for the acknowledgement of what it must hand over before it goes.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import try_shutdown
from std_msgs.msg import String

from teleop_bringup.processes import NodeProcess
from teleop_bringup.security import (
    FOLLOWER_NODE,
    HELLO_TOPIC,
    LAUNCHER_PROBE,
    PING_TOPIC,
    PONG_TOPIC,
    START_TOPIC,
    STATS_TOPIC,
)
from teleop_runtime.errors import LaunchError

__all__ = ['COORDINATOR_NODE', 'FOLLOWER_NODE', 'HELLO_TOPIC', 'MAX_STATS_BYTES', 'PING_TOPIC',
           'PONG_TOPIC', 'START_TOPIC', 'STATS_TOPIC', 'SiteLink', 'bounded']

COORDINATOR_NODE = LAUNCHER_PROBE
"""The coordinator's node: the name of the one-host launcher's probe (same SROS2 profile)."""
# The node and topic names are the SROS2 policy's (teleop_bringup.security).
MAX_STATS_BYTES = 1 << 20
"""Largest statistics message, bytes: the per-sample lists are cut to fit."""
_LIST_CUT = 1000  # entries kept of a list that makes the statistics too long
_POLL = 0.05  # s of one spin

_LATCHED = QoSProfile(depth=1,  # type: ignore[no-untyped-call]
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
_STREAM = QoSProfile(depth=50,  # type: ignore[no-untyped-call]
                     reliability=ReliabilityPolicy.RELIABLE)

Handler = Callable[[dict[str, Any], int], None]
"""Called with a message's JSON and its take time (ns)."""


def bounded(stats: dict[str, Any], limit: int = MAX_STATS_BYTES) -> dict[str, Any]:
    """``stats``, with every list longer than :data:`_LIST_CUT` cut when it is above ``limit``.

    A cut list is followed by ``<key>_cut``: how many entries it had.
    """
    if len(json.dumps(stats)) <= limit:
        return stats

    def cut(value: Any) -> Any:
        if isinstance(value, dict):
            out: dict[str, Any] = {}
            for key, item in value.items():
                out[key] = cut(item)
                if isinstance(item, list) and len(item) > _LIST_CUT:
                    out[f'{key}_cut'] = len(item)
            return out
        if isinstance(value, list) and len(value) > _LIST_CUT:
            return value[:_LIST_CUT]
        return value

    small: dict[str, Any] = cut(stats)
    if len(json.dumps(small)) > limit:
        return {'error': f'statistics longer than {limit} bytes even with lists cut'}
    return small


class SiteLink:
    """One launcher's rclpy node with the hand-over topics of its role."""

    def __init__(self, domain_id: int, coordinator: bool):
        self.context = Context()
        # No rclpy signal handlers: the launcher's own (teleop_bringup.stop_signals) stop the run.
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        name = COORDINATOR_NODE if coordinator else FOLLOWER_NODE
        self.node = rclpy.create_node(name, context=self.context,
                                      start_parameter_services=False, enable_rosout=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.latest: dict[str, dict[str, Any]] = {}
        """The newest message taken on each subscribed topic."""
        self._pubs: dict[str, Any] = {}
        ours = (PING_TOPIC, START_TOPIC) if coordinator else (HELLO_TOPIC, PONG_TOPIC,
                                                                STATS_TOPIC)
        theirs = (HELLO_TOPIC, PONG_TOPIC, STATS_TOPIC) if coordinator else (PING_TOPIC,
                                                                              START_TOPIC)
        for topic in ours:
            self._pubs[topic] = self.node.create_publisher(String, topic, _qos(topic))
        self._handlers: dict[str, Handler] = {}
        self._subs = {topic: self.node.create_subscription(String, topic, self._taker(topic),
                                                           _qos(topic)) for topic in theirs}

    def matched(self, topic: str) -> bool:
        """Whether ``topic`` is matched with the other launcher (a volatile message gets there)."""
        if topic in self._pubs:
            return bool(self._pubs[topic].get_subscription_count() > 0)
        return bool(self._subs[topic].get_publisher_count() > 0)

    def _taker(self, topic: str) -> Callable[[Any], None]:
        def take(msg: Any) -> None:
            now = time.time_ns()
            try:
                data = json.loads(msg.data)
            except json.JSONDecodeError:
                return  # not one of ours: nothing on these topics is trusted blindly
            if not isinstance(data, dict):
                return
            self.latest[topic] = data
            handler = self._handlers.get(topic)
            if handler is not None:
                handler(data, now)
        return take

    def on(self, topic: str, handler: Handler) -> None:
        """Call ``handler`` on every message taken on ``topic`` from now on."""
        self._handlers[topic] = handler

    def send(self, topic: str, data: dict[str, Any]) -> None:
        """Publish ``data`` as JSON on ``topic``."""
        self._pubs[topic].publish(String(data=json.dumps(data)))

    def handed_over(self, topic: str, timeout: float) -> bool:
        """Wait until a reader matched ``topic`` and acknowledged everything sent on it."""
        pub = self._pubs[topic]
        deadline = time.monotonic() + timeout
        while pub.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                return False
            time.sleep(_POLL)
        rest = max(0.1, deadline - time.monotonic())
        return bool(pub.wait_for_all_acked(Duration(nanoseconds=round(rest * 1e9))))

    def spin_until(self, done: Callable[[], bool], timeout: float,
                   procs: Sequence[NodeProcess] = ()) -> bool:
        """Spin until ``done()``; False after ``timeout`` s.

        :raises LaunchError: one of ``procs`` (this site's nodes) died meanwhile.
        """
        deadline = time.monotonic() + timeout
        while not done():
            for p in procs:
                if p.poll() is not None:
                    raise LaunchError(f"node '{p.name}' died during start-up (exit code "
                                      f'{p.returncode}); see {p.log}')
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=_POLL)
        return True

    def close(self) -> None:
        """Destroy the node and shut the context down."""
        self.executor.shutdown()
        self.node.destroy_node()  # type: ignore[no-untyped-call]
        try_shutdown(context=self.context)


def _qos(topic: str) -> QoSProfile:
    return _STREAM if topic in (PING_TOPIC, PONG_TOPIC) else _LATCHED
