"""A constant-delay line for joint-state samples.

A sample pushed with stamp ``s`` becomes due at ``s + T``. :meth:`DelayLine.sample_at` returns the
remote sample valid at ``t - T``: the latest sample with ``stamp <= t - T``, or the initial sample
(the history before t = 0 holds the initial state at rest, docs/paper.md) when none is due yet.
Stamps and times are integer nanoseconds, so the line is exact: with samples every ``h`` and
``T = n h`` it returns precisely the sample stamped ``t - T``.

The queue operations are compiled kernels on plain arrays; the offline simulator's inner loop calls
the same kernels, so this class and the simulator share one implementation.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from teleop_core._jit import njit
from teleop_core.errors import SampleError
from teleop_core.validate import vec2

__all__ = ['DelayLine', 'DelaySample', 'dl_due', 'dl_push']

# meta = [head, tail]: monotonic counters, slot = counter % capacity.
_HEAD, _TAIL = 0, 1


@njit
def dl_push(stamps: np.ndarray, data: np.ndarray, meta: np.ndarray, stamp: int,
            q0: float, q1: float, qd0: float, qd1: float) -> bool:
    """Append a sample; False if the buffer is full (nothing written)."""
    cap = stamps.shape[0]
    if meta[_TAIL] - meta[_HEAD] >= cap:
        return False
    slot = meta[_TAIL] % cap
    stamps[slot] = stamp
    data[slot, 0], data[slot, 1], data[slot, 2], data[slot, 3] = q0, q1, qd0, qd1
    meta[_TAIL] += 1
    return True


@njit
def dl_due(stamps: np.ndarray, meta: np.ndarray, t: int, delay: int) -> int:
    """Slot of the oldest sample due at ``t`` (stamp + delay <= t), taken off the queue.

    Returns -1 when none is due.
    """
    if meta[_HEAD] == meta[_TAIL]:
        return -1
    slot = meta[_HEAD] % stamps.shape[0]
    if stamps[slot] + delay <= t:
        meta[_HEAD] += 1
        return int(slot)
    return -1


class DelaySample(NamedTuple):
    """One joint-state sample as it travels through the channel."""

    stamp: int
    q: np.ndarray
    qd: np.ndarray


class DelayLine:
    """FIFO delay of ``delay_ns`` nanoseconds for (q, qd) samples of a 2-joint arm.

    :param delay_ns: the constant delay T, in nanoseconds (>= 0).
    :param initial_q: position held before the first sample is due (velocity zero: at rest).
    :param capacity: initial number of slots; the buffer grows when it fills.
    :raises SampleError: negative delay or a malformed initial position.
    """

    def __init__(self, delay_ns: int, initial_q: object, *, capacity: int = 1024):
        if int(delay_ns) != delay_ns or delay_ns < 0:
            raise SampleError(f'delay_ns must be a non-negative integer, got {delay_ns!r}')
        self.delay_ns = int(delay_ns)
        q0 = vec2(initial_q, 'initial_q')
        self._held = DelaySample(-1 << 62, q0, np.zeros(2))
        self._stamps = np.zeros(max(capacity, 1), dtype=np.int64)
        self._data = np.zeros((max(capacity, 1), 4))
        self._meta = np.zeros(2, dtype=np.int64)
        self._last_stamp: int | None = None
        self._last_query: int | None = None

    def __len__(self) -> int:
        """Samples pushed and not yet due."""
        return int(self._meta[_TAIL] - self._meta[_HEAD])

    def push(self, stamp_ns: int, q: object, qd: object) -> None:
        """Append a sample stamped ``stamp_ns``.

        :raises SampleError: shapes are not (2,), values not finite, or the stamp is older than
            the previous one (a constant delay preserves order, so samples must come in order).
        """
        qq, vv = vec2(q, 'q'), vec2(qd, 'qd')
        stamp = int(stamp_ns)
        if self._last_stamp is not None and stamp < self._last_stamp:
            raise SampleError(f'sample stamp {stamp} ns is older than the previous one '
                              f'({self._last_stamp} ns); push samples in stamp order')
        if not dl_push(self._stamps, self._data, self._meta, stamp, qq[0], qq[1], vv[0], vv[1]):
            self._grow()
            dl_push(self._stamps, self._data, self._meta, stamp, qq[0], qq[1], vv[0], vv[1])
        self._last_stamp = stamp

    def pop_due(self, t_ns: int) -> list[DelaySample]:
        """Remove and return, oldest first, every sample due at ``t_ns``.

        :raises SampleError: ``t_ns`` is earlier than a previous query (time runs forward).
        """
        t = int(t_ns)
        if self._last_query is not None and t < self._last_query:
            raise SampleError(f'query time {t} ns is earlier than the previous query '
                              f'({self._last_query} ns)')
        self._last_query = t
        out = []
        while True:
            slot = dl_due(self._stamps, self._meta, t, self.delay_ns)
            if slot < 0:
                break
            row = self._data[slot]
            out.append(DelaySample(int(self._stamps[slot]), row[0:2].copy(), row[2:4].copy()))
        if out:
            self._held = out[-1]
        return out

    def sample_at(self, t_ns: int) -> DelaySample:
        """The sample valid at ``t_ns - T``: the latest due one, else the initial state."""
        self.pop_due(t_ns)
        return self._held

    def _grow(self) -> None:
        cap = self._stamps.shape[0]
        order = (np.arange(self._meta[_HEAD], self._meta[_TAIL]) % cap).astype(np.int64)
        stamps = np.zeros(2 * cap, dtype=np.int64)
        data = np.zeros((2 * cap, 4))
        n = order.size
        stamps[:n] = self._stamps[order]
        data[:n] = self._data[order]
        self._stamps, self._data = stamps, data
        self._meta[:] = (0, n)
