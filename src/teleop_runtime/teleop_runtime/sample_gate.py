"""What a node lets in: the plausibility of an incoming sample and the counts of refusals.

A refused sample never reaches a control or adaptive law. The checks are of two kinds:

* the values (:func:`state_reason`, :func:`force_reason`): the shape, finiteness and the
  ``safety.*`` bounds of a joint state or an operator force (``teleop_core.plausibility``);
* the stamp against the receiver's clock (:func:`stamp_reason`, ``teleop_core.plausibility``'s
  stamp check): a sender's clock is never trusted for a schedule, so a stamp too far ahead, or
  older than the staleness limit, is refused.

:class:`Refusals` counts each refusal per reason, for the statistics and the diagnostics.
This module does not import rclpy.
"""

from __future__ import annotations

from collections.abc import Sequence

from teleop_core.config import SafetyParams
from teleop_core.plausibility import Reason, check_force, check_stamp, check_state

__all__ = [
    'REASONS',
    'Refusals',
    'force_reason',
    'stamp_reason',
    'state_reason',
]

REASONS = (*(r.value for r in Reason), 'malformed', 'queue_full')
"""Why a sample is refused: the plausibility reasons, plus ``malformed`` (bytes that do not
decode) and ``queue_full`` (a channel line at its bound)."""


def state_reason(safety: SafetyParams, q: Sequence[float], qd: Sequence[float]) -> str | None:
    """``shape``, ``non_finite``, ``position`` or ``velocity`` (``teleop_core.plausibility``)."""
    reason = check_state(safety, q, qd)
    return None if reason is None else reason.value


def force_reason(safety: SafetyParams, fx: float, fy: float) -> str | None:
    """``non_finite`` or ``force``: the magnitude above ``safety.force_limit``."""
    reason = check_force(safety, (fx, fy))
    return None if reason is None else reason.value


def stamp_reason(stamp_ns: int, now_ns: int, future_ns: int, max_age_ns: int | None
                 ) -> str | None:
    """Why a sample stamped ``stamp_ns`` is refused at ``now_ns``, or None when acceptable.

    ``future``: more than ``future_ns`` after ``now_ns``; ``stale``: more than ``max_age_ns``
    before it (None: no age limit).
    """
    reason = check_stamp(stamp_ns, now_ns, future_tolerance=future_ns * 1e-9,
                         max_age=None if max_age_ns is None else max_age_ns * 1e-9)
    return None if reason is None else reason.value


class Refusals:
    """Refused samples counted per reason (and per input)."""

    def __init__(self) -> None:
        self.by_reason: dict[str, int] = {}
        self.by_input: dict[str, int] = {}

    def count(self, source: str, reason: str) -> None:
        """Account one sample of ``source`` refused for ``reason``."""
        self.by_reason[reason] = self.by_reason.get(reason, 0) + 1
        self.by_input[source] = self.by_input.get(source, 0) + 1

    @property
    def total(self) -> int:
        """Samples refused so far."""
        return sum(self.by_reason.values())

    def to_dict(self) -> dict[str, object]:
        """Total, per reason and per input."""
        return {'total': self.total, 'by_reason': dict(sorted(self.by_reason.items())),
                'by_input': dict(sorted(self.by_input.items()))}
