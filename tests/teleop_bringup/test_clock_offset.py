"""The clock offset between the sites from round-trip probes, with injected offsets."""

from __future__ import annotations

import pytest

from teleop_bringup.clock_offset import (
    ClockOffsetError,
    ClockProbe,
    check_offset,
    estimate_offset,
)

MS = 1_000_000


def _probe(offset: int, out: int, back: int, turn: int = 50_000, t0: int = 10**18) -> ClockProbe:
    """A round trip with legs ``out`` and ``back`` (ns) to a clock ``offset`` ns ahead."""
    t1 = t0 + out + offset
    t2 = t1 + turn
    return ClockProbe(t0, t1, t2, t2 - offset + back)


@pytest.mark.parametrize('offset', [0, 3 * MS, -7 * MS, 2_000 * MS])
def test_symmetric_legs_give_the_offset_exactly(offset: int) -> None:
    est = estimate_offset([_probe(offset, 200_000, 200_000)])
    assert est.offset_ns == offset
    assert est.uncertainty_ns == 200_000  # half the round trip, turnaround left out


@pytest.mark.parametrize('offset', [0, 4 * MS, -4 * MS])
def test_asymmetric_legs_stay_within_the_uncertainty(offset: int) -> None:
    for out, back in [(100_000, 900_000), (900_000, 100_000), (0, 1_000_000)]:
        est = estimate_offset([_probe(offset, out, back)])
        assert abs(est.offset_ns - offset) <= est.uncertainty_ns
        assert est.offset_ns != offset  # the error is there, and bounded


def test_the_shortest_round_trip_is_used() -> None:
    probes = [_probe(MS, 5 * MS, 1 * MS), _probe(MS, 100_000, 120_000), _probe(MS, 3 * MS, 0)]
    est = estimate_offset(probes)
    assert est.uncertainty_ns == 110_000
    assert est.probes == 3
    assert abs(est.offset_ns - MS) <= 10_000


def test_no_probe_or_impossible_stamps_are_refused() -> None:
    with pytest.raises(ClockOffsetError, match='no clock probe'):
        estimate_offset([])
    with pytest.raises(ClockOffsetError, match='out of order'):
        estimate_offset([ClockProbe(10, 20, 15, 30)])  # answered before it was taken


def test_bound_refuses_above_and_passes_at_it_unless_allowed() -> None:
    at = estimate_offset([_probe(5 * MS, 100_000, 100_000)])
    above = estimate_offset([_probe(-5 * MS - 1000, 100_000, 100_000)])
    assert '+5.000 ms' in check_offset(at, 5.0, allow=False)
    with pytest.raises(ClockOffsetError, match='above the bound, refusing'):
        check_offset(above, 5.0, allow=False)
    assert '-5.001 ms' in check_offset(above, 5.0, allow=True)
    assert estimate_offset([_probe(0, 1, 1)]).to_dict()['offset_ms'] == 0.0
