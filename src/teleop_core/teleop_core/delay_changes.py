"""The delays in force on the channel's lines, and their changes as a run records them.

The channel publishes the delay of each line when it starts and every accepted run-time change
(``ros2 param set /channel channel.forward_delay 0.2``) on :data:`teleop_core.topics.DELAY_TOPIC`
as a ``diagnostic_msgs/DiagnosticStatus`` whose key/values are :meth:`DelayChange.values`. The side
nodes and ``teleop-report`` rebuild from them the delay in force at any time
(:class:`DelaySchedule`): the channel applies a new delay to the samples still in flight, so the
delay a sample got is the one in force when it left the channel.
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping
from dataclasses import dataclass

from teleop_core.impairments import LINES

__all__ = ['DelayChange', 'DelayChangeError', 'DelaySchedule', 'line_feeding']

REASONS = ('start', 'update')


class DelayChangeError(ValueError):
    """A delay change record is malformed (a key missing, a value of the wrong type)."""


def line_feeding(side: str) -> str:
    """The line whose samples ``side`` receives: 'forward' feeds the slave."""
    if side not in ('master', 'slave'):
        raise ValueError(f"side must be 'master' or 'slave', got {side!r}")
    return LINES[0] if side == 'slave' else LINES[1]


@dataclass(frozen=True)
class DelayChange:
    """The delay of ``line`` set to ``new_s`` at ROS time ``time_ns`` (``old_s`` before)."""

    line: str
    old_s: float
    new_s: float
    time_ns: int
    reason: str = 'update'
    """'start': the delay the channel started with; 'update': a run-time change."""
    certified: bool = True
    lead_s: float = 0.0
    """How much earlier than the delay the line delivers (the receiver's reconstruction lead,
    :attr:`teleop_core.config.TeleopConfig.reconstruction_lead`): the line's delay is the
    delay less this."""

    @property
    def line_old_s(self) -> float:
        """The line's delay before the change, s."""
        return self.old_s - self.lead_s

    @property
    def line_new_s(self) -> float:
        """The line's delay after the change, s: what a sample's arrival is measured against."""
        return self.new_s - self.lead_s

    def values(self) -> list[tuple[str, str]]:
        """The key/values of the DiagnosticStatus that carries the change."""
        return [('line', self.line), ('old_delay_s', repr(self.old_s)),
                ('new_delay_s', repr(self.new_s)), ('time_ns', str(self.time_ns)),
                ('reason', self.reason), ('certified', str(self.certified).lower()),
                ('lead_s', repr(self.lead_s))]

    def message(self) -> str:
        """One line for the status message and the logs."""
        if self.reason == 'start':
            return f'{self.line} delay {self.new_s:g} s at start'
        extra = '' if self.certified else ' (NOT certified, allow_uncertified = 1)'
        return f'{self.line} delay {self.old_s:g} s -> {self.new_s:g} s{extra}'

    @classmethod
    def from_values(cls, values: Mapping[str, str]) -> DelayChange:
        """Parse the key/values written by :meth:`values`.

        :raises DelayChangeError: a key is missing or a value does not parse; names the key.
        """
        def get(key: str) -> str:
            try:
                return values[key]
            except KeyError:
                raise DelayChangeError(f'delay change record lacks {key!r} '
                                       f'(has {sorted(values)})') from None
        line, reason = get('line'), get('reason')
        if line not in LINES or reason not in REASONS:
            raise DelayChangeError(f'delay change record: line {line!r} / reason {reason!r} '
                                   f'not one of {LINES} / {REASONS}')
        try:
            old, new, t = float(get('old_delay_s')), float(get('new_delay_s')), int(get('time_ns'))
            lead = float(values.get('lead_s', '0'))  # absent: a record without a lead
        except ValueError as exc:
            raise DelayChangeError(f'delay change record of the {line} line: {exc}') from None
        if not (0.0 <= lead <= min(old, new) and new < float('inf') and old < float('inf')):
            raise DelayChangeError(f'delay change record of the {line} line: delays must be '
                                   f'finite and >= 0 and >= the lead {lead!r} >= 0, got '
                                   f'{old!r} -> {new!r}')
        return cls(line, old, new, t, reason, get('certified') == 'true', lead)


class DelaySchedule:
    """The delay in force on one line over time, from its initial value and its changes.

    :param initial_ns: the delay before the first change, ns.
    """

    def __init__(self, initial_ns: int):
        self._times: list[int] = []
        self._delays: list[int] = [initial_ns]

    def add(self, time_ns: int, delay_ns: int) -> None:
        """From ``time_ns`` on, the delay is ``delay_ns`` (a change is placed in time order).

        Records may arrive out of order; an older one still takes its place in time.
        """
        i = bisect.bisect_right(self._times, time_ns)
        self._times.insert(i, time_ns)
        self._delays.insert(i + 1, delay_ns)

    def at(self, time_ns: int) -> int:
        """The delay in force at ``time_ns`` (a change applies from its own time on)."""
        return self._delays[bisect.bisect_right(self._times, time_ns)]

    @property
    def changes(self) -> list[tuple[int, int]]:
        """(time ns, new delay ns) of every change, in time order."""
        return list(zip(self._times, self._delays[1:], strict=True))
