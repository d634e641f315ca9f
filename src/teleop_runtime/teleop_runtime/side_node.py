"""The side node: one implementation for the master and the slave.

The arm and its controller step together in this process at ``timing.dt`` (PAPER_NOTES: the
loop between an arm and its controller must never wait on DDS). In ``sim`` mode a loop thread
wakes on a ``loop_rate`` grid, the way a ros2_control update loop does: it takes every input that
has arrived since its last pass (:mod:`teleop_runtime.inbox`: remote samples and the operator
force, each with the time DDS received it), advances the stepper to each input's arrival step and
applies it there, then advances to the step the ROS clock says is due. Jitter is caught up
without drift and each input is held from the step at which it arrived, however late the loop
took it; the executor thread only serves parameters.

Backends (parameter ``arm``):

* ``sim``: the built-in arm model; publishes ``<side>/joint_states`` at ``timing.publish_rate``,
  stamped with the step time of the sample.
* ``driver``: an external arm over the ros2_control topic interface; the controller runs once per
  received ``<side>/joint_states`` and publishes the effort on
  ``<side>/effort_controller/commands``.

Both publish ``<side>/controller_state`` (std_msgs/Float64MultiArray, layout
:data:`CONTROLLER_STATE_FIELDS`) and subscribe ``<side>/remote_state``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from teleop_core.config import Side
from teleop_core.controller import O_E, O_R, O_SAT, O_SIG2, O_TAU
from teleop_core.errors import SampleError
from teleop_core.stepper import SideStepper, warm_kernels
from teleop_core.topics import CONTROLLER_STATE_FIELDS, joint_names
from teleop_core.validate import vec2
from teleop_runtime.cdr import JointStateCodec, decode_joint_state
from teleop_runtime.clock import ros_clock_ns
from teleop_runtime.inbox import Inbox
from teleop_runtime.node_log import log
from teleop_runtime.node_schema import side_params
from teleop_runtime.parameters import StartTime, declare_node_params, declare_scenario
from teleop_runtime.qos import make_qos
from teleop_runtime.run_stats import CpuClock, RateStats, listed, prefaulted, summary, write_stats
from teleop_runtime.runner import NodeThread, run_node

__all__ = ['SideNode', 'main']

_DRIVER_DRAIN_PERIOD = 0.05
"""Driver mode: period of the timer that takes the inputs while no measurement arrives, s."""

_MAX_PREDICTION_STEPS = 40
"""Longest prediction of a measurement in driver mode (40 steps = 10 ms at the default dt)."""



class LinkStats:
    """Delay, loss and order of the samples arriving on ``remote_state``."""

    def __init__(self, expected_delay_ns: int, period_ns: int, capacity: int = 1 << 19):
        self.expected_ns = expected_delay_ns
        self.period_ns = period_ns
        self._err = prefaulted(capacity)
        self._stamp = prefaulted(capacity)
        self.count = 0
        self.lost = 0
        self.reordered = 0
        self.duplicates = 0
        self.refused = 0
        self._last = -1

    def arrive(self, stamp: int, now: int) -> None:
        """Account one sample stamped ``stamp`` arriving at ``now``."""
        if self.count < self._err.size:
            self._err[self.count] = now - stamp - self.expected_ns
            self._stamp[self.count] = stamp
        self.count += 1
        if self._last >= 0:
            if stamp < self._last:
                self.reordered += 1
            elif stamp == self._last:
                self.duplicates += 1
            else:
                self.lost += max(0, round((stamp - self._last) / self.period_ns) - 1)
        self._last = max(self._last, stamp)

    def to_dict(self) -> dict[str, object]:
        """Return the counts and the delay error (measured - configured) in ms.

        ``late`` lists [stamp ns, error ms] of every sample more than 1 ms off (at most
        :data:`teleop_runtime.run_stats.LISTED_MAX`), for the launcher to match against host stalls.
        """
        n = min(self.count, self._err.size)
        err = self._err[:n] * 1e-6
        return {'worst': listed(self._stamp, err, np.argsort(-np.abs(err))[:5]),
                'late': listed(self._stamp, err, np.abs(err) > 1.0),
                'received': self.count, 'lost': self.lost, 'reordered': self.reordered,
                'duplicates': self.duplicates, 'refused': self.refused,
                'expected_delay_ms': self.expected_ns * 1e-6,
                'delay_error_ms': summary(err)}


class SideNode(Node):
    """Side node of ``side``; see the module docstring."""

    def __init__(self, side: Side, **kwargs: object):
        super().__init__(side.value, **kwargs)  # type: ignore[arg-type]
        self.side = side
        self.config = declare_scenario(self)
        p = declare_node_params(self, side_params(side))
        self._now = ros_clock_ns(self)
        self._mode = str(p['arm'])
        self._sim = self._mode == 'sim'
        now = self._now()
        start = p['start_time_ns']
        assert isinstance(start, int)
        self._start = StartTime(self, start)
        self.stepper = SideStepper(self.config, side, builtin_operator=False)
        self._h_ns = self.stepper.h_ns
        self._pub_every = self.config.publish_every
        period_ns = self._pub_every * self._h_ns
        rate = p['controller_state_rate']
        assert isinstance(rate, float)
        self._cs_every = max(1, round(self.config.publish_rate / rate))
        self._published_k = -1
        qos = make_qos(p['qos.reliability'], p['qos.depth'])
        topic = {k.removeprefix('topics.'): str(v) for k, v in p.items()
                 if k.startswith('topics.')}
        self._codec = JointStateCodec(joint_names(side.value))
        # Loaded now (about a second from the on-disk cache), not in the first tick, where it
        # would stall the loop and burst a second of samples.
        warm_kernels(self.config, side)
        self._cpu = CpuClock()
        self._cs = Float64MultiArray()
        self._cs.layout.dim = [MultiArrayDimension(
            label=','.join(CONTROLLER_STATE_FIELDS), size=len(CONTROLLER_STATE_FIELDS),
            stride=len(CONTROLLER_STATE_FIELDS))]
        self._cs_pub = self.create_publisher(Float64MultiArray, topic['controller_state'], qos)
        self._link = LinkStats(round(self.config.delay_to(side) * 1e9), period_ns)
        self._ticks = RateStats()
        self._pubs = RateStats()
        self._max_chunk = 0
        self._max_lag_ns = 0
        self._late_inputs = 0
        self._max_late_ns = 0
        self._inbox = Inbox(self, self._now)
        self._remote = self._inbox.subscribe(JointState, topic['remote_state'], qos)
        self._operator = (self._inbox.subscribe(WrenchStamped, topic['operator_force'], qos)
                          if side is Side.MASTER else None)
        self._running = True
        self.threads: list[NodeThread] = []
        loop = p['loop_rate']
        assert isinstance(loop, float)
        if self._sim:
            self._state_pub = self.create_publisher(JointState, topic['joint_states'], qos)
            self._loop_ns = round(1e9 / loop)
            self.threads.append(NodeThread(self.context, self._loop, f'{side.value}-loop'))
        else:
            self._cmd = Float64MultiArray()
            lead = p['driver_prediction_lead']
            assert isinstance(lead, float)
            self._lead_ns = round(lead * 1e9)
            self._h_s = self._h_ns * 1e-9
            self._refused_measurements = 0
            self._cmd_pub = self.create_publisher(Float64MultiArray, topic['command'], qos)
            self.create_subscription(JointState, topic['joint_states'], self._on_measured, qos,
                                     raw=True)
            # Without measurements nothing else takes the inputs; keep the held samples fresh
            # and the reader history from overflowing while the driver is silent.
            self.create_timer(_DRIVER_DRAIN_PERIOD, lambda: self._take_inputs(self._now()))
        log(self).info(
            f'{side.value} side, arm={self._mode}, step {self.config.dt * 1e3:g} ms, '
            f'publish {self.config.publish_rate:g} Hz, loop {loop:g} Hz, gains '
            f'{self.config.gains}, ' + (
                f'start in {(self._start.ns - now) * 1e-9:.2f} s' if self._start.is_set
                else 'waiting for start_time_ns'))
        for thread in self.threads:
            thread.start()

    # ---- inputs ------------------------------------------------------------------------------
    def _take_inputs(self, now: int) -> int:
        """Apply every input that has arrived, oldest first.

        In sim mode the stepper is first advanced to each input's arrival step, so the input is
        held from there (inputs from before the scenario start are held from step 0); in driver
        mode the last one is simply held for the next command. Returns the latest arrival time
        (at least ``now``), to which the sim loop then catches up.
        """
        events: list[tuple[int, bool, bytes]] = [(t, True, d) for d, t in self._remote.drain()]
        if self._operator is not None:
            events += [(t, False, d) for d, t in self._operator.drain()]
        if len(events) > 1:
            events.sort(key=lambda e: e[0])
        for t, remote, data in events:
            if self._sim and t >= self._start.ns:
                self._catch_up(t)
                late = self.stepper.t_ns - (t - self._start.ns)
                if late > self._h_ns:
                    # Taken after the stepper passed its arrival: held from the next step.
                    self._late_inputs += 1
                    self._max_late_ns = max(self._max_late_ns, late)
            if remote:
                self._apply_remote(data, t)
            else:
                self._apply_operator(data)
            now = max(now, t)
        return now

    def _apply_remote(self, data: bytes, arrival: int) -> None:
        try:
            stamp, q, qd, _ = decode_joint_state(data)
            self.stepper.receive(stamp - self._start.ns, q, qd)
        except (ValueError, SampleError) as exc:
            self._link.refused += 1
            log(self).error(f'remote_state sample refused: {exc}', throttle_duration_sec=1.0)
            return
        self._link.arrive(stamp, arrival)

    def _apply_operator(self, data: bytes) -> None:
        try:
            msg = deserialize_message(data, WrenchStamped)
            self.stepper.set_external_force(msg.wrench.force.x, msg.wrench.force.y)
        except SampleError as exc:
            log(self).error(f'operator_force refused: {exc}', throttle_duration_sec=1.0)

    # ---- sim backend -------------------------------------------------------------------------
    def _due(self, now: int) -> int:
        return (now - self._start.ns) // self._h_ns

    def _catch_up(self, now: int) -> None:
        """Advance to the last step due at ``now``, publishing every sample boundary crossed."""
        k_due = self._due(now)
        st = self.stepper
        if k_due < st.k:
            return
        self._max_chunk = max(self._max_chunk, k_due - st.k)
        pe = self._pub_every
        while True:
            if st.k % pe == 0 and st.k > self._published_k:
                self._publish_sample()
            if st.k >= k_due:
                break
            st.advance(min(k_due, (st.k // pe + 1) * pe) - st.k)
        self._max_lag_ns = max(self._max_lag_ns, now - self._start.ns - st.t_ns)

    def _publish_sample(self) -> None:
        st = self.stepper
        s, o = st.state, st.out
        self._state_pub.publish(self._codec.encode(
            self._start.ns + st.t_ns, s[0], s[1], s[2], s[3], o[O_TAU], o[O_TAU + 1]))
        self._published_k = st.k
        self._pubs.mark(self._now())
        self._after_sample()

    def _after_sample(self) -> None:
        if self._pubs.count % self._cs_every == 0:  # _pubs.mark ran for this sample
            st = self.stepper
            o = st.out
            theta, d = st.estimates
            self._cs.data = [max(0.0, st.t - self.config.dt), o[O_R], o[O_R + 1], o[O_E],
                             o[O_E + 1], theta, d, o[O_SIG2], o[O_TAU], o[O_TAU + 1], o[O_SAT]]
            self._cs_pub.publish(self._cs)

    def _cycle(self) -> None:
        """One pass of the loop: take the inputs, then advance to the clock."""
        now = self._now()
        self._ticks.mark(now)
        self._catch_up(self._take_inputs(now))

    def _loop(self) -> None:
        """The sim-mode loop thread: wake on the ``loop_rate`` grid from the start, cycle."""
        period = self._loop_ns
        while self._running and self.context.ok():
            if not self._start.is_set:
                self._take_inputs(self._now())
                time.sleep(0.01)
                continue
            self._cycle()
            now = self._now()
            wake = self._start.ns + ((now - self._start.ns) // period + 1) * period
            # Capped so that a jump of a simulated clock cannot put the loop to sleep.
            time.sleep(min(wake - now, period) * 1e-9)

    # ---- driver backend ----------------------------------------------------------------------
    def _on_measured(self, data: bytes) -> None:
        now = self._now()
        self._take_inputs(now)
        try:
            stamp, q_raw, qd_raw, _ = decode_joint_state(data)
            q, qd = vec2(q_raw, 'measured q'), vec2(qd_raw, 'measured qd')
        except (ValueError, SampleError) as exc:
            self._refused_measurements += 1
            log(self).error(f'measurement refused: {exc}', throttle_duration_sec=1.0)
            return
        if stamp < self._start.ns:
            return
        self._ticks.mark(now)
        st = self.stepper
        k_meas = self._due(stamp)
        k_target = k_meas
        if self._lead_ns >= 0:
            k_act = self._due(now + self._lead_ns)
            if k_act - k_meas <= _MAX_PREDICTION_STEPS:
                # Predict the arm to when this command will act (measurement age plus the
                # expected command transit), integrating the arm model under the torque it holds
                # meanwhile. A measurement older than that (a backlog after a stall) is used as
                # it is.
                if k_act > k_meas:
                    x = np.concatenate((q, qd))
                    st.arm.advance(x, st.out[O_TAU:O_TAU + 2], k_meas, k_act - k_meas, self._h_s)
                    q, qd = x[:2], x[2:]
                    k_target = k_act
                self._max_chunk = max(self._max_chunk, k_act - k_meas)
        tau = st.control(q, qd, max(1, k_target - st.k))
        self._cmd.data = [float(tau[0]), float(tau[1])]
        self._cmd_pub.publish(self._cmd)
        self._pubs.mark(self._now())
        self._after_sample()

    # ---- shutdown ----------------------------------------------------------------------------
    def stats(self) -> dict[str, object]:
        """Achieved rates, CPU share and link statistics of this run."""
        wall = max(1e-9, (self._now() - self._start.ns) * 1e-9) if self._start.is_set else 1.0
        return {
            'node': self.side.value, 'arm': self._mode, 'steps': self.stepper.k,
            'step_rate_hz': self.stepper.k / wall if self.stepper.k else 0.0,
            'max_steps_per_tick': self._max_chunk, 'max_lag_ms': self._max_lag_ns * 1e-6,
            'late_inputs': self._late_inputs, 'max_input_lateness_ms': self._max_late_ns * 1e-6,
            **({} if self._sim else {'refused_measurements': self._refused_measurements}),
            'ticks': self._ticks.to_dict(), 'published': self._pubs.to_dict(),
            'remote': self._link.to_dict(), 'cpu': self._cpu.to_dict(),
            'taken': {tap.topic: tap.count for tap in self._inbox.taps},
        }

    def close(self) -> None:
        """Stop the loop, write the statistics file and log a one-line summary."""
        self._running = False
        for thread in self.threads:
            if thread.is_alive():
                thread.join(timeout=2.0)
        stats = self.stats()
        path = self.get_parameter('stats_file').value
        write_stats(str(path), stats)
        self._inbox.destroy()
        link = stats['remote']
        assert isinstance(link, dict)
        print(f'[{self.side.value}] steps {self.stepper.k}, remote received {link["received"]}, '
              f'lost {link["lost"]}, reordered {link["reordered"]}', flush=True)


def main(args: Sequence[str] | None = None, side: Side = Side.MASTER) -> int:
    """Entry point body shared by ``master`` and ``slave``."""
    return run_node(lambda: SideNode(side), args)
