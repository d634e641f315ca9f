"""Delay records of the channel and the delay in force they give, for the sides and the report."""

from __future__ import annotations

import pytest

from teleop_core.delay_changes import DelayChange, DelayChangeError, DelaySchedule, line_feeding
from teleop_core.report import DelaysInForce
from teleop_core.topics import CUSTOM_BACKWARD_DELAY, CUSTOM_FORWARD_DELAY

MS = 1_000_000
T0 = 1_700_000_000_000_000_000


def test_a_change_round_trips_through_its_key_values() -> None:
    change = DelayChange('forward', 0.1, 0.2, T0, certified=False)
    assert DelayChange.from_values(dict(change.values())) == change
    assert 'NOT certified' in change.message()
    assert DelayChange('backward', 0.1, 0.1, T0, 'start').message() == \
        'backward delay 0.1 s at start'


@pytest.mark.parametrize(('drop', 'replace', 'match'), [
    ('time_ns', None, "lacks 'time_ns'"),
    (None, ('line', 'sideways'), 'not one of'),
    (None, ('new_delay_s', 'soon'), 'forward line'),
    (None, ('new_delay_s', 'inf'), 'finite and >= 0'),
    (None, ('old_delay_s', '-0.1'), 'finite and >= 0'),
])
def test_a_malformed_record_is_refused_naming_the_key(drop: str | None,
                                                      replace: tuple[str, str] | None,
                                                      match: str) -> None:
    values = dict(DelayChange('forward', 0.1, 0.2, T0).values())
    if drop:
        del values[drop]
    if replace:
        values[replace[0]] = replace[1]
    with pytest.raises(DelayChangeError, match=match):
        DelayChange.from_values(values)


def test_the_schedule_gives_the_delay_in_force_on_both_sides_of_a_change() -> None:
    s = DelaySchedule(100 * MS)
    s.add(T0, 200 * MS)
    assert s.at(T0 - 1) == 100 * MS
    assert s.at(T0) == 200 * MS  # a change applies from its own time on
    s.add(T0 - 10 * MS, 150 * MS)  # an older record takes its place in time
    assert [s.at(T0 - 10 * MS - 1), s.at(T0 - 1), s.at(T0 + 1)] == [100 * MS, 150 * MS, 200 * MS]
    assert s.changes == [(T0 - 10 * MS, 150 * MS), (T0, 200 * MS)]


def test_the_forward_line_feeds_the_slave() -> None:
    assert line_feeding('slave') == 'forward'
    assert line_feeding('master') == 'backward'
    with pytest.raises(ValueError, match='side'):
        line_feeding('channel')


def test_the_report_measures_each_sample_against_the_delay_then_in_force() -> None:
    """Before the change a sample on the old delay is on time, after it one on the new delay."""
    in_force = DelaysInForce({CUSTOM_FORWARD_DELAY: '0.1', CUSTOM_BACKWARD_DELAY: '0.05'})
    in_force.record(dict(DelayChange('forward', 0.1, 0.1, T0 - 5_000 * MS, 'start').values()))
    in_force.record(dict(DelayChange('forward', 0.1, 0.2, T0).values()))
    before, after = T0 - 1 * MS, T0 + 150 * MS
    assert in_force.lateness_ns('slave', before - 100 * MS, before) == 0
    assert in_force.lateness_ns('slave', after - 200 * MS, after) == 0
    # The same samples against the other delay: late by 100 ms, or 100 ms early.
    assert in_force.lateness_ns('slave', after - 100 * MS, after) == -100 * MS
    assert in_force.lateness_ns('slave', before - 200 * MS, before) == 100 * MS
    # The other line kept its delay.
    assert in_force.lateness_ns('master', after - 50 * MS, after) == 0
    assert [c['reason'] for c in in_force.changes] == ['start', 'update']


def test_without_configured_delays_the_start_record_gives_them() -> None:
    in_force = DelaysInForce({})
    assert in_force.lateness_ns('master', 0, 1) is None
    in_force.record(dict(DelayChange('backward', 0.05, 0.05, T0, 'start').values()))
    assert in_force.lateness_ns('master', T0, T0 + 50 * MS) == 0
    assert in_force.lateness_ns('slave', T0, T0 + 50 * MS) is None


def test_a_record_carries_the_reconstruction_lead_and_the_line_delay() -> None:
    """The delays are the configured ones; the line's are those less the lead, both ways."""
    change = DelayChange('forward', 0.1, 0.15, T0, lead_s=0.001)
    back = DelayChange.from_values(dict(change.values()))
    assert back == change
    assert (back.line_old_s, back.line_new_s) == (pytest.approx(0.099), pytest.approx(0.149))
    values = dict(change.values())
    del values['lead_s']  # a record written without one: no lead
    assert DelayChange.from_values(values).line_new_s == 0.15
    with pytest.raises(DelayChangeError, match='>= the lead'):
        DelayChange.from_values({**dict(change.values()), 'lead_s': '0.2'})
