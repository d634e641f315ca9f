"""LinkStats: delay error, loss, order and duplicates of the remote samples (no DDS)."""

from __future__ import annotations

import pytest

from teleop_runtime.link_stats import LinkStats

MS = 1_000_000


def _arrive_all(link: LinkStats, stamps: list[int], delay_ns: int) -> None:
    for s in stamps:
        link.arrive(s, s + delay_ns)


def test_a_clean_stream_at_the_expected_delay() -> None:
    link = LinkStats(expected_delay_ns=50 * MS, period_ns=MS)
    _arrive_all(link, [k * MS for k in range(1, 101)], 50 * MS)
    d = link.to_dict()
    assert (d['received'], d['lost'], d['reordered'], d['duplicates']) == (100, 0, 0, 0)
    assert d['late'] == []
    err = d['delay_error_ms']
    assert isinstance(err, dict)
    assert err['max'] == 0.0
    assert err['within_1'] == 1.0
    assert d['expected_delay_ms'] == 50.0


def test_gaps_count_as_lost_samples_and_old_stamps_as_reordered_or_duplicated() -> None:
    link = LinkStats(expected_delay_ns=0, period_ns=MS)
    _arrive_all(link, [1 * MS, 2 * MS, 5 * MS], 0)
    link.out_of_order(4 * MS)  # 4 came after 5: refused at the gate, reordered
    link.out_of_order(5 * MS)  # 5 again: a duplicate
    _arrive_all(link, [6 * MS], 0)
    d = link.to_dict()
    assert d['lost'] == 2  # 3 and 4 missing when 5 arrived
    assert d['reordered'] == 1
    assert d['duplicates'] == 1
    assert d['received'] == 4


def test_samples_more_than_1_ms_off_are_listed_with_their_stamps() -> None:
    """Both sides of the 1 ms boundary; early counts as off too."""
    link = LinkStats(expected_delay_ns=20 * MS, period_ns=MS)
    link.arrive(1 * MS, 21 * MS + 1 * MS)          # exactly 1 ms late: not listed
    link.arrive(2 * MS, 22 * MS + 1 * MS + 1000)   # just over 1 ms late
    link.arrive(3 * MS, 23 * MS - 2 * MS)          # 2 ms early
    d = link.to_dict()
    assert d['late'] == [[2 * MS, pytest.approx(1.001)], [3 * MS, pytest.approx(-2.0)]]
    assert d['worst'][0] == [3 * MS, pytest.approx(-2.0)]
