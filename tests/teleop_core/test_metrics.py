"""Gain-table metrics."""

from __future__ import annotations

import numpy as np
import pytest

from teleop_core.errors import SampleError
from teleop_core.metrics import GainMetricsAccumulator, gain_metrics


def settling_time(t: np.ndarray, err: np.ndarray) -> float | None:
    q = np.column_stack([err, np.zeros_like(err)])
    return gain_metrics(t, q, np.zeros_like(q), np.zeros_like(q)).settling_time


def test_settling_time_both_sides_of_the_threshold() -> None:
    t = np.linspace(0, 10, 1001)
    err = 0.5 * np.exp(-t)  # crosses 0.05 at ln(10)
    ts = settling_time(t, err)
    assert ts == pytest.approx(np.log(10), abs=0.011)
    assert settling_time(t, np.full_like(t, 0.049)) == 0.0
    assert settling_time(t, np.full_like(t, 0.05)) is None
    err2 = err.copy()
    err2[800] = 0.06  # a late excursion restarts the clock
    assert settling_time(t, err2) == pytest.approx(t[801])


def test_chunked_accumulation_equals_one_pass() -> None:
    """Chunked accumulation (as the bag reader feeds it) equals the one-pass result.

    The cuts include a settling instant that falls on a chunk boundary.
    """
    rng = np.random.default_rng(5)
    t = np.linspace(0, 5, 501)
    qm = np.column_stack([0.3 * np.exp(-t) * np.cos(9 * t), 0.01 * rng.normal(size=t.size)])
    qs = np.zeros_like(qm)
    tau = rng.normal(scale=20, size=qm.shape)
    whole = gain_metrics(t, qm, qs, tau)
    last_above = int(np.flatnonzero(np.abs(qm[:, 0]) >= 0.05)[-1])
    for cuts in ([37, 200, 411], [last_above + 1], [last_above], [1, 2, 3]):
        acc = GainMetricsAccumulator()
        for a, b in zip([0, *cuts], [*cuts, t.size], strict=True):
            acc.update(t[a:b], qm[a:b], qs[a:b], tau[a:b])
        got = acc.result()
        assert got.settling_time == whole.settling_time
        assert got.max_abs_e1_after_settling == whole.max_abs_e1_after_settling
        assert got.mean_abs_e1 == pytest.approx(whole.mean_abs_e1, rel=1e-12)
        assert got.rms_tau_m1 == pytest.approx(whole.rms_tau_m1, rel=1e-12)


def test_metrics_on_known_signals() -> None:
    t = np.linspace(0, 1, 101)
    qm = np.column_stack([0.1 * np.ones_like(t), np.zeros_like(t)])
    qs = np.zeros_like(qm)
    tau = np.column_stack([np.where(t < 0.5, 3.0, -4.0), np.zeros_like(t)])
    m = gain_metrics(t, qm, qs, tau)
    assert m.mean_abs_e1 == pytest.approx(0.1)
    assert m.settling_time is None
    assert m.peak_tau_m1 == 4.0
    assert m.rms_tau_m1 == pytest.approx(np.sqrt((50 * 9 + 51 * 16) / 101))
    assert set(m.to_dict()) >= {'mean_abs_e1', 'settling_time', 'rms_tau_m1', 'peak_tau_m1'}


def test_mismatched_shapes_are_refused() -> None:
    t = np.linspace(0, 1, 5)
    with pytest.raises(SampleError, match='shape'):
        gain_metrics(t, np.zeros((4, 2)), np.zeros((5, 2)), np.zeros((5, 2)))
    with pytest.raises(SampleError, match='finite'):
        gain_metrics(t, np.full((5, 2), np.nan), np.zeros((5, 2)), np.zeros((5, 2)))
