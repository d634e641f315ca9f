"""Host stalls: when a CPU of the machine stopped running, measured by high-priority sleepers.

On a shared VM the hypervisor sometimes runs other tenants on one of our virtual CPUs for a few to
tens of milliseconds; whatever ran there stops, and the messages it was handling arrive late.
The virtual CPUs stall independently (measured here: of about 30 stalls per CPU in 10 idle
seconds, 3 overlapped one of the other CPU), so one sleeper sees only the stalls of the CPU it
happens to run on. :class:`StallMonitor` therefore runs one thread pinned to each CPU the
process may use, sleeping to a 1 ms grid at a real-time priority above every node of the run, and
records each wake-up later than ``threshold``: nothing in the run can delay such a thread, so a
late wake-up is the host's. :func:`classify_late` then sorts late messages into those a stall (of
any CPU) overlaps and the rest.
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
    """Threads, one pinned to each CPU, recording stalls as [expected, actual wake-up] (ns).

    :param period_ns: sleep grid.
    :param threshold_ns: a wake-up later than this is a stall.
    :param priority: SCHED_FIFO priority of the threads (0 = normal scheduling). It must be above
        every timed node, otherwise the run's own load shows as stalls; :attr:`scheduling` says
        what was in effect.
    :param capacity: at most this many stalls are kept per CPU (the count goes on).
    :param cpus: the CPUs to watch (default: every CPU this process may run on).
    """

    def __init__(self, period_ns: int = 1_000_000, threshold_ns: int = 500_000,
                 priority: int = 0, capacity: int = 100_000, cpus: Iterable[int] | None = None):
        if period_ns <= 0 or threshold_ns <= 0:
            raise ValueError('period_ns and threshold_ns must be positive')
        self.period_ns = period_ns
        self.threshold_ns = threshold_ns
        self.priority = priority
        self.capacity = capacity
        self.cpus = sorted(os.sched_getaffinity(0) if cpus is None else set(cpus))
        if not self.cpus:
            raise ValueError('cpus must name at least one CPU')
        self.per_cpu: dict[int, list[tuple[int, int]]] = {c: [] for c in self.cpus}
        self.counts = dict.fromkeys(self.cpus, 0)
        self._wakeups = dict.fromkeys(self.cpus, 0)  # each thread writes only its own CPU's
        self.scheduling = 'not started'
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._run, args=(c,), name=f'stall-monitor-{c}',
                                          daemon=True) for c in self.cpus]

    def __enter__(self) -> StallMonitor:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> None:
        """Start recording."""
        for thread in self._threads:
            thread.start()

    def stop(self) -> None:
        """Stop recording (waits for the threads)."""
        self._stop.set()
        for thread in self._threads:
            if thread.is_alive():
                thread.join(timeout=2.0)

    @property
    def count(self) -> int:
        """Stalls seen, all CPUs together (a stall of the whole machine counts once per CPU)."""
        return sum(self.counts.values())

    @property
    def wakeups(self) -> int:
        """Wake-ups of every monitor thread so far."""
        return sum(self._wakeups.values())

    @property
    def stalls(self) -> list[tuple[int, int]]:
        """The recorded stalls of every CPU, ordered by start."""
        return sorted(iv for ivs in self.per_cpu.values() for iv in ivs)

    def _set_scheduling(self, cpu: int) -> None:
        # pid 0: the calling thread only, not the process.
        os.sched_setaffinity(0, {cpu})
        if self.priority <= 0:
            self.scheduling = 'normal scheduling'
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(min(99, self.priority)))
        except PermissionError:
            self.scheduling = f'SCHED_FIFO {self.priority} not permitted; normal scheduling'
            return
        self.scheduling = f'SCHED_FIFO priority {min(99, self.priority)}'

    def _run(self, cpu: int) -> None:
        try:
            self._set_scheduling(cpu)
        except OSError as exc:
            self.scheduling = f'CPU {cpu} not usable ({exc.strerror})'
            return
        stalls = self.per_cpu[cpu]
        period = self.period_ns
        due = time.time_ns() + period
        while not self._stop.is_set():
            delay = due - time.time_ns()
            if delay > 0:
                time.sleep(delay * 1e-9)
            woke = time.time_ns()
            self._wakeups[cpu] += 1
            if woke - due > self.threshold_ns:
                self.counts[cpu] += 1
                if len(stalls) < self.capacity:
                    stalls.append((due, woke))
                due = woke  # no burst of catch-up wake-ups after a stall
            due += period

    def summary(self) -> dict[str, object]:
        """Count, time with at least one CPU stalled, longest stall (ms), per-CPU figures."""
        union = _union_ns(self.stalls)
        per_cpu = {}
        for cpu, ivs in self.per_cpu.items():
            lengths = [(b - a) * 1e-6 for a, b in ivs]
            per_cpu[str(cpu)] = {'count': self.counts[cpu], 'total_ms': sum(lengths),
                                 'max_ms': max(lengths, default=0.0)}
        return {'count': self.count, 'total_ms': union * 1e-6,
                'max_ms': max((c['max_ms'] for c in per_cpu.values()), default=0.0),
                'threshold_ms': self.threshold_ns * 1e-6, 'scheduling': self.scheduling,
                'cpus': list(self.cpus), 'per_cpu': per_cpu, 'wakeups': self.wakeups}


def _union_ns(intervals: Sequence[tuple[int, int]]) -> int:
    """Total length of the union of ``intervals`` (sorted by start), ns."""
    total = 0
    end = None
    for a, b in intervals:
        if end is None or a > end:
            total += b - a
            end = b
        elif b > end:
            total += b - end
            end = b
    return total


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
