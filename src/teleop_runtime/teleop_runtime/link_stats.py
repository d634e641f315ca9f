"""Statistics of the samples a side node receives on ``remote_state``: delay, loss, order."""

from __future__ import annotations

import numpy as np

from teleop_core.delay_changes import DelaySchedule
from teleop_runtime.run_stats import listed, prefaulted, summary

__all__ = ['LinkStats']


class LinkStats:
    """Delay error, loss, reordering and duplicates of the samples arriving on ``remote_state``.

    The error of a sample is against the delay in force when it arrived (:meth:`set_delay`: the
    channel's changes), so that the samples after a change are not counted late.

    :param expected_delay_ns: the configured delay of the line feeding this side.
    :param period_ns: the sample period, to count the samples lost between two arrivals.
    """

    def __init__(self, expected_delay_ns: int, period_ns: int, capacity: int = 1 << 19):
        self.expected_ns = expected_delay_ns
        self.delays = DelaySchedule(expected_delay_ns)
        self.period_ns = period_ns
        self._err = prefaulted(capacity)
        self._stamp = prefaulted(capacity)
        self.count = 0
        self.lost = 0
        self.reordered = 0
        self.duplicates = 0
        self.refused = 0
        self._last = -1

    def set_delay(self, time_ns: int, delay_ns: int) -> None:
        """From ROS time ``time_ns`` on, the line's delay is ``delay_ns``."""
        self.delays.add(time_ns, delay_ns)
        self.expected_ns = self.delays.at(2**62)

    def arrive(self, stamp: int, now: int) -> None:
        """Account one accepted sample stamped ``stamp`` arriving at ``now``.

        Accepted stamps increase (the side's gate refuses the others, see
        :meth:`out_of_order`); the periods skipped since the previous one are lost.
        """
        if self.count < self._err.size:
            self._err[self.count] = now - stamp - self.delays.at(now)
            self._stamp[self.count] = stamp
        self.count += 1
        if self._last >= 0:
            self.lost += max(0, round((stamp - self._last) / self.period_ns) - 1)
        self._last = max(self._last, stamp)

    def out_of_order(self, stamp: int) -> None:
        """Account a sample refused for a stamp not later than the newest accepted one.

        The newest stamp again is a duplicate, an older one a reordered sample; the gap it
        left was counted lost when the newer sample arrived.
        """
        if stamp == self._last:
            self.duplicates += 1
        else:
            self.reordered += 1

    def to_dict(self) -> dict[str, object]:
        """Return the counts and the delay error (measured - configured) in ms.

        ``late`` lists [stamp ns, error ms] of every sample more than 1 ms off (at most
        :data:`teleop_runtime.run_stats.LISTED_MAX`), for the launcher to match against host
        stalls; ``worst`` the five largest errors.
        """
        n = min(self.count, self._err.size)
        err = self._err[:n] * 1e-6
        return {'worst': listed(self._stamp, err, np.argsort(-np.abs(err))[:5]),
                'late': listed(self._stamp, err, np.abs(err) > 1.0),
                'received': self.count, 'lost': self.lost, 'reordered': self.reordered,
                'duplicates': self.duplicates, 'refused': self.refused,
                'expected_delay_ms': self.expected_ns * 1e-6,
                'delay_changes': [[t, d * 1e-6] for t, d in self.delays.changes],
                'delay_error_ms': summary(err)}
