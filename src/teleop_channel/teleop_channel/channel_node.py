"""The delay channel: each side's joint_states delivered on the other side's remote_state.

A sample stamped ``s`` on ``master/joint_states`` is published on ``slave/remote_state`` at ROS
time ``s + T_m`` (``channel.forward_delay``), and a sample of ``slave/joint_states`` on
``master/remote_state`` at ``s + T_s`` (``channel.backward_delay``), each less the receiver's
reconstruction lead (one sample period with ``timing.reconstruction: interpolate``, which reads
one period late: :meth:`teleop_core.config.TeleopConfig.line_delay_to`). Messages travel as the
serialized bytes received (raw subscriptions and raw publishing), so the header stamp is the
original one and the receiver can measure the delay it actually got. Each line is a
:class:`teleop_core.delay_fifo.DelayFifo`: a sample is never released before the one ahead of it,
so order is preserved even while a delay changes.

Delivery runs in a dedicated thread sleeping to the due time of the head sample, not in an
executor timer, so its accuracy is the thread wake-up latency (tens of microseconds), not the
timer period. The same thread takes the input samples (:mod:`teleop_runtime.inbox`) each time it
wakes, and at least every ``input_poll_period``, so the inputs cost no executor wake-up of their
own; a sample is taken well before it is due as long as the delays exceed that period plus the
sender's publication latency.

The channel never trusts a sender's clock for its schedule: a sample stamped more than
``safety.future_tolerance`` ahead of the channel's clock, or older on arrival than the line's delay
plus ``safety.remote_timeout`` (it would be stale at the receiver), is dropped and counted; so is
one released later than that after its due time, and one arriving at a line that holds
``queue_limit`` samples. The delays change at run time only through a parameter update
(``ros2 param set /channel channel.forward_delay 0.2``), which must pass the same certificate as
at start (:mod:`teleop_channel.delay_gate`) unless ``allow_uncertified`` is 1; it is logged and
published on ``topics.delays`` (reliable, transient-local), where the line's delay at start is
published too (:class:`teleop_core.delay_changes.DelayChange`).

With ``channel.impairment.*`` active, each accepted sample meets the fate that
:mod:`teleop_core.impairments` gives its index on its line (the offline simulator draws the same):
it is dropped (counted as ``impaired_lost``) or queued with its extra delay (jitter and profile),
in order or, with ``reorder``, by its own due time.
"""

from __future__ import annotations

import functools
import os
import threading
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from teleop_channel.delay_gate import certify_delays
from teleop_channel.line_stats import LineStats
from teleop_core.config import Side, TeleopConfig
from teleop_core.delay_changes import DelayChange
from teleop_core.delay_fifo import DelayFifo, next_due, pop_due
from teleop_core.errors import ConfigError
from teleop_core.impairments import LINES, FateStream
from teleop_core.plausibility import check_stamp, remote_max_age_ns
from teleop_core.schema import SCHEMA
from teleop_runtime.cdr import header_stamp_ns
from teleop_runtime.clock import ros_clock_ns
from teleop_runtime.inbox import Inbox, Tap
from teleop_runtime.node_log import log
from teleop_runtime.node_schema import ChannelParams
from teleop_runtime.parameters import declare_params, declare_scenario, validate_updates
from teleop_runtime.qos import DELAYS_QOS, make_qos
from teleop_runtime.refusals import Refusals
from teleop_runtime.run_stats import CpuClock, write_stats
from teleop_runtime.runner import NodeThread, run_node

__all__ = ['DELAY_PARAMS', 'DELAY_UPDATE_RULE', 'ChannelNode', 'delivery_pins', 'main']

DELAY_PARAMS = ('channel.forward_delay', 'channel.backward_delay')
DELAY_UPDATE_RULE = ('settable at run time; a value the LMI delay certificate does not cover '
                     '(with the running gains) is refused with its verdict unless '
                     'allow_uncertified is 1; an accepted change is logged and published on '
                     'the delays topic')
"""What ``ros2 param describe /channel channel.forward_delay`` adds to the description."""


@dataclass
class _Line:
    """One direction of the channel: its input, its queue, its output and their statistics."""

    name: str
    delay_param: str
    tap: Tap
    fifo: DelayFifo[bytes]
    pub: Publisher
    stats: LineStats
    refusals: Refusals
    fates: FateStream | None
    """The line's impairment fates by sample index (None: no impairment)."""
    receiver: Side

    def to_dict(self) -> dict[str, object]:
        """The line's statistics, its refusals, its queue and its current delay."""
        return {**self.stats.to_dict(), 'refused': self.refusals.to_dict(),
                'pending': len(self.fifo),
                'max_queue': self.fifo.max_len, 'line_delay_ms': self.fifo.delay_ns * 1e-6}


def delivery_pins(count: int, cpus: Iterable[int]) -> list[int | None]:
    """CPU of each delivery thread: one thread per CPU, at most ``count`` (``None``: unpinned).

    A second thread on a CPU that already has one could not wake while that CPU is stalled
    either, so there are never more threads than CPUs; a single thread is left unpinned.
    """
    allowed = sorted(cpus)
    if count < 1 or not allowed:
        raise ValueError(f'need at least one thread and one CPU (count {count}, cpus {allowed})')
    n = min(count, len(allowed))
    return [None] if n == 1 else list[int | None](allowed[:n])


class ChannelNode(Node):
    """Constant-delay channel between the two sides; see the module docstring."""

    def __init__(self, **kwargs: object):
        super().__init__('channel', **kwargs)  # type: ignore[arg-type]
        self.config = config = declare_scenario(
            self, writable=DELAY_PARAMS, constraints=dict.fromkeys(DELAY_PARAMS, DELAY_UPDATE_RULE))
        self.params = p = declare_params(self, ChannelParams)
        self._future_ns = round(config.safety.future_tolerance * 1e9)
        self._timeout_ns = round(config.safety.remote_timeout * 1e9)
        self._candidate: TeleopConfig | None = None
        self._candidate_certified = True
        self._period_ns = config.publish_every * round(config.dt * 1e9)
        self._anchor_ns = p.start_time_ns if p.start_time_ns > 0 else None
        self._uncertified: list[dict[str, object]] = []
        self._cpu = CpuClock()
        self._now = ros_clock_ns(self)
        self._lead_ns = round(p.delivery_lead * 1e9)
        self._poll_s = p.input_poll_period
        self._cond = threading.Condition()
        self._running = True
        self._inbox = Inbox(self, self._now)
        qos = make_qos(p.qos)
        t = p.topics
        self.forward = self._line(0, t.master_state, t.to_slave, qos)
        self.backward = self._line(1, t.slave_state, t.to_master, qos)
        self._lines = (self.forward, self.backward)
        self._delays_pub = self.create_publisher(DiagnosticStatus, t.delays, DELAYS_QOS)
        for line in self._lines:
            d = config.delay_to(line.receiver)
            self._publish_delay(DelayChange(line.name, d, d, self._now(), 'start',
                                            lead_s=config.reconstruction_lead))
        self._fifos = [line.fifo for line in self._lines]
        self._specs = {n: SCHEMA[n] for n in DELAY_PARAMS}
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        pins = delivery_pins(p.delivery_threads, os.sched_getaffinity(0))
        self.threads = [NodeThread(self.context, functools.partial(self._deliver, cpu),
                                   f'channel-delivery-{i}') for i, cpu in enumerate(pins)]
        for thread in self.threads:
            thread.start()
        log(self).info(
            f'channel: forward T_m = {config.forward_delay * 1e3:g} ms ({t.master_state} -> '
            f'{t.to_slave}), backward T_s = {config.backward_delay * 1e3:g} ms ({t.slave_state} '
            f'-> {t.to_master}), delivery lead {p.delivery_lead * 1e3:g} ms')

    def _line(self, index: int, source: str, dest: str, qos: QoSProfile) -> _Line:
        """Line ``index`` (0 forward, 1 backward) from topic ``source`` to ``dest``."""
        name, imp = LINES[index], self.config.impairment
        receiver = Side.SLAVE if index == 0 else Side.MASTER
        delay_s = self.config.line_delay_to(receiver)
        fates = FateStream(imp, index, self._period_ns) if imp.active else None
        return _Line(name, f'channel.{name}_delay', self._inbox.subscribe(JointState, source, qos),
                     DelayFifo(round(delay_s * 1e9), reorder=imp.reorder),
                     self.create_publisher(JointState, dest, qos), LineStats(self._lead_ns),
                     Refusals(), fates, receiver)

    def _fate(self, line: _Line, stamp: int) -> tuple[bool, int]:
        """(lost, extra delay ns) of the sample stamped ``stamp`` on ``line``."""
        if line.fates is None:
            return False, 0
        if self._anchor_ns is None:
            self._anchor_ns = stamp  # the first sample relayed is step 0 of both sides
        index = (stamp - self._anchor_ns + self._period_ns // 2) // self._period_ns
        return line.fates.fate(index) if index >= 0 else (False, 0)

    def _publish_delay(self, change: DelayChange) -> None:
        level = DiagnosticStatus.OK if change.certified else DiagnosticStatus.WARN
        self._delays_pub.publish(DiagnosticStatus(
            level=level, name=f'{self.get_fully_qualified_name()}: {change.line} delay',
            message=change.message(), hardware_id=change.line,
            values=[KeyValue(key=k, value=v) for k, v in change.values()]))

    def _take(self) -> None:
        """Queue every plausible input sample that has arrived (called with the lock held)."""
        for line in self._lines:
            while (got := line.tap.take()) is not None:
                data, arrival = got
                try:
                    stamp = header_stamp_ns(data)
                except ValueError as exc:
                    self._refuse(line, 'malformed', str(exc))
                    continue
                # Stale: older than the line's delay plus the timeout, as at the receiver.
                reason: str | None = check_stamp(
                    stamp, arrival, future_ns=self._future_ns,
                    max_age_ns=remote_max_age_ns(self.config, line.fifo.delay_ns))
                if reason is None and len(line.fifo) >= self.params.queue_limit:
                    reason = 'queue_full'
                if reason is not None:
                    self._refuse(line, reason, f'stamp {stamp} ns, arrived {arrival} ns')
                    continue
                line.stats.arrive(stamp, arrival)
                lost, extra = self._fate(line, stamp)
                if lost:
                    line.stats.impaired_lost += 1
                    continue
                line.fifo.push(stamp, data, extra)

    def _refuse(self, line: _Line, reason: str, detail: str) -> None:
        line.refusals.count(line.tap.topic, reason)
        log(self).error(f'{line.tap.topic}: sample dropped ({reason}): {detail}',
                        throttle_duration_sec=1.0)

    def _deliver(self, cpu: int | None) -> None:
        """A delivery thread: take the inputs once per wake-up, publish all that is due.

        With several threads, each sleeps on its own CPU (a sleeping thread's timer fires on the
        CPU it sleeps on, so a stalled CPU delays only its own threads) and whichever wakes first
        does the work; the publishing happens under the lock, so order holds across threads.
        """
        if cpu is not None:
            os.sched_setaffinity(0, {cpu})  # pid 0: this thread only
        while self._running:
            with self._cond:
                self._take()
                batch = pop_due(self._fifos, self._now() + self._lead_ns)
                if not batch:
                    self._cond.wait(self._sleep_s())
                    continue
                for released in batch:
                    line = self._lines[released.line]
                    late = self._now() - released.due
                    if late > self._timeout_ns:
                        # Stale at the receiver anyway (the channel stalled, or the delay shrank).
                        self._refuse(line, 'stale', f'released {late * 1e-6:.1f} ms after due')
                        continue
                    line.stats.deliver(released.stamp, late)
                    line.pub.publish(released.item)

    def _sleep_s(self) -> float:
        """Until the next head sample is due (minus the lead), at most ``input_poll_period``."""
        due = next_due(self._fifos)
        if due is None:
            return self._poll_s
        return max(0.0, min(self._poll_s, (due - self._lead_ns - self._now()) * 1e-9))

    def _validate(self, parameters: Sequence[Parameter]) -> SetParametersResult:
        """Range checks, then the delay certificate with the running gains."""
        result = validate_updates(parameters, self._specs)
        delays = {p.name: float(p.value) for p in parameters if p.name in DELAY_PARAMS}
        if not result.successful or not delays:
            return result
        try:
            candidate = self.config.with_overrides(**delays)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        verdict = certify_delays(candidate)
        change = ', '.join(f'{n} = {v:g} s' for n, v in delays.items())
        if not verdict.certified:
            if not self.params.allow_uncertified:
                return SetParametersResult(
                    successful=False, reason=f'refused, not certified ({change}): '
                    f'{verdict.message} (allow_uncertified = 1 would accept it)')
            log(self).warning(f'uncertified delay update accepted (allow_uncertified = 1): '
                              f'{change}: {verdict.message}')
            self._uncertified.append({'update': delays, 'verdict': verdict.message,
                                      'ros_time_ns': self._now()})
        self._candidate, self._candidate_certified = candidate, verdict.certified
        return SetParametersResult(successful=True, reason=verdict.message)

    def _apply(self, parameters: Sequence[Parameter]) -> None:
        old = self.config
        if self._candidate is not None:
            self.config, self._candidate = self._candidate, None
        for param in parameters:
            line = next((ln for ln in self._lines if ln.delay_param == param.name), None)
            if line is None:
                continue
            # The line's delay, as at start: from the one place that splits the delay.
            new_ns = round(self.config.line_delay_to(line.receiver) * 1e9)
            with self._cond:
                line.fifo.delay_ns = new_ns
                now = self._now()
                self._cond.notify()
            self._publish_delay(DelayChange(
                line.name, old.delay_to(line.receiver), self.config.delay_to(line.receiver), now,
                certified=self._candidate_certified, lead_s=self.config.reconstruction_lead))
            log(self).warning(
                f'parameter update: {param.name} changed from {old.delay_to(line.receiver):g} s '
                f'to {self.config.delay_to(line.receiver):g} s ({line.name} line, '
                f'{len(line.fifo)} samples in flight)')

    def stats(self) -> dict[str, object]:
        """Per-line counts, delivery errors, the delay in force and the line's, CPU share."""
        refused = sum(line.refusals.total for line in self._lines)
        lines = {line.name: {**line.to_dict(),
                             'delay_ms': self.config.delay_to(line.receiver) * 1e3}
                 for line in self._lines}
        return {'node': 'channel', 'refused': refused, **lines, 'cpu': self._cpu.to_dict(),
                'uncertified_updates': self._uncertified}

    def close(self) -> None:
        """Stop the delivery threads and write the statistics file."""
        with self._cond:
            self._running = False
            self._cond.notify_all()
        for thread in self.threads:
            thread.join(timeout=2.0)
        self._inbox.destroy()
        write_stats(self.params.stats_file, self.stats())
        f, b = self.forward.stats, self.backward.stats
        print(f'[channel] forward {f.received} in / {f.delivered} out, backward {b.received} in '
              f'/ {b.delivered} out', flush=True)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run teleop_channel channel``."""
    return run_node(ChannelNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
