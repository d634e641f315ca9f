"""Catching a fixed-step stepper up with the clock, stopping at every sample boundary.

A node that integrates an arm in real time wakes at irregular times; when it wakes, the step the
clock says is due may be several steps ahead. :class:`CatchUp` advances the stepper there in
chunks that never cross a sample boundary (every ``publish_every`` steps), so that each sample is
published with the state of its own step, once, however late the wake-up was. A caller with
events of its own (a command that acts at a given step, a watchdog expiry) gets the stepper
stopped at each of them too. The side node's sim mode and the stand-alone arm simulator both run
this loop.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

__all__ = ['CatchUp', 'Steppable']


class Steppable(Protocol):
    """A stepper at integer step ``k`` that advances by whole steps."""

    @property
    def k(self) -> int:
        """Current step."""

    def advance(self, n: int) -> None:
        """Advance ``n`` steps."""


class CatchUp:
    """Advances a stepper to the due step, publishing at every sample boundary once.

    :param publish_every: steps per published sample (a boundary is a step ``k`` with
        ``k % publish_every == 0``).
    :raises ValueError: ``publish_every < 1``.
    """

    def __init__(self, publish_every: int):
        if publish_every < 1:
            raise ValueError(f'publish_every must be >= 1, got {publish_every}')
        self.every = publish_every
        self.published_k = -1
        """Step of the last published sample (-1: none yet)."""

    def run(self, stepper: Steppable, k_due: int, publish: Callable[[], None],
            at_stop: Callable[[], int | None] | None = None) -> int | None:
        """Advance ``stepper`` to step ``k_due``; return the steps advanced (None: ahead already).

        At every step where it stops, ``at_stop`` runs first (it applies what is due at that
        step and returns the next step at which it must run again, or None), then ``publish``
        runs if the step is a sample boundary not yet published. The stepper stops at ``k_due``,
        at every boundary and at every step ``at_stop`` names.
        """
        k0 = stepper.k
        if k_due < k0:
            return None
        every = self.every
        while True:
            event = at_stop() if at_stop is not None else None
            k = stepper.k
            if k % every == 0 and k > self.published_k:
                publish()
                self.published_k = k
            if k >= k_due:
                return k_due - k0
            target = min(k_due, (k // every + 1) * every)
            if event is not None:
                target = min(target, max(event, k + 1))
            stepper.advance(target - k)
