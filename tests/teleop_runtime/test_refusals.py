"""Refusals: every refused sample counted per reason and per input."""

from __future__ import annotations

from teleop_core.plausibility import Reason
from teleop_runtime.refusals import REASONS, Refusals


def test_refusals_are_counted_per_reason_and_input() -> None:
    r = Refusals()
    for source, reason in [('remote_state', 'stale'), ('remote_state', 'stale'),
                           ('operator_force', 'force')]:
        r.count(source, reason)
    assert r.to_dict() == {'total': 3, 'by_reason': {'force': 1, 'stale': 2},
                           'by_input': {'operator_force': 1, 'remote_state': 2}}


def test_every_plausibility_reason_is_a_refusal_reason() -> None:
    assert set(REASONS) == {r.value for r in Reason} | {'malformed', 'queue_full'}
