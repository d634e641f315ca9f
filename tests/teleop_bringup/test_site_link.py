"""The other site's statistics are bounded before they cross to the coordinator."""

from __future__ import annotations

import json

from teleop_bringup.site_link import bounded


def test_small_statistics_pass_unchanged() -> None:
    stats = {'slave': {'remote': {'late': [[1, 2.0]] * 5, 'lost': 0}}}
    assert bounded(stats, limit=10_000) is stats


def test_long_lists_are_cut_to_fit_and_say_how_long_they_were() -> None:
    late = [[i, 1.5] for i in range(50_000)]
    stats = {'slave': {'remote': {'late': late, 'lost': 0}, 'cpu': {'cpu_share': 0.1}}}
    limit = 100_000
    assert len(json.dumps(stats)) > limit
    small = bounded(stats, limit=limit)
    assert len(json.dumps(small)) <= limit
    remote = small['slave']['remote']
    assert remote['late'] == late[:len(remote['late'])]
    assert remote['late_cut'] == 50_000
    assert remote['lost'] == 0
    assert small['slave']['cpu'] == {'cpu_share': 0.1}


def test_statistics_that_cannot_fit_become_an_error() -> None:
    stats = {f'node{i}': 'x' * 1000 for i in range(200)}
    assert 'error' in bounded(stats, limit=10_000)
