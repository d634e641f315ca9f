"""The QoS profile of a node's data topics, from its ``qos.*`` parameters."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from teleop_runtime.node_schema import QosParams

__all__ = ['DELAYS_QOS', 'RELIABILITY', 'make_qos', 'newest_only']

RELIABILITY = {'reliable': ReliabilityPolicy.RELIABLE,
               'best_effort': ReliabilityPolicy.BEST_EFFORT}
"""The policy of each ``qos.reliability`` choice (:data:`node_schema.RELIABILITIES`)."""

DELAYS_QOS = QoSProfile(  # type: ignore[no-untyped-call]
    history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""QoS of the channel's delay records: a subscriber that joins late still gets the last 100."""


def make_qos(qos: QosParams) -> QoSProfile:
    """Keep-last profile of ``qos.depth`` with reliability ``qos.reliability``.

    The values were checked when declared (a choice, a depth in range).
    """
    return QoSProfile(  # type: ignore[no-untyped-call]
        history=HistoryPolicy.KEEP_LAST, depth=qos.depth, reliability=RELIABILITY[qos.reliability])


def newest_only(qos: QoSProfile) -> QoSProfile:
    """``qos`` with a history of one sample: a reader that only ever wants the newest."""
    return QoSProfile(  # type: ignore[no-untyped-call]
        history=HistoryPolicy.KEEP_LAST, depth=1, reliability=qos.reliability)
