"""Reconstruction of the remote signal between link samples: exactness, delay, bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from teleop_core.reconstruction import (
    MODES,
    R_SIZE,
    extra_delay,
    recon_init,
    recon_params,
    recon_push,
    recon_step,
)

P = 1e-3            # sample period, s
H = P / 4           # controller step, s
SLOPE = np.array([0.3, -1.1, 2.0, 0.7])
OFFSET = np.array([1.2, 0.6, 0.0, -0.4])
RNG = np.random.default_rng(11)


def _ramp(s: float) -> np.ndarray:
    return OFFSET + SLOPE * s


def _state(x0: np.ndarray | None = None) -> np.ndarray:
    rs = np.zeros(R_SIZE)
    x = OFFSET if x0 is None else x0
    recon_init(rs, *map(float, x))
    return rs


def _push(rs: np.ndarray, stamp: float, x: np.ndarray) -> None:
    recon_push(rs, stamp, *map(float, x))


def _at(mode: str, rs: np.ndarray, t_remote: float, tau: float = 0.0) -> np.ndarray:
    out = np.zeros(4)
    recon_step(recon_params(mode, tau), rs, t_remote, H, out)
    return out


def _ramp_state(n: int) -> np.ndarray:
    rs = _state(_ramp(0.0))
    for i in range(n):
        _push(rs, i * P, _ramp(i * P))
    return rs


def test_zoh_holds_the_newest_sample_whatever_the_time() -> None:
    rs = _ramp_state(3)
    for t in (2 * P, 2.5 * P, 10 * P):
        np.testing.assert_array_equal(_at('zoh', rs, t), _ramp(2 * P))


def test_zoh_before_any_sample_is_the_initial_state() -> None:
    np.testing.assert_array_equal(_at('zoh', _state(), 0.0), OFFSET)


@pytest.mark.parametrize('frac', [0.0, 0.25, 0.5, 1.0])
def test_extrapolation_reproduces_a_ramp_after_two_samples(frac: float) -> None:
    rs = _ramp_state(2)
    np.testing.assert_allclose(_at('extrapolate', rs, P + frac * P), _ramp(P + frac * P),
                               rtol=0, atol=1e-12)


def test_extrapolation_holds_with_a_single_sample() -> None:
    rs = _state(_ramp(0.0))
    _push(rs, 0.0, _ramp(0.0))
    np.testing.assert_array_equal(_at('extrapolate', rs, 0.5 * P), _ramp(0.0))


def test_extrapolation_goes_at_most_one_period_ahead() -> None:
    rs = _ramp_state(2)
    np.testing.assert_allclose(_at('extrapolate', rs, 5 * P), _ramp(2 * P), atol=1e-12)


@pytest.mark.parametrize('frac', [0.0, 0.3, 0.75, 1.0])
def test_interpolation_is_a_ramp_exactly_one_period_late(frac: float) -> None:
    rs = _ramp_state(4)
    t = 3 * P + frac * P
    np.testing.assert_allclose(_at('interpolate', rs, t), _ramp(t - P), rtol=0, atol=1e-12)


def test_interpolation_never_extrapolates_past_a_late_sample() -> None:
    rs = _ramp_state(4)
    np.testing.assert_allclose(_at('interpolate', rs, 3 * P + 1.5 * P), _ramp(3 * P), atol=1e-12)
    # ... and never reads before the previous sample either
    np.testing.assert_allclose(_at('interpolate', rs, 3 * P - 0.5 * P), _ramp(2 * P), atol=1e-12)


def test_interpolation_is_continuous_across_arrivals() -> None:
    """From the start, when the first sample (stamp 0) is the initial state, as in the scenario."""
    rs = _state(OFFSET)
    for i in range(8):
        before = _at('interpolate', rs, i * P)
        _push(rs, i * P, OFFSET if i == 0 else RNG.normal(size=4))
        after = _at('interpolate', rs, i * P)
        np.testing.assert_allclose(after, before, atol=1e-12)


def test_interpolation_shows_the_initial_state_until_two_samples_arrived() -> None:
    rs = _state(OFFSET)
    _push(rs, 0.0, OFFSET + 1.0)
    np.testing.assert_array_equal(_at('interpolate', rs, 0.5 * P), OFFSET)
    _push(rs, P, OFFSET + 2.0)
    np.testing.assert_allclose(_at('interpolate', rs, 1.5 * P), OFFSET + 1.5, atol=1e-12)


def test_samples_with_equal_stamps_hold_the_newest() -> None:
    rs = _ramp_state(2)
    _push(rs, P, _ramp(5 * P))
    for mode in ('extrapolate', 'interpolate'):
        np.testing.assert_array_equal(_at(mode, rs, 1.5 * P), _ramp(5 * P))


def test_interpolation_stays_between_the_last_two_samples() -> None:
    rs = _state()
    for i in range(50):
        _push(rs, i * P, RNG.normal(scale=5.0, size=4))
        if i < 1:
            continue
        lo = np.minimum(rs[2:6], rs[6:10])
        hi = np.maximum(rs[2:6], rs[6:10])
        for frac in RNG.uniform(-1.0, 2.0, 5):
            y = _at('interpolate', rs, i * P + frac * P)
            assert np.all(y >= lo - 1e-12)
            assert np.all(y <= hi + 1e-12)


def test_filter1_step_response_is_the_exact_exponential() -> None:
    rs = _state(np.zeros(4))
    _push(rs, 0.0, np.ones(4))
    tau = 2 * P
    p = recon_params('filter1', tau)
    out = np.zeros(4)
    for n in range(1, 41):
        recon_step(p, rs, n * H, H, out)
        np.testing.assert_allclose(out, 1.0 - math.exp(-n * H / tau), rtol=1e-12)


@pytest.mark.parametrize('mode', ['filter1', 'filter2'])
def test_filters_neither_overshoot_nor_stall(mode: str) -> None:
    rs = _state(np.zeros(4))
    _push(rs, 0.0, np.ones(4))
    p = recon_params(mode, P)
    out = np.zeros(4)
    prev = np.zeros(4)
    for n in range(400):
        recon_step(p, rs, n * H, H, out)
        assert np.all(out >= prev)
        assert np.all(out <= 1.0)
        prev = out.copy()
    np.testing.assert_allclose(out, 1.0, atol=1e-9)


@pytest.mark.parametrize('mode', list(MODES))
def test_lag_of_a_slow_ramp_is_the_stated_extra_delay(mode: str) -> None:
    """The stated extra delay is the mean lag behind the stamps of a sampled ramp (fine steps)."""
    tau = P if mode.startswith('filter') else 0.0
    p = recon_params(mode, tau)
    rs = _state(_ramp(0.0))
    out = np.zeros(4)
    lags = []
    n = 40           # controller steps per sample: close to continuous time
    h = P / n
    for k in range(100 * n):
        t = k * h
        if k % n == 0:
            _push(rs, t, _ramp(t))
        recon_step(p, rs, t, h, out)
        if k >= 50 * n:
            lags.append((_ramp(t) - out)[0] / SLOPE[0])
    assert np.mean(lags) == pytest.approx(extra_delay(mode, P, tau), abs=2 * h)


@pytest.mark.parametrize('mode', list(MODES))
def test_outputs_stay_finite_on_large_inputs(mode: str) -> None:
    p = recon_params(mode, P if mode.startswith('filter') else 0.0)
    rs = _state()
    out = np.zeros(4)
    for i in range(200):
        if i % 4 == 0:
            _push(rs, i * H, RNG.normal(scale=1e6, size=4))
        recon_step(p, rs, i * H, H, out)
        assert np.all(np.isfinite(out))
        assert np.all(np.abs(out) <= 3 * np.abs(rs[2:10]).max())


def test_unknown_mode_is_refused() -> None:
    with pytest.raises(ValueError, match='one of'):
        recon_params('spline')
    with pytest.raises(ValueError, match='one of'):
        extra_delay('spline', P)


@pytest.mark.parametrize('tau', [0.0, -1e-3, math.inf, math.nan])
def test_filter_needs_a_positive_time_constant(tau: float) -> None:
    with pytest.raises(ValueError, match='time constant'):
        recon_params('filter1', tau)


def test_non_filter_modes_ignore_the_time_constant() -> None:
    assert recon_params('interpolate', 0.0)[0] == MODES['interpolate']
