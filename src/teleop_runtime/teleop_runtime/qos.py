"""QoS profiles of the teleop topics, from the nodes' ``qos.*`` parameters."""

from __future__ import annotations

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from teleop_runtime.errors import NodeConfigError

__all__ = ['make_qos']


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
