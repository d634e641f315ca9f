"""The certificate of ``--arm driver`` runs: the sampled loop at the driver's rate and latency.

:func:`certify_driver` is the driver-mode counterpart of :func:`teleop_lmi.certify` (same
:class:`~teleop_lmi.certificate.Certificate`, same rule: the sound LMI of
:mod:`teleop_lmi.sampled_lmi` proves at least ``min_decay_rate``, verified in numpy); the exact
rate is the sampled loop's (:mod:`teleop_lmi.sampled_loop`). :func:`driver_limits` answers the
design questions: which presets pass, the largest certified k, the slowest driver rate and the
largest latency (bisections on the certificate, docs/stability.md section 10.5).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

from teleop_core.config import TeleopConfig
from teleop_core.schema import GAIN_PRESETS
from teleop_lmi.certificate import ALPHA_STEPS, Certificate, best_rate
from teleop_lmi.errors import EquilibriumError, SpectrumError
from teleop_lmi.linear_loop import linear_loop
from teleop_lmi.sampled_lmi import SampledDecayLmi
from teleop_lmi.sampled_loop import (
    DiscreteLoop,
    DriverTiming,
    decays_at,
    discrete_loop,
    sampled_decay_rate,
)

__all__ = ['DriverLimits', 'certify_driver', 'driver_limits', 'driver_passes']

RATE_RANGE = (10.0, 20000.0)
"""Driver rates the slowest-rate search looks at, Hz."""
LATENCY_CAP = 0.02
"""Largest latency the largest-latency search looks at, s."""
SEARCH_STEPS = 8
"""Bisection steps of each search (rate: on log rate; latency and k: linear)."""


def _timing(config: TeleopConfig, rate_hz: float | None, latency_s: float | None
            ) -> DriverTiming:
    return DriverTiming(config.publish_rate if rate_hz is None else float(rate_hz),
                        config.driver_latency if latency_s is None else float(latency_s))


def _model(config: TeleopConfig, timing: DriverTiming) -> DiscreteLoop:
    return discrete_loop(linear_loop(config), config.forward_delay, config.backward_delay,
                         timing)


def certify_driver(config: TeleopConfig, rate_hz: float | None = None,
                   latency_s: float | None = None) -> Certificate:
    """Certify the configured delays for a driver at ``rate_hz`` with ``latency_s``.

    Defaults: ``timing.publish_rate`` (the driver's rate: its joint states are the samples
    the channel delays) and ``driver.latency``. Never raises on infeasibility.

    :raises LmiInputError: a rate <= 0, a negative latency, or either not finite.
    :raises EquilibriumError: the static equations of the loop have no solution.
    """
    timing = _timing(config, rate_hz, latency_s)
    model = _model(config, timing)
    alpha_min = config.min_decay_rate
    exact: float | None
    try:
        exact = sampled_decay_rate(model, tol=1e-3)
    except SpectrumError:
        exact = None
    lmi = SampledDecayLmi()
    if exact is not None and exact < alpha_min:
        first, best = lmi.solve(model, alpha_min), None  # no LMI can prove more than exact
    else:
        upper = exact if exact is not None else max(2 * alpha_min, 1.0)
        first, best = best_rate(lambda a: lmi.solve(model, a), alpha_min=alpha_min,
                                alpha_upper=upper, steps=ALPHA_STEPS)
    certified = first.feasible and best is not None and best.alpha >= alpha_min
    shown = best if best is not None else first
    alpha_lmi = None if best is None else best.alpha
    return Certificate(
        certified=certified, condition='sound', forward_delay=config.forward_delay,
        backward_delay=config.backward_delay, min_decay_rate=alpha_min, alpha_lmi=alpha_lmi,
        alpha_exact=exact, solver_status=first.status, verified_max_eig=shown.verified_max_eig,
        message=_message(config, timing, certified, alpha_lmi, exact), gains=config.gains,
        driver_rate=timing.rate, driver_latency=timing.latency)


def _message(config: TeleopConfig, timing: DriverTiming, certified: bool,
             alpha_lmi: float | None, exact: float | None) -> str:
    """One line: the verdict with the driver's rate and latency, proved versus required."""
    where = (f'driver {timing.rate:g} Hz, latency {timing.latency * 1e3:g} ms, '
             f'T_m = {config.forward_delay:g} s, T_s = {config.backward_delay:g} s')
    need = config.min_decay_rate
    exact_txt = 'n/a' if exact is None else f'{exact:.4g}'
    if certified:
        return (f'CERTIFIED: decay rate >= {alpha_lmi:.4g} 1/s proved for the sampled loop at '
                f'{where} (required {need:g} 1/s; exact {exact_txt})')
    if exact is not None and exact < need:
        state = 'unstable' if exact < 0 else 'too slow'
        return (f'NOT CERTIFIED: at {where} the sampled loop is {state}: exact decay rate '
                f'{exact_txt} 1/s < required {need:g} 1/s; no LMI can prove it')
    proved = 'none' if alpha_lmi is None else f'{alpha_lmi:.4g} 1/s'
    return (f'NOT CERTIFIED: at {where} the LMI proves {proved} < required {need:g} 1/s '
            f'(exact {exact_txt})')


def driver_passes(config: TeleopConfig, rate_hz: float | None = None,
                  latency_s: float | None = None) -> bool:
    """The certification decision alone (the exact count first, then one LMI solve).

    Same verdict as ``certify_driver(...).certified``, without the rate bisection.
    """
    model = _model(config, _timing(config, rate_hz, latency_s))
    if not decays_at(model, config.min_decay_rate):
        return False
    return SampledDecayLmi().solve(model, config.min_decay_rate).feasible


@dataclass(frozen=True)
class DriverLimits:
    """What the driver certificate allows around one configuration (None: nothing found)."""

    gains: str
    rate: float
    latency: float
    presets: dict[str, bool]
    """Each preset certified at (rate, latency)."""
    max_k: dict[str, float | None]
    """Per preset, the largest certified k with its own a (k is all the linear loop sees)."""
    min_rate: float | None
    """Slowest certified driver rate for the configured gains at ``latency``, Hz."""
    max_latency: float | None
    """Largest certified latency for the configured gains at ``rate``, s."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready view."""
        return asdict(self)


def driver_limits(config: TeleopConfig, rate_hz: float | None = None,
                  latency_s: float | None = None, *, steps: int = SEARCH_STEPS
                  ) -> DriverLimits:
    """Presets, largest k, slowest rate and largest latency the certificate passes.

    Each search bisects :func:`driver_passes` and assumes the verdict changes once along it
    (smaller k, faster driver, shorter latency pass; docs/stability.md 10.5 shows the grid).
    :raises LmiInputError: bad rate or latency.
    """
    timing = _timing(config, rate_hz, latency_s)
    rate, lat = timing.rate, timing.latency
    presets = {g: _passes(config.with_overrides(gains=g), rate, lat) for g in GAIN_PRESETS}
    max_k = {g: _max_k(config.with_overrides(gains=g), rate, lat, steps) for g in GAIN_PRESETS}

    def at_rate(x: float) -> bool:
        return _passes(config, math.exp(x), lat)

    lo, hi = (math.log(v) for v in RATE_RANGE)
    slow = _boundary(at_rate, hi, lo, steps)
    fast_lat = _boundary(lambda x: _passes(config, rate, x), 0.0, LATENCY_CAP, steps)
    return DriverLimits(config.gains, rate, lat, presets, max_k,
                        None if slow is None else math.exp(slow), fast_lat)


def _passes(config: TeleopConfig, rate: float, latency: float) -> bool:
    try:
        return driver_passes(config, rate, latency)
    except EquilibriumError:
        return False  # no equilibrium to linearize about: nothing is certified


def _max_k(config: TeleopConfig, rate: float, latency: float, steps: int) -> float | None:
    """Largest certified k of the configured preset (its a kept), up to 8 times its k."""
    key = f'gain_presets.{config.gains}.k'
    k0 = config.controller.k

    def ok(k: float) -> bool:
        return _passes(config.with_overrides(**{key: k}), rate, latency)

    return _boundary(ok, 0.01 * k0, 8.0 * k0, steps)


def _boundary(ok: Callable[[float], bool], good: float, bad: float, steps: int
              ) -> float | None:
    """The last point with ``ok`` between ``good`` and ``bad`` (either order) after ``steps``
    halvings; None when ``good`` fails, ``bad`` itself when it passes."""
    if not ok(good):
        return None
    if ok(bad):
        return bad
    for _ in range(steps):
        mid = 0.5 * (good + bad)
        good, bad = (mid, bad) if ok(mid) else (good, mid)
    return good
