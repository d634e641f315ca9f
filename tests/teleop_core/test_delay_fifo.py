"""DelayFifo: opaque items released at stamp + delay, never out of order."""

from __future__ import annotations

import pytest

from teleop_core.delay_fifo import DelayFifo, Released, next_due, pop_due

MS = 1_000_000


def test_an_item_is_due_exactly_at_stamp_plus_delay() -> None:
    """Not a nanosecond before, and at the due time itself."""
    line: DelayFifo[bytes] = DelayFifo(50 * MS)
    line.push(10 * MS, b'a')
    assert line.due() == 60 * MS
    assert pop_due([line], 60 * MS - 1) == []
    assert pop_due([line], 60 * MS) == [Released(0, 10 * MS, b'a', 60 * MS)]
    assert len(line) == 0
    assert line.due() is None


def test_arrival_order_is_kept_whatever_the_stamps() -> None:
    """An item stamped earlier than the one ahead of it waits for it (no reordering)."""
    line: DelayFifo[str] = DelayFifo(10 * MS)
    line.push(5 * MS, 'first')
    line.push(1 * MS, 'second, older stamp')
    assert pop_due([line], 12 * MS) == []  # the second is due, but the first is not yet
    got = pop_due([line], 15 * MS)
    assert [r.item for r in got] == ['first', 'second, older stamp']


def test_a_delay_change_applies_to_the_items_in_flight() -> None:
    line: DelayFifo[int] = DelayFifo(100 * MS)
    for k in range(3):
        line.push(k * MS, k)
    line.delay_ns = 20 * MS
    assert line.due() == 20 * MS
    assert [r.item for r in pop_due([line], 21 * MS)] == [0, 1]
    line.delay_ns = 200 * MS
    assert pop_due([line], 21 * MS) == []
    assert line.max_len == 3


def test_several_lines_release_earliest_due_first() -> None:
    """Across lines the due time orders the releases; each line keeps its own order."""
    fwd: DelayFifo[str] = DelayFifo(50 * MS)
    bwd: DelayFifo[str] = DelayFifo(20 * MS)
    for k in range(0, 60, 10):
        fwd.push(k * MS, f'f{k}')
        bwd.push(k * MS, f'b{k}')
    assert next_due([fwd, bwd]) == 20 * MS
    got = pop_due([fwd, bwd], 60 * MS)
    assert [r.due for r in got] == sorted(r.due for r in got)
    # b30 and f0 are both due at 50 ms, f10 and b40 at 60 ms: the line listed first goes first.
    assert [r.item for r in got] == ['b0', 'b10', 'b20', 'f0', 'b30', 'f10', 'b40']
    assert {r.line for r in got if r.item.startswith('f')} == {0}
    assert next_due([fwd, bwd]) == 50 * MS + 20 * MS
    assert next_due([DelayFifo[str](0)]) is None


def test_pop_of_an_empty_line_is_an_error() -> None:
    with pytest.raises(IndexError):
        DelayFifo[bytes](0).pop()


def test_an_item_s_extra_delay_adds_to_the_line_s_and_never_goes_below_zero() -> None:
    line: DelayFifo[str] = DelayFifo(10 * MS)
    line.push(0, 'a', extra_ns=5 * MS)
    assert line.due() == 15 * MS
    line.pop()
    line.push(20 * MS, 'b', extra_ns=-30 * MS)
    assert line.due() == 20 * MS  # stamp + max(0, T + extra)


def test_in_order_an_item_waits_for_a_later_due_one_ahead_and_is_due_with_it() -> None:
    """The release rule of teleop_core.impairments.schedule without reordering."""
    line: DelayFifo[str] = DelayFifo(10 * MS)
    line.push(0, 'slow', extra_ns=5 * MS)
    line.push(1 * MS, 'fast', extra_ns=-3 * MS)
    assert pop_due([line], 14 * MS) == []  # 'fast' is due at 8 ms but waits behind 'slow'
    assert pop_due([line], 15 * MS) == [Released(0, 0, 'slow', 15 * MS),
                                        Released(0, 1 * MS, 'fast', 15 * MS)]


def test_with_reorder_each_item_leaves_at_its_own_due_time() -> None:
    line: DelayFifo[str] = DelayFifo(10 * MS, reorder=True)
    line.push(0, 'slow', extra_ns=5 * MS)
    line.push(1 * MS, 'fast', extra_ns=-3 * MS)
    line.push(2 * MS, 'tie', extra_ns=-4 * MS)  # due 8 ms like 'fast': arrival order breaks it
    assert [r.item for r in pop_due([line], 8 * MS)] == ['fast', 'tie']
    assert pop_due([line], 14 * MS) == []
    assert pop_due([line], 15 * MS) == [Released(0, 0, 'slow', 15 * MS)]
    line.push(30 * MS, 'late')
    line.delay_ns = 0  # a delay change applies to every queued item alike
    assert [r.due for r in pop_due([line], 30 * MS)] == [30 * MS]
