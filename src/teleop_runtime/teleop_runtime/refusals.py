"""The counts of the samples a node refused, per reason and per input.

A refused sample never reaches a control or adaptive law. What is plausible is decided by
``teleop_core.plausibility`` (each side node keeps one ``SampleGate`` per input; the channel
checks the stamps); a node counts each refusal here, for its statistics and diagnostics.
This module does not import rclpy.
"""

from __future__ import annotations

from teleop_core.plausibility import Reason

__all__ = ['REASONS', 'Refusals']

REASONS = (*(r.value for r in Reason), 'malformed', 'queue_full')
"""Why a sample is refused: the plausibility reasons, plus ``malformed`` (bytes that do not
decode) and ``queue_full`` (a channel line at its bound)."""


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
