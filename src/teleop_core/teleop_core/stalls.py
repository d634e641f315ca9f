"""Host stalls: when the whole machine stopped running, measured by a high-priority sleeper.

On a shared VM the hypervisor sometimes runs other tenants for a few to tens of milliseconds;
every process of a run stops at the same instant and every message in flight arrives late. To
tell those delays from the system's own, :class:`StallMonitor` runs a thread that sleeps to a
1 ms grid at a real-time priority above every node of the run and records each wake-up later
than ``threshold``: nothing in the run can delay such a thread, so a late wake-up is the host's.
:func:`classify_late` then sorts late messages into those a stall overlaps and the rest.
"""

from __future__ import annotations

import os
import threading
import time
from bisect import bisect_right
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from itertools import accumulate

__all__ = ['LateMessages', 'StallMonitor', 'classify_late']


class StallMonitor:
    """Thread recording host stalls as intervals [expected wake-up, actual wake-up] (ns).

    :param period_ns: sleep grid.
    :param threshold_ns: a wake-up later than this is a stall.
    :param priority: SCHED_FIFO priority of the thread (0 = normal scheduling). It must be above
        every timed node, otherwise the run's own load shows as stalls; :attr:`scheduling` says
        what was in effect.
    :param capacity: at most this many stalls are kept (the count goes on).
    """

    def __init__(self, period_ns: int = 1_000_000, threshold_ns: int = 500_000,
                 priority: int = 0, capacity: int = 100_000):
        if period_ns <= 0 or threshold_ns <= 0:
            raise ValueError('period_ns and threshold_ns must be positive')
        self.period_ns = period_ns
        self.threshold_ns = threshold_ns
        self.priority = priority
        self.capacity = capacity
        self.stalls: list[tuple[int, int]] = []
        self.count = 0
        self.wakeups = 0
        self.scheduling = 'not started'
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='stall-monitor', daemon=True)

    def __enter__(self) -> StallMonitor:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> None:
        """Start recording."""
        self._thread.start()

    def stop(self) -> None:
        """Stop recording (waits for the thread)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _set_priority(self) -> None:
        if self.priority <= 0:
            self.scheduling = 'normal scheduling'
            return
        try:
            # pid 0: the calling thread only, not the process.
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(min(99, self.priority)))
        except PermissionError:
            self.scheduling = f'SCHED_FIFO {self.priority} not permitted; normal scheduling'
            return
        self.scheduling = f'SCHED_FIFO priority {min(99, self.priority)}'

    def _run(self) -> None:
        self._set_priority()
        period = self.period_ns
        due = time.time_ns() + period
        while not self._stop.is_set():
            delay = due - time.time_ns()
            if delay > 0:
                time.sleep(delay * 1e-9)
            woke = time.time_ns()
            self.wakeups += 1
            if woke - due > self.threshold_ns:
                self.count += 1
                if len(self.stalls) < self.capacity:
                    self.stalls.append((due, woke))
                due = woke  # no burst of catch-up wake-ups after a stall
            due += period

    def summary(self) -> dict[str, object]:
        """Count, total and longest stall (ms), the scheduling, the wake-ups."""
        lengths = [(b - a) * 1e-6 for a, b in self.stalls]
        return {'count': self.count, 'total_ms': sum(lengths),
                'max_ms': max(lengths, default=0.0), 'threshold_ms': self.threshold_ns * 1e-6,
                'scheduling': self.scheduling, 'wakeups': self.wakeups}


@dataclass(frozen=True)
class LateMessages:
    """Messages whose delay error exceeded the tolerance, split by whether a stall overlaps."""

    late: int
    during_stalls: int

    @property
    def unexplained(self) -> int:
        """Late messages that no host stall overlaps: the system's own lateness."""
        return self.late - self.during_stalls


def classify_late(messages: Iterable[tuple[int, int]], stalls: Sequence[tuple[int, int]], *,
                  margin_ns: int = 1_000_000) -> LateMessages:
    """Count late messages and those a host stall overlaps.

    :param messages: (due, arrival) in ns of each late message: due = stamp + configured delay.
    :param stalls: intervals (start, end) in ns, as :attr:`StallMonitor.stalls`.
    :param margin_ns: a stall counts when it overlaps [due - margin, arrival]: it stopped the
        message's last leg (delivery and the hop to the receiver).
    """
    ordered = sorted(stalls)
    starts = [start for start, _ in ordered]
    reach = list(accumulate((end for _, end in ordered), max))  # latest end among the first i
    late = during = 0
    for due, arrival in messages:
        late += 1
        i = bisect_right(starts, arrival)  # stalls that began by the arrival
        if i and reach[i - 1] >= due - margin_ns:
            during += 1
    return LateMessages(late, during)
