"""A FIFO of opaque stamped items, each released at stamp + delay, order kept.

This is the queue of the delay channel node, which forwards serialized messages without decoding
them. It follows the same rule as :class:`teleop_core.delay.DelayLine` (a sample stamped ``s`` is
due at ``s + T``) but is a different thing, kept apart on purpose:

* the items are opaque (the channel's serialized bytes), where ``DelayLine`` stores (q, qd) in
  compiled kernels that the offline simulator's inner loop shares;
* items leave in arrival order, whatever their stamps (a sample is never released before the one
  ahead of it, and its due time is never before that one's), where ``DelayLine`` refuses a stamp
  older than the previous one; with ``reorder`` each leaves at its own due time instead;
* each item may carry an extra delay of its own (the seeded jitter and delay profile of
  :mod:`teleop_core.impairments`): it is due at stamp + max(0, T + extra);
* the delay may change at run time (a parameter update); items in flight then become due at
  their stamp plus the new delay, still in order;
* nothing is held once released: the receiver holds the last sample, not the channel.
"""

from __future__ import annotations

import heapq
from collections import deque
from collections.abc import Sequence
from typing import Generic, NamedTuple, TypeVar

__all__ = ['DelayFifo', 'Released', 'next_due', 'pop_due']

T = TypeVar('T')


class DelayFifo(Generic[T]):
    """FIFO of ``(stamp, item)``; the head is due at its stamp + :attr:`delay_ns` (+ its extra).

    :param delay_ns: the delay T, ns (it may be changed later by assigning :attr:`delay_ns`).
    :param reorder: release each item at its own due time, ahead of earlier items due later
        (a heap ordered by stamp + extra, which the common T does not change).
    """

    def __init__(self, delay_ns: int, *, reorder: bool = False):
        self.delay_ns = delay_ns
        self.reorder = reorder
        self._queue: deque[tuple[int, int, T]] = deque()  # (stamp, extra, item)
        self._heap: list[tuple[int, int, int, int, T]] = []  # (stamp + extra, n, stamp, ...)
        self._pushed = 0
        self._last_due = -(1 << 62)
        self.max_len = 0
        """Most items ever queued at once."""

    def __len__(self) -> int:
        """Items queued, not yet released."""
        return len(self._heap) if self.reorder else len(self._queue)

    def push(self, stamp_ns: int, item: T, extra_ns: int = 0) -> None:
        """Queue ``item`` stamped ``stamp_ns`` (with its own ``extra_ns`` on top of the delay).

        In order mode it goes behind everything queued; with ``reorder``, by stamp + extra.
        """
        if self.reorder:
            heapq.heappush(self._heap, (stamp_ns + extra_ns, self._pushed, stamp_ns, extra_ns,
                                        item))
            self._pushed += 1
        else:
            self._queue.append((stamp_ns, extra_ns, item))
        self.max_len = max(self.max_len, len(self))

    def due(self) -> int | None:
        """Time (ns) at which the head item is due, or None when empty.

        In order mode never before the due time of the item released last.
        """
        if self.reorder:
            if not self._heap:
                return None
            _, _, stamp, extra, _ = self._heap[0]
            return stamp + max(0, self.delay_ns + extra)
        if not self._queue:
            return None
        stamp, extra, _ = self._queue[0]
        return max(stamp + max(0, self.delay_ns + extra), self._last_due)

    def pop(self) -> tuple[int, T]:
        """Remove and return the head ``(stamp, item)``, due or not.

        :raises IndexError: the FIFO is empty.
        """
        if self.reorder:
            _, _, stamp, _, item = heapq.heappop(self._heap)
            return stamp, item
        due = self.due()
        stamp, _, item = self._queue.popleft()
        self._last_due = due if due is not None else self._last_due
        return stamp, item


class Released(NamedTuple, Generic[T]):
    """An item taken off one of several FIFOs by :func:`pop_due`."""

    line: int
    """Index of its FIFO in the sequence given to :func:`pop_due`."""
    stamp: int
    item: T
    due: int
    """Its due time, stamp + delay, ns."""


def pop_due(lines: Sequence[DelayFifo[T]], limit_ns: int) -> list[Released[T]]:
    """Remove every head item due by ``limit_ns`` from ``lines``, earliest due first.

    Within a FIFO the order is always kept; across FIFOs the earlier due time goes first (ties:
    the FIFO listed first).
    """
    out: list[Released[T]] = []
    while True:
        best: tuple[int, int] | None = None
        for i, line in enumerate(lines):
            d = line.due()
            if d is not None and d <= limit_ns and (best is None or d < best[0]):
                best = (d, i)
        if best is None:
            return out
        due, i = best
        stamp, item = lines[i].pop()
        out.append(Released(i, stamp, item, due))


def next_due(lines: Sequence[DelayFifo[T]]) -> int | None:
    """Earliest due time of the head items of ``lines``, or None when all are empty."""
    dues = [d for line in lines if (d := line.due()) is not None]
    return min(dues) if dues else None
