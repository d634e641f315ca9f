"""A stand-alone simulated arm behind the ros2_control topic interface.

It speaks what a real driver speaks: it publishes ``<side>/joint_states`` (sensor_msgs/JointState:
position, velocity, the applied effort) at ``timing.publish_rate`` and takes effort commands on
``<side>/effort_controller/commands`` (std_msgs/Float64MultiArray ``[tau1, tau2]``) and impedance
commands on ``<side>/impedance_controller/commands`` (:mod:`teleop_core.impedance`: the law is
evaluated at every step on the arm's state), the latest of either kind held until the next one
or until ``command_timeout``. The arm model (``teleop_core.stepper.ArmStepper``)
is integrated at ``timing.dt`` in real time with the side node's catch-up scheme
(:class:`teleop_core.catch_up.CatchUp`). ``command_latency`` delays every command before it acts,
to measure the latency the closed loop tolerates. The master arm also takes the operator force
(``master/operator_force``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from teleop_core.catch_up import CatchUp
from teleop_core.config import Side
from teleop_core.errors import SampleError
from teleop_core.impedance import check_command
from teleop_core.stepper import ArmStepper, warm_kernels
from teleop_core.topics import joint_names
from teleop_runtime.cdr import JointStateCodec
from teleop_runtime.clock import ros_clock_ns
from teleop_runtime.node_log import log
from teleop_runtime.node_schema import ArmSimParams
from teleop_runtime.parameters import StartTime, declare_params, declare_scenario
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
        self.params = p = declare_params(self, ArmSimParams, side)
        self._cpu = CpuClock()
        self._now = ros_clock_ns(self)
        self._start = StartTime(self, p.start_time_ns)
        self._latency_ns = round(p.command_latency * 1e9)
        self._timeout_steps = round(p.command_timeout / self.config.dt)
        self._expires_k = -1  # step at which the held command times out (-1: none held)
        self.timeouts = 0
        self.arm = ArmStepper(self.config, side)
        self._catch_up_loop = CatchUp(self.config.publish_every)
        self._pending: deque[tuple[int, bool, list[float]]] = deque()
        """(time it acts, whether an impedance command, values) of delayed commands."""
        self._commands = RateStats()
        self.impedance_commands = 0
        self._pubs = RateStats()
        self.rejected = 0
        qos = make_qos(p.qos)
        self._codec = JointStateCodec(joint_names(side.value))
        # Load the compiled kernels before the first tick, the impedance law's included: loaded
        # at the first impedance command instead, it held that callback for about 19 ms (from a
        # warm on-disk cache), 19 periods of the arm.
        warm_kernels(self.config, side)
        self._pub = self.create_publisher(JointState, p.topics.joint_states, qos)
        self.create_subscription(Float64MultiArray, p.topics.command, self._on_command, qos)
        self.create_subscription(Float64MultiArray, p.topics.impedance_command,
                                 self._on_impedance, qos)
        if p.topics.operator_force is not None:
            self.create_subscription(WrenchStamped, p.topics.operator_force, self._on_force, qos)
        self.create_timer(1.0 / p.loop_rate, self._on_tick)
        log(self).info(f'{side.value} arm simulator, command latency '
                       f'{p.command_latency * 1e3:g} ms')

    def _catch_up(self, now: int) -> None:
        """Integrate the arm to the step due at ``now``, applying commands at their steps."""
        self._catch_up_loop.run(self.arm, (now - self._start.ns) // self.arm.h_ns, self._publish,
                                self._at_stop)

    def _at_stop(self) -> int | None:
        """Apply what is due at the current step; return the step of the next event, if any.

        Events: a delayed command starts acting, the held command times out.
        """
        arm = self.arm
        while self._pending and self._pending[0][0] <= self._start.ns + arm.t_ns:
            _, impedance, data = self._pending.popleft()
            self._hold(data, impedance)
        if 0 <= self._expires_k <= arm.k:
            arm.command((0.0, 0.0))
            self._expires_k = -1
            self.timeouts += 1
        events = [self._expires_k] if self._expires_k > arm.k else []
        if self._pending:
            # The first step at or after the time the next command acts.
            events.append(-(-(self._pending[0][0] - self._start.ns) // arm.h_ns))
        return min(events) if events else None

    def _hold(self, data: list[float], impedance: bool = False) -> None:
        try:
            if impedance:
                self.arm.command_impedance(data)
            else:
                self.arm.command(data)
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
        self._accept(now, data, False)

    def _accept(self, now: int, data: list[float], impedance: bool) -> None:
        """Hold a checked command now, or after ``command_latency``."""
        self._commands.mark(now)
        if self._latency_ns == 0:
            self._hold(data, impedance)
        else:
            self._pending.append((now + self._latency_ns, impedance, data))

    def _on_impedance(self, msg: Float64MultiArray) -> None:
        now = self._now()
        self._catch_up(now)
        data = list(msg.data)
        reason = check_command(self.config.safety, data)
        if reason is not None:
            self.rejected += 1
            log(self).error(f'impedance command refused ({reason.value}): {data}',
                            throttle_duration_sec=1.0)
            return
        self.impedance_commands += 1
        self._accept(now, data, True)

    def _on_force(self, msg: WrenchStamped) -> None:
        self._catch_up(self._now())
        try:
            self.arm.set_external_force(msg.wrench.force.x, msg.wrench.force.y)
        except SampleError as exc:  # not finite: refused and counted, the arm keeps the last
            self.rejected += 1
            log(self).error(f'operator force refused: {exc}', throttle_duration_sec=1.0)

    def stats(self) -> dict[str, object]:
        """Command and publish rates, CPU share."""
        return {'node': f'{self.side.value}_arm', 'steps': self.arm.k,
                'commands': self._commands.to_dict(), 'published': self._pubs.to_dict(),
                'impedance_commands': self.impedance_commands,
                'impedance_faults': self.arm.impedance_faults,
                'rejected': self.rejected, 'command_timeouts': self.timeouts,
                'cpu': self._cpu.to_dict()}

    def close(self) -> None:
        """Write the statistics file."""
        write_stats(self.params.stats_file, self.stats())


def main(args: Sequence[str] | None = None, side: Side = Side.MASTER) -> int:
    """Entry point body shared by the two ``arm_sim`` executables."""
    return run_node(lambda: ArmSimNode(side), args)
