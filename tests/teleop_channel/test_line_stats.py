"""LineStats: what one channel line received and delivered, and how late (no DDS)."""

from __future__ import annotations

import pytest

from teleop_channel.line_stats import LATE_MS, LineStats

MS = 1_000_000


def test_counts_latency_and_delivery_error() -> None:
    line = LineStats(lead_ns=0)
    for k in range(10):
        line.arrive(k * MS, k * MS + MS // 2)
    for k in range(8):
        line.deliver(k * MS, 100_000)
    d = line.to_dict()
    assert (d['received'], d['delivered']) == (10, 8)
    assert d['input_latency_ms']['median'] == pytest.approx(0.5)  # type: ignore[index]
    assert d['delivery_error_ms']['max'] == pytest.approx(0.1)  # type: ignore[index]
    assert d['late'] == []


def test_late_is_measured_from_the_due_time_minus_the_lead() -> None:
    """With a 0.3 ms lead a delivery is late when published over 0.2 ms after stamp + T."""
    lead = 300_000
    line = LineStats(lead_ns=lead)
    boundary = round(LATE_MS * MS) - lead
    line.deliver(1 * MS, boundary)          # exactly at the boundary: not late
    line.deliver(2 * MS, boundary + 1000)   # past it
    line.deliver(3 * MS, -lead)             # published early by the lead: on time
    assert line.to_dict()['late'] == [[2 * MS, pytest.approx((boundary + 1000) * 1e-6)]]
