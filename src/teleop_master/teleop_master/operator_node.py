"""The operator input: the configured force profile on ``master/operator_force``.

Publishes ``geometry_msgs/WrenchStamped`` (``force.x`` = f_h* of ``operator.forces`` at the
scenario time, the other components 0) at ``publish_rate``. A haptic device or a force sensor
replaces this node by publishing the same message on the same topic.
"""

from __future__ import annotations

from collections.abc import Sequence

from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node

from teleop_runtime.clock import ros_clock_ns, to_time
from teleop_runtime.node_log import log
from teleop_runtime.node_schema import OperatorParams
from teleop_runtime.parameters import StartTime, declare_params, declare_scenario
from teleop_runtime.qos import make_qos
from teleop_runtime.run_stats import CpuClock, RateStats, write_stats
from teleop_runtime.runner import run_node

__all__ = ['OperatorNode', 'main']


class OperatorNode(Node):
    """Publishes the stepwise operator force profile of the scenario."""

    def __init__(self, **kwargs: object):
        super().__init__('operator', **kwargs)  # type: ignore[arg-type]
        self.config = declare_scenario(self)
        self.params = p = declare_params(self, OperatorParams)
        self._start = StartTime(self, p.start_time_ns)
        self._now = ros_clock_ns(self)
        self._cpu = CpuClock()
        self._pubs = RateStats()
        self._msg = WrenchStamped()
        self._msg.header.frame_id = p.frame_id
        self._pub = self.create_publisher(WrenchStamped, p.topics.operator_force, make_qos(p.qos))
        self.create_timer(1.0 / p.publish_rate, self._on_tick)
        log(self).info(f'operator profile at {p.publish_rate:g} Hz on {p.topics.operator_force}')

    def _on_tick(self) -> None:
        now = self._now()
        if now < self._start.ns:
            return
        self._msg.header.stamp = to_time(now)
        self._msg.wrench.force.x = float(self.config.operator.force_at((now - self._start.ns)
                                                                       * 1e-9))
        self._pub.publish(self._msg)
        self._pubs.mark(now)

    def close(self) -> None:
        """Write the statistics file."""
        write_stats(self.params.stats_file,
                    {'node': 'operator', 'published': self._pubs.to_dict(),
                     'cpu': self._cpu.to_dict()})


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run teleop_master operator``."""
    return run_node(OperatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
