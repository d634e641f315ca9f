"""A FIFO of opaque stamped items, each released at stamp + delay, order kept.

This is the queue of the delay channel node, which forwards serialized messages without decoding
them. It follows the same rule as :class:`teleop_core.delay.DelayLine` (a sample stamped ``s`` is
due at ``s + T``) but is a different thing, kept apart on purpose:

* the items are opaque (the channel's serialized bytes), where ``DelayLine`` stores (q, qd) in
  compiled kernels that the offline simulator's inner loop shares;
* items leave in arrival order, whatever their stamps (a sample is never released before the one
  ahead of it), where ``DelayLine`` refuses a stamp older than the previous one;
* the delay may change at run time (a parameter update); items in flight then become due at
  their stamp plus the new delay, still in order;
* nothing is held once released: the receiver holds the last sample, not the channel.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Generic, NamedTuple, TypeVar

__all__ = ['DelayFifo', 'Released', 'next_due', 'pop_due']

T = TypeVar('T')


class DelayFifo(Generic[T]):
    """FIFO of ``(stamp, item)``; the head is due at its stamp + :attr:`delay_ns`.

    :param delay_ns: the delay T, ns (it may be changed later by assigning :attr:`delay_ns`).
    """

    def __init__(self, delay_ns: int):
        self.delay_ns = delay_ns
        self._queue: deque[tuple[int, T]] = deque()
        self.max_len = 0
        """Most items ever queued at once."""

    def __len__(self) -> int:
        """Items queued, not yet released."""
        return len(self._queue)

    def push(self, stamp_ns: int, item: T) -> None:
        """Queue ``item`` stamped ``stamp_ns`` behind everything already queued."""
        self._queue.append((stamp_ns, item))
        self.max_len = max(self.max_len, len(self._queue))

    def due(self) -> int | None:
        """Time (ns) at which the head item is due, or None when empty."""
        if not self._queue:
            return None
        return self._queue[0][0] + self.delay_ns

    def pop(self) -> tuple[int, T]:
        """Remove and return the head ``(stamp, item)``, due or not.

        :raises IndexError: the FIFO is empty.
        """
        return self._queue.popleft()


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
