"""Closed-loop behaviour of the offline simulator."""

from __future__ import annotations

import numpy as np
import pytest

from teleop_core.config import TeleopConfig, load_config
from teleop_core.sim import SimResult, simulate

from ..conftest import DEFAULT_CONFIG


def _max_abs_e1_after(result: object, t0: float) -> float:
    m, s = result.master, result.slave  # type: ignore[attr-defined]
    keep = m.t >= t0
    return float(np.max(np.abs(m.q[keep, 0] - s.q[keep, 0])))


def test_baseline_synchronizes_and_own_anchor_does_not(config: TeleopConfig) -> None:
    """Both sides of the anchor boundary (docs/paper.md): common anchor settles, own cannot."""
    common = simulate(config.with_overrides(**{'scenario.duration': 10.0}))
    own = simulate(config.with_overrides(**{'scenario.duration': 10.0, 'scenario.anchor': 'own'}))
    assert _max_abs_e1_after(common, 4.0) < 0.05
    assert common.metrics.settling_time is not None
    assert common.metrics.settling_time < 4.0
    assert _max_abs_e1_after(own, 4.0) > 0.05
    assert own.metrics.settling_time is None
    # The initial error is the stated 0.15 pi, not the paper's 0.74 rad.
    e0 = common.master.q[0, 0] - common.slave.q[0, 0]
    assert e0 == pytest.approx(0.15 * np.pi)


def test_estimates_stay_bounded_and_torque_within_limit(config: TeleopConfig) -> None:
    r = simulate(config)
    for log in (r.master, r.slave):
        assert np.all(np.isfinite(log.data))
        assert np.all(log['theta_hat'] >= 0)
        assert np.all(log['d_hat'] >= 0)
        assert np.abs(log.tau).max() <= config.controller.torque_limit
        assert log['d_hat'][-1] < log['d_hat'].max()  # leakage pulls the estimate back


@pytest.mark.slow
def test_results_stable_under_step_refinement(config: TeleopConfig) -> None:
    """Halving the default step changes mean |e1| by less than 1 percent."""
    coarse = simulate(config)
    fine = simulate(config.with_overrides(**{'timing.dt': config.dt / 2}))
    rel = abs(fine.metrics.mean_abs_e1 - coarse.metrics.mean_abs_e1) / fine.metrics.mean_abs_e1
    assert rel < 0.01


def test_zero_delay_is_symmetric_and_faster(config: TeleopConfig) -> None:
    base = simulate(config.with_overrides(**{'scenario.duration': 6.0}))
    no_delay = simulate(config.with_overrides(**{
        'scenario.duration': 6.0, 'channel.forward_delay': 0.0, 'channel.backward_delay': 0.0,
        'timing.reconstruction': 'zoh'}))  # interpolation needs a delay of one period
    assert no_delay.metrics.mean_abs_e1 < base.metrics.mean_abs_e1


def test_a_run_longer_than_the_log_bound_is_refused_up_front(config: TeleopConfig) -> None:
    """Both sides of the bound: the longest run that fits is accepted, one sample more is not."""
    from teleop_core.errors import ConfigError
    from teleop_core.sim import MAX_LOG_SAMPLES, check_size

    longest = MAX_LOG_SAMPLES / config.publish_rate
    check_size(config.with_overrides(**{'scenario.duration': longest}))
    too_long = config.with_overrides(**{'scenario.duration': longest + 1.0 / config.publish_rate})
    with pytest.raises(ConfigError, match=r"'scenario.duration' = .* more than the offline "
                                          f'bound of {MAX_LOG_SAMPLES}'):
        check_size(too_long)
    with pytest.raises(ConfigError, match='offline bound'):
        simulate(config.with_overrides(**{'scenario.duration': 1e6}))


def _saturated_after(result: SimResult, t0: float) -> float:
    """Share of published samples after ``t0`` with a saturated joint, worst side."""
    return max(float(np.mean(log['saturated'][log.t > t0]))
               for log in (result.master, result.slave))


@pytest.mark.slow
@pytest.mark.parametrize('gains', ['low', 'baseline', 'high'])
def test_the_1khz_link_matches_the_continuous_reference(gains: str) -> None:
    """The default 1 kHz link with interpolation matches the continuous reference.

    The reference is the same loop with the link sampled at 8 kHz and half the step: within 2 %
    in mean |e1| and settling time, no saturation after the first second; with the hold instead,
    high saturates and is off.
    """
    config = load_config(DEFAULT_CONFIG, gains=gains)
    ref = simulate(config.with_overrides(**{'timing.dt': 1.25e-4, 'timing.publish_rate': 8000.0,
                                            'timing.reconstruction': 'zoh'}))
    run = simulate(config)
    for key in ('mean_abs_e1', 'settling_time'):
        got, want = getattr(run.metrics, key), getattr(ref.metrics, key)
        assert abs(got / want - 1.0) < 0.02, (key, got, want)
    assert _saturated_after(run, 1.0) == 0.0
    if gains == 'high':
        held = simulate(config.with_overrides(**{'timing.reconstruction': 'zoh'}))
        assert _saturated_after(held, 1.0) > 0.0
        assert held.metrics.settling_time / ref.metrics.settling_time - 1.0 > 0.05


_IMP = 'channel.impairment.'


@pytest.mark.parametrize(('seed', 'distribution'), [(1, 'uniform'), (5, 'normal')])
def test_the_loop_stays_synchronized_under_loss_and_jitter(config: TeleopConfig, seed: int,
                                                           distribution: str) -> None:
    """5 % loss, 10 ms jitter: settled before 4 s, then |e1| < 0.05 rad (docs/impairments.md).

    The other side of the bound: with a delay drifting 0.3 s above the certified 0.1 s, |e1|
    leaves the band after 4 s (whether it settles late depends on the reconstruction).
    """
    base = {'scenario.duration': 10.0}
    lossy = simulate(config.with_overrides(**base, **{
        _IMP + 'seed': seed, _IMP + 'loss.good': 0.05, _IMP + 'jitter.bound': 0.01,
        _IMP + 'jitter.distribution': distribution}))
    assert lossy.metrics.settling_time is not None
    assert lossy.metrics.settling_time < 4.0
    assert _max_abs_e1_after(lossy, 4.0) < 0.05
    drift = simulate(config.with_overrides(**base, **{
        _IMP + 'profile.times': [2.0, 4.0], _IMP + 'profile.offsets': [0.0, 0.3]}))
    assert _max_abs_e1_after(drift, 4.0) > 0.05


def test_the_seed_fixes_the_impaired_run(config: TeleopConfig) -> None:
    """The same seed gives the same run; another seed, or none, another one."""
    def run(**values: object) -> np.ndarray:
        return simulate(config.with_overrides(**{'scenario.duration': 2.0}, **values)).master.q

    lossy = {_IMP + 'loss.good': 0.05, _IMP + 'jitter.bound': 0.01}
    first = run(**lossy, **{_IMP + 'seed': 3})
    assert np.array_equal(first, run(**lossy, **{_IMP + 'seed': 3}))
    assert not np.array_equal(first, run(**lossy, **{_IMP + 'seed': 4}))
    assert not np.array_equal(first, run())
