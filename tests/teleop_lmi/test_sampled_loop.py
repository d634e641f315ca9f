"""The exact sampled driver loop: root counting against the written-out system, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from teleop_core.config import TeleopConfig
from teleop_lmi.certificate import exact_decay_rate
from teleop_lmi.errors import LmiInputError
from teleop_lmi.linear_loop import linear_loop
from teleop_lmi.sampled_loop import DriverTiming, decays_at, discrete_loop, sampled_decay_rate

from .lifted import lifted_rate

# (T_m, T_s, rate, latency): whole and fractional periods of delay and latency, no delay.
# The fractional cases cost about 1 s each and run in the full suite only.
CASES = [(0.01, 0.012, 1000.0, 0.0), (0.0, 0.0, 1000.0, 0.0),
         pytest.param(0.0105, 0.01, 1000.0, 0.0015, marks=pytest.mark.slow),
         pytest.param(0.0123, 0.0071, 1000.0, 0.0022, marks=pytest.mark.slow),
         pytest.param(0.005, 0.0, 500.0, 0.003, marks=pytest.mark.slow)]


@pytest.mark.parametrize(('tm', 'ts', 'rate', 'latency'), CASES)
def test_root_count_gives_the_spectral_radius_of_the_written_out_loop(
        preset_config: TeleopConfig, tm: float, ts: float, rate: float, latency: float) -> None:
    """-ln(rho)/h of the dense lifted matrix (built independently) is the counted rate."""
    loop = linear_loop(preset_config)
    timing = DriverTiming(rate, latency)
    ref = lifted_rate(loop, tm, ts, timing)
    got = sampled_decay_rate(discrete_loop(loop, tm, ts, timing))
    assert got <= ref + 1e-9
    assert got == pytest.approx(ref, rel=2e-4, abs=2e-4)


@pytest.mark.slow
def test_rate_test_holds_just_below_and_fails_just_above(baseline: TeleopConfig) -> None:
    """decays_at is exact: both sides of the computed rate, for a stable and an unstable loop."""
    loop = linear_loop(baseline)
    for timing in (DriverTiming(2000.0, 0.0), DriverTiming(1000.0, 0.0005)):
        model = discrete_loop(loop, 0.1, 0.1, timing)
        rate = sampled_decay_rate(model)
        assert decays_at(model, rate - 0.01 * max(1.0, abs(rate)))
        assert not decays_at(model, rate + 0.01 * max(1.0, abs(rate)))


@pytest.mark.slow
def test_fast_driver_approaches_the_continuous_loop(baseline: TeleopConfig) -> None:
    """At 8 kHz without latency the sampled rate is within 2 % of the continuous exact rate."""
    loop = linear_loop(baseline)
    cont, _ = exact_decay_rate(loop, 0.1, 0.1)
    sampled = sampled_decay_rate(discrete_loop(loop, 0.1, 0.1, DriverTiming(8000.0, 0.0)))
    assert sampled == pytest.approx(cont, rel=0.02)


@pytest.mark.slow
def test_latency_and_slow_sampling_destabilize(baseline: TeleopConfig) -> None:
    """Baseline holds at 2 kHz without latency, and is unstable at 1 kHz or with 0.5 ms."""
    loop = linear_loop(baseline)

    def rate(hz: float, lat: float) -> float:
        return sampled_decay_rate(discrete_loop(loop, 0.1, 0.1, DriverTiming(hz, lat)))

    assert rate(2000.0, 0.0) > baseline.min_decay_rate
    assert rate(1000.0, 0.0) < 0.0
    assert rate(2000.0, 0.0005) < 0.0


def test_unused_states_are_dropped() -> None:
    """Whole-period delays and latency need no interpolation sample and no early command."""
    from teleop_core.config import load_config

    from .conftest import CONFIG
    loop = linear_loop(load_config(CONFIG))
    whole = discrete_loop(loop, 0.1, 0.1, DriverTiming(1000.0, 0.001))
    split = discrete_loop(loop, 0.1005, 0.1, DriverTiming(1000.0, 0.0015))
    assert whole.a.shape[0] < split.a.shape[0]
    assert whole.steps == 200
    assert np.all(np.isfinite(split.a))


@pytest.mark.parametrize(('rate', 'latency'), [(0.0, 0.0), (-1.0, 0.0), (math.nan, 0.0),
                                               (1000.0, -1e-3), (1000.0, math.inf)])
def test_bad_timing_is_refused(rate: float, latency: float) -> None:
    with pytest.raises(LmiInputError):
        DriverTiming(rate, latency)


def test_negative_delay_is_refused(baseline: TeleopConfig) -> None:
    with pytest.raises(LmiInputError, match='forward delay'):
        discrete_loop(linear_loop(baseline), -0.1, 0.1, DriverTiming(1000.0, 0.0))
