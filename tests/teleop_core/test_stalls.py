"""Host stall monitor and the classification of late messages."""

from __future__ import annotations

import os
import sys
import time

import pytest

from teleop_core.stalls import StallMonitor, classify_late

MS = 1_000_000


def test_overlap_rule_on_both_sides_of_each_boundary() -> None:
    """A stall counts when it overlaps [due - margin, arrival], and only then."""
    stalls = [(100 * MS, 110 * MS), (500 * MS, 501 * MS)]
    cases = [
        ((105 * MS, 112 * MS), True),    # due inside the stall
        ((111 * MS, 113 * MS), True),    # due 1 ms after its end: within the margin
        ((111 * MS + 1, 113 * MS), False),  # just beyond the margin
        ((95 * MS, 100 * MS), True),     # arrived at the instant the stall began
        ((95 * MS, 100 * MS - 1), False),  # arrived just before it
        ((300 * MS, 302 * MS), False),   # between stalls
        ((499 * MS, 505 * MS), True),
    ]
    for msg, expected in cases:
        got = classify_late([msg], stalls)
        assert got.late == 1
        assert got.during_stalls == int(expected), msg
    total = classify_late([m for m, _ in cases], stalls)
    assert total.late == len(cases)
    assert total.unexplained == sum(1 for _, e in cases if not e)


def test_a_long_stall_covers_messages_after_shorter_later_ones() -> None:
    """The latest end among earlier stalls decides, not only the nearest stall."""
    stalls = [(100 * MS, 200 * MS), (150 * MS, 151 * MS)]
    assert classify_late([(180 * MS, 190 * MS)], stalls).during_stalls == 1
    assert classify_late([(180 * MS, 190 * MS)], []).unexplained == 1


def test_monitor_records_a_stall_of_its_own_process() -> None:
    """Holding the GIL stops the monitor thread like a host stall: it records the interval."""
    interval = sys.getswitchinterval()
    with StallMonitor(period_ns=MS, threshold_ns=5 * MS) as mon:
        time.sleep(0.05)
        sys.setswitchinterval(1.0)  # the busy loop below keeps the GIL for its whole 30 ms
        try:
            t0 = time.time_ns()
            end = time.monotonic() + 0.03
            while time.monotonic() < end:
                pass
            t1 = time.time_ns()
        finally:
            sys.setswitchinterval(interval)
        time.sleep(0.05)
    summary = mon.summary()
    assert mon.wakeups > 50
    assert summary['scheduling'] == 'normal scheduling'
    assert all(b - a > 5 * MS for a, b in mon.stalls)
    assert summary['count'] == len(mon.stalls) >= 1
    assert any(a <= t1 and b >= t0 for a, b in mon.stalls)
    # Every monitor thread waits for the GIL, whichever CPU it watches: each records the stall.
    for cpu in mon.cpus:
        assert any(a <= t1 and b >= t0 for a, b in mon.per_cpu[cpu]), cpu


def test_invalid_settings_are_refused() -> None:
    with pytest.raises(ValueError, match='positive'):
        StallMonitor(period_ns=0)


def test_one_pinned_thread_per_cpu() -> None:
    """Each monitor thread runs on its own CPU only; the default watches every allowed CPU."""
    cpus = sorted(os.sched_getaffinity(0))
    mon = StallMonitor()
    assert mon.cpus == cpus
    seen: dict[int, set[int]] = {}
    original = StallMonitor._set_scheduling

    def spy(self: StallMonitor, cpu: int) -> None:
        original(self, cpu)
        seen[cpu] = os.sched_getaffinity(0)

    one = StallMonitor(cpus=[cpus[-1]])
    try:
        StallMonitor._set_scheduling = spy  # type: ignore[method-assign]
        with one:
            time.sleep(0.02)
    finally:
        StallMonitor._set_scheduling = original  # type: ignore[method-assign]
    assert seen == {cpus[-1]: {cpus[-1]}}
    assert one.wakeups > 5
    assert os.sched_getaffinity(0) == set(cpus)  # the caller's own affinity is untouched


def test_summary_counts_time_with_some_cpu_stalled_once() -> None:
    """Overlapping stalls of two CPUs add up to their union, not their sum."""
    mon = StallMonitor(cpus=[0])
    mon.per_cpu = {0: [(0, 10 * MS), (20 * MS, 21 * MS)], 1: [(5 * MS, 12 * MS)]}
    mon.counts = {0: 2, 1: 1}
    s = mon.summary()
    assert s['count'] == 3
    assert s['total_ms'] == pytest.approx(13.0)  # [0, 12] and [20, 21]
    assert s['max_ms'] == pytest.approx(10.0)
    assert s['per_cpu'] == {'0': {'count': 2, 'total_ms': 11.0, 'max_ms': 10.0},
                            '1': {'count': 1, 'total_ms': 7.0, 'max_ms': 7.0}}
    assert mon.stalls == [(0, 10 * MS), (5 * MS, 12 * MS), (20 * MS, 21 * MS)]


def test_no_cpu_is_refused() -> None:
    with pytest.raises(ValueError, match='at least one CPU'):
        StallMonitor(cpus=[])
