"""Clock offset between the two sites, from round-trip probes (NTP's on-wire calculation).

The coordinator stamps a probe ``t0`` when it sends it, the other site ``t1`` when it takes it
and ``t2`` when it answers, the coordinator ``t3`` when the answer arrives, each on its own
clock. With the same delay both ways, the other clock is ahead by
``((t1 - t0) + (t2 - t3)) / 2``; whatever the two legs' delays are, the true offset lies within
half the round trip ``(t3 - t0) - (t2 - t1)`` of it. Of several probes the one with the shortest
round trip is kept (the least queuing, the tightest bound). Pure: no clock is read here.

Why it matters: stamps cross hosts, so an offset goes one for one into the delay the channel
applies to the stream stamped at the other site, and into the timed nodes' common start.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ['ClockOffsetError', 'ClockProbe', 'OffsetEstimate', 'check_offset', 'estimate_offset']


class ClockOffsetError(RuntimeError):
    """The sites' clocks are further apart than the bound (or no probe came back)."""


@dataclass(frozen=True)
class ClockProbe:
    """One round trip, ns: sent (t0, here), taken (t1, there), answered (t2, there), back (t3)."""

    t0: int
    t1: int
    t2: int
    t3: int

    @property
    def offset_ns(self) -> float:
        """How far the other clock is ahead of this one, assuming equal legs."""
        return ((self.t1 - self.t0) + (self.t2 - self.t3)) / 2

    @property
    def round_trip_ns(self) -> int:
        """Time on the wire (and in the queues) both ways, without the answer's turnaround."""
        return (self.t3 - self.t0) - (self.t2 - self.t1)


@dataclass(frozen=True)
class OffsetEstimate:
    """The offset of the other site's clock, with its bound."""

    offset_ns: float
    uncertainty_ns: float
    """Half the round trip of the probe used: the true offset lies within this of offset_ns."""
    probes: int

    def to_dict(self) -> dict[str, float | int]:
        """For the run report, ms."""
        return {'offset_ms': self.offset_ns / 1e6, 'uncertainty_ms': self.uncertainty_ns / 1e6,
                'probes': self.probes}


def estimate_offset(probes: Sequence[ClockProbe]) -> OffsetEstimate:
    """The estimate of the probe with the shortest round trip.

    :raises ClockOffsetError: no probe, or one whose stamps are out of order (negative round
        trip or turnaround), which no pair of running clocks gives.
    """
    if not probes:
        raise ClockOffsetError('no clock probe came back from the other site')
    for p in probes:
        if p.round_trip_ns < 0 or p.t2 < p.t1 or p.t3 < p.t0:
            raise ClockOffsetError(f'clock probe with stamps out of order: {p}')
    best = min(probes, key=lambda p: p.round_trip_ns)
    return OffsetEstimate(best.offset_ns, best.round_trip_ns / 2, len(probes))


def check_offset(est: OffsetEstimate, bound_ms: float, allow: bool) -> str:
    """The line that reports ``est``; refuse an offset beyond ``bound_ms`` unless ``allow``.

    :raises ClockOffsetError: ``|offset| > bound_ms`` and not ``allow``.
    """
    line = (f'clock offset of the other site: {est.offset_ns / 1e6:+.3f} ms '
            f'+- {est.uncertainty_ns / 1e6:.3f} ms (best of {est.probes} probes; bound '
            f'{bound_ms:g} ms)')
    if abs(est.offset_ns) > bound_ms * 1e6 and not allow:
        raise ClockOffsetError(f'{line}: above the bound, refusing to start (synchronize the '
                               'clocks, e.g. chrony or PTP, or --allow-clock-offset)')
    return line
