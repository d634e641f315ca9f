"""The side node: one implementation for the master and the slave, with two arm backends.

The arm and its controller step together at ``timing.dt``; the loop between them never waits on
DDS, because a sampled controller needs a period below about 2 lambda_min(M) / k (1.3 ms at
k = 100, 0.4 ms at k = 300; docs/driver.md). This module holds what both backends share: the
parameters, the stepper, the inputs (remote samples and, on the master, the operator force, each
taken with the time DDS received it, :mod:`teleop_runtime.inbox`), ``<side>/controller_state``
(std_msgs/Float64MultiArray, layout :data:`CONTROLLER_STATE_FIELDS`), the statistics and the
shutdown.

The backend (parameter ``arm``) moves the stepper:

* ``sim`` (:mod:`teleop_runtime.sim_backend`): the built-in arm model on a loop thread, publishing
  ``<side>/joint_states``;
* ``driver`` (:mod:`teleop_runtime.driver_backend`): an external arm over the ros2_control topic
  interface, one command on ``<side>/effort_controller/commands`` per measurement.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from teleop_core.config import Side
from teleop_core.controller import O_E, O_R, O_SAT, O_SIG2, O_TAU
from teleop_core.delay_changes import DelayChange, DelayChangeError, line_feeding
from teleop_core.plausibility import (
    Reason,
    operator_force_gate,
    remote_max_age_ns,
    remote_state_gate,
)
from teleop_core.stepper import SideStepper, warm_kernels
from teleop_core.topics import CONTROLLER_STATE_FIELDS, DIAGNOSTICS_TOPIC
from teleop_runtime.cdr import decode_joint_state
from teleop_runtime.clock import ros_clock_ns
from teleop_runtime.diagnostics import DIAGNOSTICS_PERIOD_S, diagnostic_array, status_level
from teleop_runtime.driver_backend import DriverBackend
from teleop_runtime.guarded_stepper import GuardedStepper
from teleop_runtime.inbox import Inbox
from teleop_runtime.link_stats import LinkStats
from teleop_runtime.node_log import log
from teleop_runtime.node_schema import SideParams
from teleop_runtime.parameters import StartTime, declare_params, declare_scenario
from teleop_runtime.qos import DELAYS_QOS, make_qos
from teleop_runtime.refusals import Refusals
from teleop_runtime.run_stats import CpuClock, RateStats, write_stats
from teleop_runtime.runner import NodeThread, RMWError, run_node
from teleop_runtime.side_mode import Mode, ModeSupervisor, Watchdog
from teleop_runtime.sim_backend import SimBackend

__all__ = ['SideBackend', 'SideNode', 'main']


class SideBackend(Protocol):
    """What moves the stepper of a :class:`SideNode`: the sim or the driver backend."""

    threads: list[NodeThread]
    """Worker threads, started by :meth:`start` and ended by :meth:`stop`."""

    def start(self) -> None:
        """Start running (the node is complete)."""

    def at_input(self, arrival_ns: int) -> None:
        """Called before an input that arrived at ``arrival_ns`` is applied."""

    def stats(self) -> dict[str, object]:
        """The backend's own statistics."""

    def stop(self) -> None:
        """Stop running; the stepper is left as it is."""


class SideNode(Node):
    """Side node of ``side``; see the module docstring."""

    def __init__(self, side: Side, **kwargs: object):
        super().__init__(side.value, **kwargs)  # type: ignore[arg-type]
        self.side = side
        self.config = declare_scenario(self)
        self.params = declare_params(self, SideParams, side)
        self.now = ros_clock_ns(self)
        self.start_time = StartTime(self, self.params.start_time_ns)
        self.stepper = SideStepper(self.config, side, builtin_operator=False)
        self.qos = make_qos(self.params.qos)
        # Loaded now (about a second from the on-disk cache), not in the first tick, where it
        # would stall the loop and burst a second of samples.
        warm_kernels(self.config, side)
        self._cpu = CpuClock()
        self.ticks = RateStats()
        """Passes of the backend: loop cycles (sim) or measurements used (driver)."""
        self.published = RateStats()
        """Samples published: joint_states (sim) or commands (driver)."""
        delay_ns = round(self.config.line_delay_to(side) * 1e9)  # what the channel gives
        self.link = LinkStats(delay_ns, self.config.publish_every * self.stepper.h_ns)
        self._init_safety(side)
        topics = self.params.topics
        self._cs_every = max(1, round(self.config.publish_rate
                                      / self.params.controller_state_rate))
        self._cs = Float64MultiArray()
        n = len(CONTROLLER_STATE_FIELDS)
        self._cs.layout.dim = [MultiArrayDimension(label=','.join(CONTROLLER_STATE_FIELDS),
                                                   size=n, stride=n)]
        self._cs_pub = self.create_publisher(Float64MultiArray, topics.controller_state,
                                             self.qos)
        self._inbox = Inbox(self, self.now)
        self._remote = self._inbox.subscribe(JointState, topics.remote_state, self.qos)
        self._line = line_feeding(side.value)
        self._delays = self._inbox.subscribe(DiagnosticStatus, topics.delays, DELAYS_QOS)
        self._operator = (None if topics.operator_force is None else
                          self._inbox.subscribe(WrenchStamped, topics.operator_force, self.qos))
        self.backend: SideBackend = (SimBackend(self) if self.params.arm == 'sim'
                                     else DriverBackend(self))
        self.threads = self.backend.threads
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        self._log_start()
        self.backend.start()

    def _init_safety(self, side: Side) -> None:
        """The entry checks, the mode supervisor and the link watchdog (``safety.*``)."""
        safety = self.config.safety
        self.refusals = Refusals()
        # A remote sample older than the delay plus the timeout is stale on arrival; the side
        # holds once its newest remote sample is that old (scenario time of the stamps).
        self._remote_gate = remote_state_gate(self.config, side)
        self._force_gate = operator_force_gate(self.config)
        self.link_watch = Watchdog(self._link_limit_ns)
        self.supervisor = ModeSupervisor(safety, self.config.controller.torque_limit)
        self.guarded = GuardedStepper(self.stepper, self.supervisor, self.link_watch,
                                      self.mode_changed)
        self._reported_refusals = 0

    @property
    def _link_limit_ns(self) -> int:
        """Age limit of a remote sample (ns): the line's delay plus ``safety.remote_timeout``."""
        limit = self._remote_gate.max_age_ns
        assert limit is not None  # a remote gate always has one
        return limit

    def _log_start(self) -> None:
        c, start = self.config, self.start_time
        log(self).info(
            f'{self.side.value} side, arm={self.params.arm}, step {c.dt * 1e3:g} ms, '
            f'publish {c.publish_rate:g} Hz, loop {self.params.loop_rate:g} Hz, gains '
            f'{c.gains}, ' + (f'start in {(start.ns - self.now()) * 1e-9:.2f} s' if start.is_set
                              else 'waiting for start_time_ns'))

    def step_due(self, t_ns: int) -> int:
        """The step that is due at ROS time ``t_ns`` (negative before the start)."""
        return (t_ns - self.start_time.ns) // self.stepper.h_ns

    # ---- inputs ------------------------------------------------------------------------------
    def take_inputs(self, now: int) -> int:
        """Apply every input that has arrived, oldest first; return the latest arrival.

        The backend sees each arrival first (:meth:`SideBackend.at_input`: the sim backend
        advances the stepper to it, so that the input is held from its arrival step). Returns
        the latest arrival time, at least ``now``.
        """
        for data, _ in self._delays.drain():
            self._apply_delay(data)
        events: list[tuple[int, bool, bytes]] = [(t, True, d) for d, t in self._remote.drain()]
        if self._operator is not None:
            events += [(t, False, d) for d, t in self._operator.drain()]
        if len(events) > 1:
            events.sort(key=lambda e: e[0])
        for t, remote, data in events:
            self.backend.at_input(t)
            if remote:
                self._apply_remote(data, t)
            else:
                self._apply_operator(data, t)
            now = max(now, t)
        return now

    def refuse(self, source: str, reason: str, detail: str) -> None:
        """Count a refused sample of ``source`` and log it (throttled: one line a second)."""
        self.refusals.count(source, reason)
        log(self).error(f'{source} sample refused ({reason}): {detail}',
                        throttle_duration_sec=1.0)

    def _apply_remote(self, data: bytes, arrival: int) -> None:
        try:
            stamp, q, qd, _ = decode_joint_state(data)
        except ValueError as exc:
            self.link.refused += 1
            self.refuse('remote_state', 'malformed', str(exc))
            return
        reason = self._remote_gate.check_state(stamp, arrival, q, qd)
        if reason is Reason.NOT_MONOTONIC:
            self.link.out_of_order(stamp)
        if reason is not None:
            self.link.refused += 1
            self.refuse('remote_state', reason, f'stamp {stamp} ns (arrived {arrival} ns), '
                        f'q {q}, qd {qd}')
            return
        self.stepper.receive(stamp - self.start_time.ns, q, qd)
        self.link.arrive(stamp, arrival)
        self.link_watch.feed(stamp - self.start_time.ns)

    def _apply_delay(self, data: bytes) -> None:
        """A delay record of the channel: the stats and the staleness limit follow its line."""
        try:
            msg = deserialize_message(data, DiagnosticStatus)
            change = DelayChange.from_values({kv.key: kv.value for kv in msg.values})
        except (RMWError, DelayChangeError) as exc:
            self.refuse('delays', 'malformed', str(exc))
            return
        if change.line != self._line:
            return
        delay_ns = round(change.line_new_s * 1e9)
        self.link.set_delay(change.time_ns, delay_ns)
        self._remote_gate.max_age_ns = remote_max_age_ns(self.config, delay_ns)
        self.link_watch.limit_ns = self._link_limit_ns
        self.stepper.set_remote_delay(change.new_s)  # the view is the new delay late
        log(self).info(f'delay in force: {change.message()} (staleness limit '
                       f'{self._link_limit_ns * 1e-6:g} ms)')

    def _apply_operator(self, data: bytes, arrival: int) -> None:
        try:
            msg = deserialize_message(data, WrenchStamped)
        except RMWError as exc:
            self.refuse('operator_force', 'malformed', str(exc))
            return
        f = msg.wrench.force
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        # No age limit: an operator force is held until the next one, whenever it was sent;
        # its stamps must advance.
        reason = self._force_gate.check_force(stamp, arrival, (f.x, f.y))
        if reason is not None:
            self.refuse('operator_force', reason, f'force ({f.x:g}, {f.y:g}) N, stamp {stamp}')
            return
        self.stepper.set_external_force(f.x, f.y)

    def mode_changed(self, mode: Mode, t_ns: int) -> None:
        """Log a change of mode (scenario time ``t_ns``)."""
        age = self.link_watch.age_ns(t_ns) * 1e-6
        text = (f'mode {mode.name.lower()} at t = {t_ns * 1e-9:.3f} s (newest remote sample '
                f'{age:.1f} ms old, limit {self._link_limit_ns * 1e-6:g} ms)')
        if mode is Mode.FAULT:
            log(self).error(text + ': the controller gave a non-finite torque; holding for '
                            'the rest of the run')
        elif mode is Mode.HOLD:
            log(self).warning(text + ': holding')
        else:
            log(self).info(text + ': tracking again')

    # ---- outputs -----------------------------------------------------------------------------
    def sample_published(self) -> None:
        """Account a sample the backend published; every few, publish controller_state."""
        self.published.mark(self.now())
        if self.published.count % self._cs_every == 0:
            st = self.stepper
            o = st.out
            theta, d = st.estimates
            self._cs.data = [max(0.0, st.t - self.config.dt), o[O_R], o[O_R + 1], o[O_E],
                             o[O_E + 1], theta, d, o[O_SIG2], o[O_TAU], o[O_TAU + 1], o[O_SAT],
                             float(self.supervisor.mode)]
            self._cs_pub.publish(self._cs)

    def _publish_diagnostics(self) -> None:
        """One DiagnosticStatus: OK tracking, WARN holding or refusing, ERROR in fault."""
        mode = self.supervisor.mode
        refused = self.refusals.total
        level = status_level(mode, refused > self._reported_refusals)
        self._reported_refusals = refused
        t_ns = self.stepper.t_ns
        values = {'mode': mode.name.lower(),
                  'link_age_ms': f'{self.link_watch.age_ns(t_ns) * 1e-6:.1f}',
                  'link_limit_ms': f'{self._link_limit_ns * 1e-6:g}', 'refused': str(refused),
                  **{f'refused.{r}': str(n) for r, n in sorted(self.refusals.by_reason.items())}}
        self._diag_pub.publish(diagnostic_array(
            self.now(), self.get_fully_qualified_name(), level,
            f'{mode.name.lower()}, {refused} samples refused', values))

    # ---- shutdown ----------------------------------------------------------------------------
    def stats(self) -> dict[str, object]:
        """Achieved rates, CPU share and link statistics of this run."""
        k = self.stepper.k
        start = self.start_time
        wall = max(1e-9, (self.now() - start.ns) * 1e-9) if start.is_set else 1.0
        return {
            'node': self.side.value, 'arm': self.params.arm, 'steps': k,
            'step_rate_hz': k / wall if k else 0.0, **self.backend.stats(),
            'ticks': self.ticks.to_dict(), 'published': self.published.to_dict(),
            'remote': self.link.to_dict(), 'cpu': self._cpu.to_dict(),
            'taken': {tap.topic: tap.count for tap in self._inbox.taps},
            'refused': self.refusals.to_dict(), 'safety': self._safety_stats(),
        }

    def _safety_stats(self) -> dict[str, object]:
        """The mode, its changes and the oldest the newest remote sample got."""
        sup = self.supervisor
        return {'mode': sup.mode.name.lower(), 'transitions': sup.transitions,
                'max_link_age_ms': self.link_watch.max_age_ns * 1e-6,
                'link_limit_ms': self._link_limit_ns * 1e-6}

    def close(self) -> None:
        """Stop the backend, write the statistics file and log a one-line summary."""
        self.backend.stop()
        write_stats(self.params.stats_file, self.stats())
        self._inbox.destroy()
        link = self.link
        print(f'[{self.side.value}] steps {self.stepper.k}, remote received {link.count}, '
              f'lost {link.lost}, reordered {link.reordered}, refused {self.refusals.total}, '
              f'mode {self.supervisor.mode.name.lower()}', flush=True)


def main(args: Sequence[str] | None = None, side: Side = Side.MASTER) -> int:
    """Entry point body shared by ``master`` and ``slave``."""
    return run_node(lambda: SideNode(side), args)
