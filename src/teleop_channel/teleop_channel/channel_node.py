"""The delay channel: each side's joint_states delivered on the other side's remote_state.

A sample stamped ``s`` on ``master/joint_states`` is published on ``slave/remote_state`` at ROS
time ``s + T_m`` (``channel.forward_delay``), and a sample of ``slave/joint_states`` on
``master/remote_state`` at ``s + T_s`` (``channel.backward_delay``). Messages travel as the
serialized bytes received (raw subscriptions and raw publishing), so the header stamp is the
original one and the receiver can measure the delay it actually got. Each line is a FIFO and a
sample is never released before the one ahead of it, so order is preserved even while a delay
changes.

Delivery runs in a dedicated thread sleeping to the due time of the head sample, not in an
executor timer, so its accuracy is the thread wake-up latency (tens of microseconds), not the
timer period. The same thread takes the input samples (:mod:`teleop_runtime.inbox`) each time it
wakes, and at least every ``input_poll_period``, so the inputs cost no executor wake-up of their
own; a sample is taken well before it is due as long as the delays exceed that period plus the
sender's publication latency. The delays change at run time only through a parameter update
(``ros2 param set /channel channel.forward_delay 0.2``), which is validated and logged.
"""

from __future__ import annotations

import functools
import os
import threading
from collections import deque
from collections.abc import Iterable, Sequence

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from sensor_msgs.msg import JointState

from teleop_core.schema import SCHEMA
from teleop_runtime.cdr import header_stamp_ns
from teleop_runtime.clock import ros_clock_ns
from teleop_runtime.inbox import Inbox
from teleop_runtime.node_log import log
from teleop_runtime.node_schema import channel_params
from teleop_runtime.parameters import declare_node_params, declare_scenario, validate_updates
from teleop_runtime.qos import make_qos
from teleop_runtime.run_stats import CpuClock, listed, prefaulted, summary, write_stats
from teleop_runtime.runner import NodeThread, run_node

__all__ = ['DELAY_PARAMS', 'ChannelNode', 'RawDelayQueue', 'delivery_pins', 'main']

DELAY_PARAMS = ('channel.forward_delay', 'channel.backward_delay')

_Delivery = tuple['RawDelayQueue', Publisher, int, bytes, int]
"""(line, publisher, stamp, serialized sample, due time) of one sample to publish."""


class RawDelayQueue:
    """FIFO of serialized samples (stamp, bytes) released at stamp + delay, with statistics.

    The same rule as :class:`teleop_core.delay.DelayLine` (due at stamp + T, order kept), on
    the raw bytes the channel forwards without decoding; the delay may change at run time.
    """

    def __init__(self, name: str, delay_ns: int, capacity: int = 1 << 19, lead_ns: int = 0):
        self.name = name
        self.delay_ns = delay_ns
        self.lead_ns = lead_ns
        self.queue: deque[tuple[int, bytes]] = deque()
        self.received = 0
        self.delivered = 0
        self.max_queue = 0
        self._err = prefaulted(capacity)
        self._latency = prefaulted(capacity)
        self._stamps = prefaulted(capacity)

    def push(self, stamp: int, data: bytes, arrival: int) -> None:
        """Queue one sample stamped ``stamp`` that reached the channel at ``arrival``."""
        if self.received < self._latency.size:
            self._latency[self.received] = arrival - stamp
        self.received += 1
        self.queue.append((stamp, data))
        self.max_queue = max(self.max_queue, len(self.queue))

    def due(self) -> int | None:
        """ROS time at which the head sample is due, or None when empty."""
        if not self.queue:
            return None
        return self.queue[0][0] + self.delay_ns

    def record(self, stamp: int, error_ns: int) -> None:
        """Account the delivery of the sample stamped ``stamp``, ``error_ns`` late."""
        if self.delivered < self._err.size:
            self._err[self.delivered] = error_ns
            self._stamps[self.delivered] = stamp
        self.delivered += 1

    def to_dict(self) -> dict[str, object]:
        """Return the counts and the delivery error (publish time - due time) in ms."""
        n = min(self.delivered, self._err.size)
        err = self._err[:n] * 1e-6
        # Published more than 0.5 ms after stamp + T - lead, to tell the channel's lateness from
        # the hop's (late samples at the receivers carry the same stamps).
        late = listed(self._stamps[:n], err, err + self.lead_ns * 1e-6 > 0.5)
        latency = self._latency[:min(self.received, self._latency.size)] * 1e-6
        return {'received': self.received, 'delivered': self.delivered,
                'late': late,
                'input_latency_ms': summary(latency),
                'note': 'delivery_error_ms is the publish time minus stamp + delay, including the '
                'delivery lead (negative: published early by the lead)',
                'pending': len(self.queue), 'max_queue': self.max_queue,
                'input_note': 'input_latency_ms is the time from the stamp to the DDS reception '
                'at the channel (the sender publication latency plus one hop)',
                'delay_ms': self.delay_ns * 1e-6, 'delivery_error_ms': summary(err)}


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
        config = declare_scenario(self, writable=DELAY_PARAMS)
        p = declare_node_params(self, channel_params())
        self._cpu = CpuClock()
        self._now = ros_clock_ns(self)
        qos = make_qos(p['qos.reliability'], p['qos.depth'])
        lead = p['delivery_lead']
        assert isinstance(lead, float)
        self._lead_ns = round(lead * 1e9)
        self._cond = threading.Condition()
        self._running = True
        self.forward = RawDelayQueue('forward', round(config.forward_delay * 1e9),
                                     lead_ns=self._lead_ns)
        self.backward = RawDelayQueue('backward', round(config.backward_delay * 1e9),
                                      lead_ns=self._lead_ns)
        self._pub_fwd = self.create_publisher(JointState, str(p['topics.to_slave']), qos)
        self._pub_bwd = self.create_publisher(JointState, str(p['topics.to_master']), qos)
        self._lines = ((self.forward, self._pub_fwd), (self.backward, self._pub_bwd))
        poll = p['input_poll_period']
        assert isinstance(poll, float)
        self._poll_s = poll
        self._inbox = Inbox(self, self._now)
        self._taps = ((self._inbox.subscribe(JointState, str(p['topics.master_state']), qos),
                       self.forward),
                      (self._inbox.subscribe(JointState, str(p['topics.slave_state']), qos),
                       self.backward))
        self._refused = 0
        self._specs = {n: SCHEMA[n] for n in DELAY_PARAMS}
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        count = p['delivery_threads']
        assert isinstance(count, int)
        pins = delivery_pins(count, os.sched_getaffinity(0))
        self.threads = [NodeThread(self.context, functools.partial(self._deliver, cpu),
                                   f'channel-delivery-{i}') for i, cpu in enumerate(pins)]
        for thread in self.threads:
            thread.start()
        log(self).info(
            f'channel: forward T_m = {config.forward_delay * 1e3:g} ms '
            f"({p['topics.master_state']} -> {p['topics.to_slave']}), backward T_s = "
            f"{config.backward_delay * 1e3:g} ms ({p['topics.slave_state']} -> "
            f"{p['topics.to_master']}), delivery lead {lead * 1e3:g} ms")

    def _take(self) -> None:
        """Queue every input sample that has arrived (called with the lock held)."""
        for tap, line in self._taps:
            while (got := tap.take()) is not None:
                data, arrival = got
                try:
                    stamp = header_stamp_ns(data)
                except ValueError as exc:
                    self._refused += 1
                    log(self).error(f'{tap.topic}: sample refused: {exc}',
                                    throttle_duration_sec=1.0)
                    continue
                line.push(stamp, data, arrival)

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
                batch = self._pop_due(self._now() + self._lead_ns)
                if not batch:
                    self._cond.wait(self._sleep_s())
                    continue
                for line, pub, stamp, data, due in batch:
                    line.record(stamp, self._now() - due)
                    pub.publish(data)

    def _pop_due(self, limit: int) -> list[_Delivery]:
        """Remove every head sample due by ``limit``, earliest first across the lines."""
        out: list[_Delivery] = []
        while True:
            best: tuple[int, RawDelayQueue, Publisher] | None = None
            for line, pub in self._lines:
                d = line.due()
                if d is not None and d <= limit and (best is None or d < best[0]):
                    best = (d, line, pub)
            if best is None:
                return out
            due, line, pub = best
            stamp, data = line.queue.popleft()
            out.append((line, pub, stamp, data, due))

    def _sleep_s(self) -> float:
        """Until the next head sample is due (minus the lead), at most ``input_poll_period``."""
        dues = [d for line, _ in self._lines if (d := line.due()) is not None]
        if not dues:
            return self._poll_s
        return max(0.0, min(self._poll_s, (min(dues) - self._lead_ns - self._now()) * 1e-9))

    def _validate(self, parameters: Sequence[Parameter]) -> SetParametersResult:
        return validate_updates(parameters, self._specs)

    def _apply(self, parameters: Sequence[Parameter]) -> None:
        for param in parameters:
            line = {'channel.forward_delay': self.forward,
                    'channel.backward_delay': self.backward}.get(param.name)
            if line is None:
                continue
            new_ns = round(float(param.value) * 1e9)
            with self._cond:
                old_ns, line.delay_ns = line.delay_ns, new_ns
                self._cond.notify()
            log(self).warning(
                f'parameter update: {param.name} changed from {old_ns * 1e-9:g} s to '
                f'{new_ns * 1e-9:g} s ({line.name} line, {len(line.queue)} samples in flight)')

    def stats(self) -> dict[str, object]:
        """Per-line counts and delivery errors, CPU share."""
        return {'node': 'channel', 'refused': self._refused, 'forward': self.forward.to_dict(),
                'backward': self.backward.to_dict(), 'cpu': self._cpu.to_dict()}

    def close(self) -> None:
        """Stop the delivery thread and write the statistics file."""
        with self._cond:
            self._running = False
            self._cond.notify_all()
        for thread in self.threads:
            thread.join(timeout=2.0)
        self._inbox.destroy()
        write_stats(str(self.get_parameter('stats_file').value), self.stats())
        f, b = self.forward, self.backward
        print(f'[channel] forward {f.received} in / {f.delivered} out, backward {b.received} in '
              f'/ {b.delivered} out', flush=True)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run teleop_channel channel``."""
    return run_node(ChannelNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
