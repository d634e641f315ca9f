"""Subscriptions taken in batches by the loop that uses them, not dispatched one callback each.

On this class of machine the cost of a message is dominated by wake-ups, not by bytes: an
executor callback costs a thread wake-up on top of the DDS receive thread's (measured: about
80 us per message at a steady 1 kHz, against 35 us when the same messages come in bursts of
10). The 1 kHz paths of the teleop nodes therefore take their input the way a ros2_control
update loop reads its interfaces: the subscriptions live on a small helper node that no executor
spins, DDS keeps the samples in the reader history (keep-last ``qos.depth``), and the node's own
loop (side stepper, channel delivery, recorder flush) takes everything that has arrived when it
runs anyway.

Each sample comes with the time DDS received it (``received_timestamp`` of the message info), so
an input is still applied at the step at which it arrived, however late the loop takes it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile

__all__ = ['Inbox', 'Tap']


def _never_called(_msg: object) -> None:  # pragma: no cover - the helper node is never spun
    raise AssertionError('an Inbox subscription was dispatched by an executor')


class Tap:
    """One raw subscription of an :class:`Inbox`; :meth:`take` returns what has arrived."""

    def __init__(self, subscription: Any, topic: str, arrival: Callable[[int], int]):
        self._sub = subscription
        self._handle = subscription.handle
        self._type = subscription.msg_type
        self._arrival = arrival
        self.topic = topic
        self.count = 0

    def take(self) -> tuple[bytes, int] | None:
        """The oldest sample not yet taken, as (serialized bytes, arrival ns), or None."""
        with self._handle:
            got = self._handle.take_message(self._type, True)
        if got is None:
            return None
        data, info = got
        self.count += 1
        return data, self._arrival(int(info['received_timestamp']))

    def drain(self) -> list[tuple[bytes, int]]:
        """Every sample that has arrived, oldest first."""
        out = []
        while (got := self.take()) is not None:
            out.append(got)
        return out

    @property
    def publisher_count(self) -> int:
        """Number of publishers matched to this subscription."""
        count: int = self._sub.get_publisher_count()
        return count


class Inbox:
    """The batch-taken subscriptions of ``owner``, on a helper node ``<owner>_inbox``.

    Topic names are resolved by ``owner`` (its namespace and remappings apply exactly as for its
    own subscriptions); the helper node takes no command-line arguments of its own, so a name is
    never remapped twice.
    """

    def __init__(self, owner: Node, now: Callable[[], int]):
        self.owner = owner
        self.node = Node(f'{owner.get_name()}_inbox', namespace=owner.get_namespace(),
                         context=owner.context, use_global_arguments=False,
                         start_parameter_services=False, enable_rosout=False)
        system_clock = now is time.time_ns
        # DDS stamps the reception with the system clock; under simulated time the arrival is
        # the node's ROS time at the take instead.
        self._arrival: Callable[[int], int] = (
            (lambda received: received if received > 0 else now()) if system_clock
            else (lambda _received: now()))
        self.taps: list[Tap] = []

    def subscribe(self, msg_type: type, topic: str, qos: QoSProfile) -> Tap:
        """Subscribe ``topic`` (resolved in the owner's namespace) raw, for batch taking."""
        full = self.owner.resolve_topic_name(topic)
        sub = self.node.create_subscription(msg_type, full, _never_called, qos, raw=True)
        tap = Tap(sub, full, self._arrival)
        self.taps.append(tap)
        return tap

    def destroy(self) -> None:
        """Destroy the helper node and its subscriptions."""
        self.node.destroy_node()  # type: ignore[no-untyped-call]
