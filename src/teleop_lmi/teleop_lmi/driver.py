"""The certificate of ``--arm driver`` runs: the sampled loop at the driver's rate and latency.

:func:`certify_driver` is the driver-mode counterpart of :func:`teleop_lmi.certify` (same
:class:`~teleop_lmi.certificate.Certificate`, same rule: the sound LMI of
:mod:`teleop_lmi.sampled_lmi` proves at least ``min_decay_rate``, verified in numpy); the exact
rate is the sampled loop's (:mod:`teleop_lmi.sampled_loop`). :func:`driver_limits` answers the
design questions: which presets pass, the largest certified k, the slowest driver rate and the
largest latency (scans and a bisection on the certificate, docs/stability.md section 10.5).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

from teleop_core.config import TeleopConfig
from teleop_core.schema import GAIN_PRESETS
from teleop_lmi.certificate import ALPHA_STEPS, Certificate, best_rate, exact_text, shortfall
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

MIN_RATE = 250.0
"""Slowest driver rate the rate scan looks at, Hz."""
LATENCY_STEP = 5e-5
"""Grid of the latency scan, s."""
LATENCY_CAP = 0.005
"""Largest latency the latency scan looks at, s."""
K_STEPS = 10
"""Bisection steps of the largest-k search, on [0, 8 max preset k]."""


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
    exact_txt = exact_text(exact)
    if certified:
        return (f'CERTIFIED: decay rate >= {alpha_lmi:.4g} 1/s proved for the sampled loop at '
                f'{where} (required {need:g} 1/s; exact {exact_txt})')
    if exact is not None and exact < need:
        state = 'unstable' if exact < 0 else 'too slow'
        return (f'NOT CERTIFIED: at {where} the sampled loop is {state}: exact decay rate '
                f'{exact_txt} 1/s < required {need:g} 1/s; no LMI can prove it')
    return f'NOT CERTIFIED: at {where} the LMI {shortfall(alpha_lmi, need)} (exact {exact_txt})'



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
    max_k: float | None
    """Largest certified k at (rate, latency) (k is all of the gains the linear loop sees:
    the same for every preset's a), to 1/2^K_STEPS of the search range."""
    rates: dict[float, bool]
    """The rates timing.publish_rate can take (1 / (j dt)) from 1 / dt down to MIN_RATE, each
    certified or not, for the configured gains at ``latency``."""
    max_latency: float | None
    """Largest latency such that every latency up to it on the LATENCY_STEP grid is
    certified, for the configured gains at ``rate``, s."""

    @property
    def min_rate(self) -> float | None:
        """Slowest certified admissible rate, Hz (faster ones need not all pass)."""
        ok = [r for r, passed in self.rates.items() if passed]
        return min(ok) if ok else None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready view."""
        out = asdict(self)
        out['rates'] = [[r, ok] for r, ok in self.rates.items()]
        out['min_rate'] = self.min_rate
        return out


def driver_limits(config: TeleopConfig, rate_hz: float | None = None,
                  latency_s: float | None = None) -> DriverLimits:
    """Presets, largest k, admissible rates and largest latency the certificate passes.

    The rates and latencies are scanned on grids (latency: from 0 until the first refusal),
    not bisected: the LMI's conservatism depends on the latency's fraction of a period, so its
    verdict need not change only once along the rate. k is bisected.
    :raises LmiInputError: bad rate or latency.
    """
    timing = _timing(config, rate_hz, latency_s)
    rate, lat = timing.rate, timing.latency
    presets = {g: _passes(config.with_overrides(gains=g), rate, lat) for g in GAIN_PRESETS}
    top = 8.0 * max(config.with_overrides(gains=g).controller.k for g in GAIN_PRESETS)
    key = f'gain_presets.{config.gains}.k'
    max_k = _boundary(lambda k: _passes(config.with_overrides(**{key: k}), rate, lat),
                      top / 2 ** K_STEPS, top, K_STEPS)
    rates: dict[float, bool] = {}
    for j in range(1, math.floor(1.0 / (MIN_RATE * config.dt)) + 1):
        rates[1.0 / (j * config.dt)] = _passes(config, 1.0 / (j * config.dt), lat)
    max_lat = None
    for i in range(round(LATENCY_CAP / LATENCY_STEP) + 1):
        if not _passes(config, rate, i * LATENCY_STEP):
            break
        max_lat = i * LATENCY_STEP
    return DriverLimits(config.gains, rate, lat, presets, max_k, rates, max_lat)


def _passes(config: TeleopConfig, rate: float, latency: float) -> bool:
    try:
        return driver_passes(config, rate, latency)
    except EquilibriumError:
        return False  # no equilibrium to linearize about: nothing is certified


def _boundary(ok: Callable[[float], bool], good: float, bad: float, steps: int
              ) -> float | None:
    """The last point with ``ok`` between ``good`` and ``bad`` after ``steps`` halvings.

    None when ``good`` fails, ``bad`` itself when it passes.
    """
    if not ok(good):
        return None
    if ok(bad):
        return bad
    for _ in range(steps):
        mid = 0.5 * (good + bad)
        good, bad = (mid, bad) if ok(mid) else (good, mid)
    return good
