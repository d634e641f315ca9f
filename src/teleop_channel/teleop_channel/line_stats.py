"""Statistics of one line of the delay channel: samples in and out, input latency, lateness."""

from __future__ import annotations

from teleop_runtime.run_stats import listed, prefaulted, summary

__all__ = ['LATE_MS', 'LineStats']

LATE_MS = 0.5
"""A delivery published more than this after stamp + T - lead is listed in ``late``."""


class LineStats:
    """Counts and timing of the samples through one line (forward or backward).

    :param lead_ns: the channel's delivery lead (a sample is published this much before its due
        time, to compensate the hop to the receiver).
    """

    def __init__(self, lead_ns: int, capacity: int = 1 << 19):
        self.lead_ns = lead_ns
        self.received = 0
        self.delivered = 0
        self.impaired_lost = 0
        """Samples the seeded impairment dropped (teleop_core.impairments)."""
        self._err = prefaulted(capacity)
        self._latency = prefaulted(capacity)
        self._stamps = prefaulted(capacity)

    def arrive(self, stamp: int, arrival: int) -> None:
        """Account one input sample stamped ``stamp`` that reached the channel at ``arrival``."""
        if self.received < self._latency.size:
            self._latency[self.received] = arrival - stamp
        self.received += 1

    def deliver(self, stamp: int, error_ns: int) -> None:
        """Account the delivery of the sample stamped ``stamp``, ``error_ns`` after its due time."""
        if self.delivered < self._err.size:
            self._err[self.delivered] = error_ns
            self._stamps[self.delivered] = stamp
        self.delivered += 1

    def to_dict(self) -> dict[str, object]:
        """Counts and timing, ms.

        ``delivery_error_ms``: publish time minus stamp + delay, the lead included (negative:
        published early by the lead). ``input_latency_ms``: stamp to the DDS reception at the
        channel (the sender's publication latency plus one hop). ``late``: [stamp ns, error ms]
        of the deliveries more than :data:`LATE_MS` after stamp + T - lead, which tells the
        channel's lateness from the hop's (late samples at the receivers carry the same stamps).
        """
        n = min(self.delivered, self._err.size)
        err = self._err[:n] * 1e-6
        late = listed(self._stamps[:n], err, err + self.lead_ns * 1e-6 > LATE_MS)
        latency = self._latency[:min(self.received, self._latency.size)] * 1e-6
        return {'received': self.received, 'delivered': self.delivered,
                'impaired_lost': self.impaired_lost, 'late': late,
                'input_latency_ms': summary(latency), 'delivery_error_ms': summary(err)}
