"""The inbox: raw samples taken in batches, with the DDS arrival time, over real DDS."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.utilities import try_shutdown
from sensor_msgs.msg import JointState

from teleop_runtime.cdr import JointStateCodec, decode_joint_state
from teleop_runtime.inbox import Inbox

pytestmark = pytest.mark.ros

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)  # type: ignore[no-untyped-call]


@pytest.fixture
def nodes() -> Iterator[tuple[Node, Node]]:
    """An owner node in namespace /ns and a publishing node, on an isolated domain."""
    ctx = Context()
    rclpy.init(context=ctx, domain_id=53)
    owner = rclpy.create_node('owner', namespace='/ns', context=ctx)
    talker = rclpy.create_node('talker', context=ctx)
    try:
        yield owner, talker
    finally:
        talker.destroy_node()  # type: ignore[no-untyped-call]
        owner.destroy_node()  # type: ignore[no-untyped-call]
        try_shutdown(context=ctx)


def test_samples_are_taken_in_order_with_their_arrival_time(nodes: tuple[Node, Node]) -> None:
    """Nothing arrives through a callback; take() returns every sample once, oldest first."""
    owner, talker = nodes
    inbox = Inbox(owner, time.time_ns)
    tap = inbox.subscribe(JointState, 'remote_state', QOS)
    assert tap.topic == '/ns/remote_state'  # resolved in the owner's namespace
    assert 'owner_inbox' in owner.get_node_names()
    pub = talker.create_publisher(JointState, '/ns/remote_state', QOS)
    deadline = time.monotonic() + 10.0
    while tap.publisher_count == 0 or pub.get_subscription_count() == 0:
        assert time.monotonic() < deadline, 'not matched'
        time.sleep(0.01)
    assert tap.take() is None
    codec = JointStateCodec(['a', 'b'])
    sent = []
    for i in range(50):
        sent.append(time.time_ns())
        pub.publish(codec.encode(sent[-1], float(i), 0.0, 0.0, 0.0, 0.0, 0.0))
    time.sleep(0.3)  # taken well after arrival: the arrival time is still the DDS one
    taken_at = time.time_ns()
    got = tap.drain()
    assert len(got) == 50
    assert tap.count == 50
    assert tap.take() is None
    stamps = [decode_joint_state(data)[0] for data, _ in got]
    assert stamps == sent
    arrivals = [t for _, t in got]
    assert arrivals == sorted(arrivals)
    for stamp, arrival in zip(stamps, arrivals, strict=True):
        assert stamp <= arrival < taken_at - 100_000_000
    inbox.destroy()
    assert 'owner_inbox' not in owner.get_node_names()


def test_simulated_time_uses_the_owner_clock(nodes: tuple[Node, Node]) -> None:
    """With a clock other than the system clock the arrival is that clock at the take."""
    owner, talker = nodes
    fake_now = 42_000_000_000
    inbox = Inbox(owner, lambda: fake_now)
    tap = inbox.subscribe(JointState, '/abs/state', QOS)
    assert tap.topic == '/abs/state'
    pub = talker.create_publisher(JointState, '/abs/state', QOS)
    deadline = time.monotonic() + 10.0
    while pub.get_subscription_count() == 0:
        assert time.monotonic() < deadline, 'not matched'
        time.sleep(0.01)
    pub.publish(JointStateCodec(['a', 'b']).encode(1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    deadline = time.monotonic() + 5.0
    while (got := tap.take()) is None:
        assert time.monotonic() < deadline, 'nothing arrived'
        time.sleep(0.01)
    assert got[1] == fake_now
    inbox.destroy()
