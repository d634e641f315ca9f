"""The constant delay line."""

from __future__ import annotations

import numpy as np
import pytest

from teleop_core.delay import DelayLine
from teleop_core.errors import SampleError

H = 250_000  # ns


def _sample(k: int) -> tuple[list[float], list[float]]:
    return [0.001 * k, -0.002 * k], [float(k), -float(k)]


def test_exact_for_a_delay_that_is_a_whole_number_of_steps() -> None:
    line = DelayLine(400 * H, initial_q=[0.5, 0.25], capacity=8)  # grows as it fills
    for k in range(2000):
        line.push(k * H, *_sample(k))
        held = line.sample_at(k * H)
        if k < 400:
            assert held.stamp < 0
            np.testing.assert_array_equal(held.q, [0.5, 0.25])   # history at rest
            np.testing.assert_array_equal(held.qd, [0.0, 0.0])
        else:
            assert held.stamp == (k - 400) * H
            np.testing.assert_array_equal(held.q, _sample(k - 400)[0])
            np.testing.assert_array_equal(held.qd, _sample(k - 400)[1])
    assert len(line) == 400  # stamps 1600..1999 still in flight


def test_between_samples_the_latest_due_one_is_held() -> None:
    line = DelayLine(1_000_000, initial_q=[0.0, 0.0])
    for k in range(10):
        line.push(k * 1_000_000, *_sample(k))
    assert line.sample_at(4_999_999).stamp == 3_000_000
    assert line.sample_at(5_000_000).stamp == 4_000_000


def test_zero_delay_delivers_at_once_and_in_order() -> None:
    line = DelayLine(0, initial_q=[0.0, 0.0])
    for k in range(3):
        line.push(k, *_sample(k))
    assert [s.stamp for s in line.pop_due(2)] == [0, 1, 2]


def test_out_of_order_and_bad_samples_are_refused() -> None:
    line = DelayLine(10, initial_q=[0.0, 0.0])
    line.push(100, [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(SampleError, match='older'):
        line.push(99, [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(SampleError, match='finite'):
        line.push(200, [np.nan, 0.0], [0.0, 0.0])
    with pytest.raises(SampleError, match='shape'):
        line.push(200, [0.0], [0.0, 0.0])
    line.sample_at(500)
    with pytest.raises(SampleError, match='earlier'):
        line.sample_at(400)
    with pytest.raises(SampleError, match='non-negative'):
        DelayLine(-1, initial_q=[0.0, 0.0])
