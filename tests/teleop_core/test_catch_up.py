"""CatchUp: the stepper reaches the due step, every sample boundary published once, in order."""

from __future__ import annotations

import pytest

from teleop_core.catch_up import CatchUp


class _Counter:
    """A stepper that records the chunks it was advanced by."""

    def __init__(self) -> None:
        self.k = 0
        self.chunks: list[tuple[int, int]] = []

    def advance(self, n: int) -> None:
        assert n >= 1, 'advanced by nothing'
        self.chunks.append((self.k, self.k + n))
        self.k += n


def test_every_boundary_is_published_once_with_the_state_of_its_step() -> None:
    """Irregular wake-ups: each boundary sample is published once, at its own step, in order."""
    st, cu = _Counter(), CatchUp(4)
    published: list[int] = []
    for k_due in (0, 0, 3, 4, 13, 13, 14, 40):
        cu.run(st, k_due, lambda: published.append(st.k))
        assert st.k == k_due
    assert published == list(range(0, 41, 4))
    # No chunk crosses a boundary: a sample is never published with a later step's state.
    assert all(a // 4 == (b - 1) // 4 for a, b in st.chunks)


def test_returns_the_steps_advanced_and_never_goes_back() -> None:
    st, cu = _Counter(), CatchUp(4)
    assert cu.run(st, 10, lambda: None) == 10
    assert cu.run(st, 10, lambda: None) == 0
    assert cu.run(st, 9, lambda: None) is None  # the clock is behind the stepper: nothing done
    assert st.k == 10


def test_stops_at_every_event_step_before_publishing() -> None:
    """An event is applied at its own step, and before the sample of that step goes out."""
    st, cu = _Counter(), CatchUp(10)
    events = [3, 7, 10, 25]
    seen: list[tuple[str, int]] = []

    def at_stop() -> int | None:
        while events and events[0] <= st.k:
            seen.append(('event', events.pop(0)))
        return events[0] if events else None

    cu.run(st, 30, lambda: seen.append(('sample', st.k)), at_stop)
    assert seen == [('sample', 0), ('event', 3), ('event', 7), ('event', 10), ('sample', 10),
                    ('sample', 20), ('event', 25), ('sample', 30)]
    assert {b for _, b in st.chunks} == {3, 7, 10, 20, 25, 30}


def test_an_event_in_the_past_still_advances() -> None:
    """An event step at or before the current one cannot stall the loop."""
    st, cu = _Counter(), CatchUp(100)
    assert cu.run(st, 5, lambda: None, lambda: 0) == 5
    assert st.k == 5


def test_publish_every_must_be_positive() -> None:
    with pytest.raises(ValueError, match='publish_every'):
        CatchUp(0)
