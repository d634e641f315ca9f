"""Host stall monitor and the classification of late messages."""

from __future__ import annotations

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


def test_invalid_settings_are_refused() -> None:
    with pytest.raises(ValueError, match='positive'):
        StallMonitor(period_ns=0)
