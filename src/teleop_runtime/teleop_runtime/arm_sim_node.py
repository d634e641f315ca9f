"""A stand-alone simulated arm behind the ros2_control topic interface.

It speaks what a real driver speaks: it publishes ``<side>/joint_states`` (sensor_msgs/JointState:
position, velocity, the applied effort) at ``timing.publish_rate`` and takes effort commands on
``<side>/effort_controller/commands`` (std_msgs/Float64MultiArray ``[tau1, tau2]``), each held
until the next one. The arm model (``teleop_core.stepper.ArmStepper``) is integrated at
``timing.dt`` in real time with the same catch-up scheme as the side node. ``command_latency``
delays every command before it acts, to measure the latency the closed loop tolerates.
The master arm also takes the operator force (``master/operator_force``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from teleop_core.config import Side
from teleop_core.errors import SampleError
from teleop_core.stepper import ArmStepper
from teleop_core.topics import joint_names
from teleop_runtime.cdr import JointStateCodec
from teleop_runtime.clock import ros_clock_ns
from teleop_runtime.node_log import log
from teleop_runtime.node_schema import arm_sim_params
from teleop_runtime.parameters import StartTime, declare_node_params, declare_scenario
from teleop_runtime.qos import make_qos
from teleop_runtime.run_stats import CpuClock, RateStats, write_stats
from teleop_runtime.runner import run_node

__all__ = ['ArmSimNode', 'main']


class ArmSimNode(Node):
    """Simulated arm of ``side`` over topics; see the module docstring."""

    def __init__(self, side: Side, **kwargs: object):
        super().__init__(f'{side.value}_arm', **kwargs)  # type: ignore[arg-type]
        self.side = side
        self.config = declare_scenario(self)
        p = declare_node_params(self, arm_sim_params(side))
        self._cpu = CpuClock()
        self._now = ros_clock_ns(self)
        start = p['start_time_ns']
        assert isinstance(start, int)
        self._start = StartTime(self, start)
        latency = p['command_latency']
        assert isinstance(latency, float)
        self._latency_ns = round(latency * 1e9)
        timeout = p['command_timeout']
        assert isinstance(timeout, float)
        self._timeout_steps = round(timeout / self.config.dt)
        self._expires_k = -1  # step at which the held command times out (-1: none held)
        self.timeouts = 0
        self.arm = ArmStepper(self.config, side)
        self._h_ns = self.arm.h_ns
        self._pub_every = self.config.publish_every
        self._published_k = -1
        self._pending: deque[tuple[int, list[float]]] = deque()
        self._commands = RateStats()
        self._pubs = RateStats()
        self.rejected = 0
        qos = make_qos(p['qos.reliability'], p['qos.depth'])
        self._codec = JointStateCodec(joint_names(side.value))
        scratch = ArmStepper(self.config, side)
        scratch.advance(1)  # load the compiled kernel before the first tick
        self._pub = self.create_publisher(JointState, str(p['topics.joint_states']), qos)
        self.create_subscription(Float64MultiArray, str(p['topics.command']), self._on_command,
                                 qos)
        if side is Side.MASTER:
            self.create_subscription(WrenchStamped, str(p['topics.operator_force']),
                                     self._on_force, qos)
        loop = p['loop_rate']
        assert isinstance(loop, float)
        self.create_timer(1.0 / loop, self._on_tick)
        log(self).info(f'{side.value} arm simulator, command latency {latency * 1e3:g} ms')

    def _catch_up(self, now: int) -> None:
        k_due = (now - self._start.ns) // self._h_ns
        arm = self.arm
        if k_due < arm.k:
            return
        pe = self._pub_every
        while True:
            while self._pending and self._pending[0][0] <= self._start.ns + arm.t_ns:
                self._hold(self._pending.popleft()[1])
            if 0 <= self._expires_k <= arm.k:
                arm.command((0.0, 0.0))
                self._expires_k = -1
                self.timeouts += 1
            if arm.k % pe == 0 and arm.k > self._published_k:
                self._publish()
            if arm.k >= k_due:
                break
            target = min(k_due, (arm.k // pe + 1) * pe)
            if self._expires_k > arm.k:
                target = min(target, self._expires_k)
            if self._pending:
                apply_k = -(-(self._pending[0][0] - self._start.ns) // self._h_ns)
                target = min(target, max(apply_k, arm.k + 1))
            arm.advance(target - arm.k)

    def _hold(self, tau: list[float]) -> None:
        try:
            self.arm.command(tau)
        except SampleError as exc:
            self.rejected += 1
            log(self).error(str(exc), throttle_duration_sec=1.0)
            return
        if self._timeout_steps > 0:
            self._expires_k = self.arm.k + self._timeout_steps

    def _publish(self) -> None:
        arm, x = self.arm, self.arm.x
        self._pub.publish(self._codec.encode(self._start.ns + arm.t_ns, x[0], x[1], x[2], x[3],
                                             arm.tau[0], arm.tau[1]))
        self._published_k = arm.k
        self._pubs.mark(self._now())

    def _on_tick(self) -> None:
        self._catch_up(self._now())

    def _on_command(self, msg: Float64MultiArray) -> None:
        now = self._now()
        self._catch_up(now)
        data = list(msg.data)
        if len(data) != 2:
            self.rejected += 1
            log(self).error(f'effort command must have 2 elements, got {len(data)}',
                                    throttle_duration_sec=1.0)
            return
        self._commands.mark(now)
        if self._latency_ns == 0:
            self._hold(data)
        else:
            self._pending.append((now + self._latency_ns, data))

    def _on_force(self, msg: WrenchStamped) -> None:
        self._catch_up(self._now())
        self.arm.set_external_force(msg.wrench.force.x, msg.wrench.force.y)

    def stats(self) -> dict[str, object]:
        """Command and publish rates, CPU share."""
        return {'node': f'{self.side.value}_arm', 'steps': self.arm.k,
                'commands': self._commands.to_dict(), 'published': self._pubs.to_dict(),
                'rejected': self.rejected, 'command_timeouts': self.timeouts,
                'cpu': self._cpu.to_dict()}

    def close(self) -> None:
        """Write the statistics file."""
        write_stats(str(self.get_parameter('stats_file').value), self.stats())


def main(args: Sequence[str] | None = None, side: Side = Side.MASTER) -> int:
    """Entry point body shared by the two ``arm_sim`` executables."""
    return run_node(lambda: ArmSimNode(side), args)
