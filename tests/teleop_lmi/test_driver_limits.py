"""driver_limits: presets, largest k, admissible rates and largest latency of the driver."""

from __future__ import annotations

import pytest

from teleop_core.config import load_config
from teleop_lmi.driver import LATENCY_STEP, driver_limits, driver_passes

from .conftest import CONFIG


@pytest.mark.slow
def test_limits_are_boundaries_of_the_certificate() -> None:
    """Each reported limit passes and one grid step (or bisection step) beyond it fails."""
    low = load_config(CONFIG, gains='low')
    res = driver_limits(low)
    assert res.presets == {'low': True, 'baseline': False, 'high': False}
    assert res.max_k is not None
    assert 30.0 <= res.max_k < 100.0  # low (k = 30) passes, baseline (k = 100) does not
    key = 'gain_presets.low.k'
    assert driver_passes(low.with_overrides(**{key: res.max_k}))
    assert not driver_passes(low.with_overrides(**{key: res.max_k * 1.05}))
    assert res.max_latency is not None
    assert driver_passes(low, latency_s=res.max_latency)
    assert not driver_passes(low, latency_s=res.max_latency + LATENCY_STEP)
    assert res.rates[4000.0]
    assert res.min_rate is not None
    assert res.rates[res.min_rate]
    assert not res.rates[250.0]
