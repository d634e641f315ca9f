"""The delay certificate: the certification rule, the delay sweep and the largest certified delay.

Certification rule (docs/stability.md, section 6): the configured delays (T_m, T_s) are certified
when the sound LMI (:mod:`teleop_lmi.decay_lmi`) proves a decay rate of at least
``min_decay_rate`` for the nominal linear loop (:mod:`teleop_lmi.linear_loop`) and the certificate
passes the numpy re-verification. The exact decay rate (:mod:`teleop_lmi.spectrum`) is reported
next to it and bounds it from above. The paper's condition (:mod:`teleop_lmi.paper_lmi`) certifies
nothing.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy import optimize

from teleop_core.config import TeleopConfig
from teleop_lmi.decay_lmi import DecayLmi, LmiResult
from teleop_lmi.errors import LmiInputError, SpectrumError
from teleop_lmi.legendre import LEGENDRE_ORDER
from teleop_lmi.linear_loop import LinearLoop, linear_loop
from teleop_lmi.paper_lmi import PaperResult, paper_condition
from teleop_lmi.spectrum import loop_gain, rightmost_roots

__all__ = [
    'CONDITIONS',
    'LEGENDRE_ORDER',
    'Certificate',
    'MaxDelay',
    'SweepRow',
    'best_rate',
    'certify',
    'exact_decay_rate',
    'lmi_decay_rate',
    'max_delay',
    'sweep',
]

CONDITIONS = ('sound', 'paper')
ALPHA_STEPS = 4
"""Bisection steps on alpha between min_decay_rate (or 0) and the exact rate."""
DELAY_TOL = 1e-3
"""Resolution of the max-delay bisection, s (one-way delay)."""
DELAY_CAP = 5.0
"""Largest one-way delay the max-delay search looks at, s."""


def _check_delays(tm: float, ts: float) -> None:
    for name, val in (('forward delay', tm), ('backward delay', ts)):
        if not (math.isfinite(val) and val >= 0.0):
            msg = f'{name} must be finite and >= 0, got {val!r}'
            raise LmiInputError(msg)


def _bisect(ok: Callable[[float], bool], lo: float, hi: float, steps: int) -> float:
    """The last point with ``ok`` after ``steps`` halvings of [lo, hi] (``ok(lo)`` assumed)."""
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def _halvings(lo: float, hi: float, tol: float) -> int:
    """Number of halvings that bring [lo, hi] down to a width of at most ``tol``."""
    return max(0, math.ceil(math.log2((hi - lo) / tol))) if hi - lo > tol else 0


def exact_decay_rate(loop: LinearLoop, tm: float, ts: float) -> tuple[float, complex]:
    """(alpha_exact, rightmost root) of the two-delay loop (spectrum.rightmost_roots)."""
    _check_delays(tm, ts)
    spec = rightmost_roots(loop.a0, [(loop.a1, tm), (loop.a2, ts)])
    return spec.decay_rate, complex(spec.roots[0])


def lmi_decay_rate(loop: LinearLoop, round_trip: float, *, alpha_min: float,
                   alpha_exact: float, steps: int = ALPHA_STEPS, order: int = LEGENDRE_ORDER
                   ) -> tuple[LmiResult, LmiResult | None]:
    """Solve the sound LMI at alpha_min, then bisect for the best verified rate.

    Returns (result at alpha_min, best verified result) on the round-trip loop (see
    :func:`best_rate`).
    """
    a, b = loop.round_trip()
    lmi = DecayLmi(order=order)
    return best_rate(lambda alpha: lmi.solve(a, b, round_trip, alpha), alpha_min=alpha_min,
                     alpha_upper=alpha_exact, steps=steps)


def best_rate(solve: Callable[[float], LmiResult], *, alpha_min: float, alpha_upper: float,
              steps: int = ALPHA_STEPS) -> tuple[LmiResult, LmiResult | None]:
    """(result at alpha_min, best verified result) of a decay-rate LMI ``solve(alpha)``.

    The best result comes from a bisection on alpha in [alpha_min, alpha_upper] (or [0,
    alpha_min] when alpha_min is not proved); it is None when no alpha >= 0 is proved.
    """
    first = solve(alpha_min)
    if alpha_upper <= 0.0:
        return first, None
    if first.feasible:
        lo, hi, best = alpha_min, alpha_upper, first
    else:
        zero = solve(0.0) if alpha_min > 0 else first
        if not zero.feasible:
            return first, None
        lo, hi, best = 0.0, min(alpha_min, alpha_upper), zero
    proved = {lo: best}

    def ok(alpha: float) -> bool:
        res = solve(alpha)
        if res.feasible:
            proved[alpha] = res
        return res.feasible

    return first, proved[_bisect(ok, lo, hi, steps)]


@dataclass(frozen=True)
class Certificate:
    """The verdict on the configured delays (the launcher's contract)."""

    certified: bool
    condition: str
    forward_delay: float
    backward_delay: float
    min_decay_rate: float
    alpha_lmi: float | None
    """Decay rate proved by the sound LMI and re-verified in numpy, 1/s (None: none proved)."""
    alpha_exact: float | None
    """Minus the spectral abscissa of the nominal linear loop, 1/s."""
    solver_status: str
    verified_max_eig: float | None
    """For 'sound': the numpy bound of the certificate at alpha_lmi (negative = verified).
    For 'paper': lambda_max of Theta at the solver's best point (positive = not < 0)."""
    message: str
    gains: str = ''
    loop_gain_peak: float | None = None
    """sup_w rho(G_m(jw) G_s(jw)) of the round-trip loop gain (docs/stability.md, 4.2)."""
    delay_independent: bool | None = None
    """Local loops Hurwitz and loop_gain_peak < 1: stable (not: fast) for every constant delay."""
    rightmost_root: complex | None = None
    equilibrium: tuple[float, float, float, float] | None = None
    paper: PaperResult | None = field(default=None, repr=False)
    driver_rate: float | None = None
    """Driver mode (:func:`teleop_lmi.driver.certify_driver`): the driver's rate, Hz."""
    driver_latency: float | None = None
    """Driver mode: the actuation latency certified, s."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready view (complex numbers as [re, im])."""
        out = asdict(self)
        root = out.pop('rightmost_root')
        out['rightmost_root'] = None if root is None else [root.real, root.imag]
        return out


def certify(config: TeleopConfig, *, condition: str = 'sound',
            order: int = LEGENDRE_ORDER) -> Certificate:
    """Certify the configured delays under ``condition`` ('sound' or 'paper').

    ``order`` is the Legendre order N of the sound LMI (docs/stability.md, 5.3).

    Never raises on infeasibility: an unproved or unverified condition gives
    ``certified=False`` with the reason in ``message``.

    :raises LmiInputError: unknown condition.
    :raises EquilibriumError: the static equations of the loop have no solution.
    """
    if condition not in CONDITIONS:
        msg = f"condition must be one of {', '.join(CONDITIONS)}, got {condition!r}"
        raise LmiInputError(msg)
    loop = linear_loop(config)
    common = _loop_facts(config, loop)
    if condition == 'paper':
        return _paper_certificate(config, common)
    return _sound_certificate(config, loop, common, order)


def _loop_facts(config: TeleopConfig, loop: LinearLoop) -> dict[str, Any]:
    """The Certificate fields that do not depend on the condition: delays, exact rate, gain."""
    alpha_exact: float | None
    root: complex | None
    try:
        alpha_exact, root = exact_decay_rate(loop, config.forward_delay, config.backward_delay)
    except SpectrumError:
        alpha_exact, root = None, None
    eq = tuple(float(x) for x in np.concatenate([loop.master.q_star, loop.slave.q_star]))
    lg = loop_gain(loop.side_blocks('master'), loop.side_blocks('slave'))
    return {'forward_delay': config.forward_delay, 'backward_delay': config.backward_delay,
            'min_decay_rate': config.min_decay_rate, 'alpha_exact': alpha_exact,
            'gains': config.gains, 'rightmost_root': root, 'equilibrium': eq,
            'loop_gain_peak': lg.peak, 'delay_independent': lg.delay_independent}


def _paper_certificate(config: TeleopConfig, common: dict[str, Any]) -> Certificate:
    """The verdict of the paper's eq:lmi, with the witness that refutes it for any variables."""
    res = paper_condition(config)
    verdict = 'CERTIFIED' if res.feasible else 'NOT CERTIFIED'
    margin = 'n/a' if res.margin is None else f'{res.margin:.3g}'
    wit = 'n/a' if res.witness_value is None else f'{res.witness_value:.3g}'
    message = (f'{verdict}: paper condition eq:lmi is {res.status} (best -lambda_max(Theta) '
               f'= {margin}; witness x = [0; Lambda e; 0; e] gives x^T Theta_m x / |x|^2 = '
               f'{wit} > 0 for any decision variables); it proves no decay rate')
    return Certificate(certified=res.feasible, condition='paper', alpha_lmi=None,
                       solver_status=res.status, verified_max_eig=res.max_eig, message=message,
                       paper=res, **common)


def _sound_certificate(config: TeleopConfig, loop: LinearLoop, common: dict[str, Any],
                       order: int) -> Certificate:
    """The certification rule: the sound LMI proves at least min_decay_rate, verified."""
    tm, ts = config.forward_delay, config.backward_delay
    alpha_min, alpha_exact = config.min_decay_rate, common['alpha_exact']
    # Without the exact rate the bisection on alpha is capped at max(2 alpha_min, 1) 1/s.
    upper = alpha_exact if alpha_exact is not None else max(2 * alpha_min, 1.0)
    first, best = lmi_decay_rate(loop, tm + ts, alpha_min=alpha_min, alpha_exact=upper,
                                 order=order)
    certified = first.feasible and best is not None and best.alpha >= alpha_min
    alpha_lmi = None if best is None else best.alpha
    shown = best if best is not None else first
    return Certificate(certified=certified, condition='sound', alpha_lmi=alpha_lmi,
                       solver_status=first.status, verified_max_eig=shown.verified_max_eig,
                       message=_sound_message(config, certified, alpha_lmi, alpha_exact,
                                              first.status),
                       **common)


def _sound_message(config: TeleopConfig, certified: bool, alpha_lmi: float | None,
                   alpha_exact: float | None, status: str) -> str:
    """One line: the verdict, and why when not certified."""
    tm, ts, alpha_min = config.forward_delay, config.backward_delay, config.min_decay_rate
    exact_txt = exact_text(alpha_exact)
    if certified:
        return (f'CERTIFIED: decay rate >= {alpha_lmi:.4g} 1/s proved for T_m = {tm:g} s, '
                f'T_s = {ts:g} s (required {alpha_min:g}; exact {exact_txt})')
    if alpha_exact is not None and alpha_exact < alpha_min:
        return (f'NOT CERTIFIED: the exact decay rate {alpha_exact:.4g} 1/s at T_m = {tm:g} s, '
                f'T_s = {ts:g} s is below the required {alpha_min:g} 1/s; no LMI can prove it')
    return (f'NOT CERTIFIED: at T_m = {tm:g} s, T_s = {ts:g} s the LMI '
            f'{shortfall(alpha_lmi, alpha_min)} (exact {exact_txt}; solver {status})')


def shortfall(alpha_lmi: float | None, required: float) -> str:
    """What an LMI that fell short proved, against the required rate (one clause)."""
    if alpha_lmi is None:
        return f'proves no decay rate, required {required:g} 1/s'
    return f'proves {alpha_lmi:.4g} 1/s, below the required {required:g} 1/s'


def exact_text(alpha_exact: float | None) -> str:
    """The exact rate for a message, None when the spectrum did not converge (SpectrumError).

    The continuous loop's spectrum does not converge at delays of tens of seconds, beyond the
    collocation size of :func:`teleop_lmi.spectrum.rightmost_roots`.
    """
    return 'not computed: the spectrum did not converge' if alpha_exact is None \
        else f'{alpha_exact:.4g}'



@dataclass(frozen=True)
class SweepRow:
    """One delay of the sweep (T_m = T_s = delay)."""

    delay: float
    paper_feasible: bool
    paper_status: str
    paper_margin: float | None
    alpha_lmi: float | None
    alpha_exact: float


def sweep(config: TeleopConfig, delays: Sequence[float], *,
          order: int = LEGENDRE_ORDER) -> list[SweepRow]:
    """Paper verdict, LMI alpha and exact alpha for T_m = T_s = each delay.

    :raises LmiInputError: a negative or non-finite delay.
    """
    loop = linear_loop(config)
    rows = []
    for d in delays:
        _check_delays(d, d)
        ex, _ = exact_decay_rate(loop, d, d)
        _, best = lmi_decay_rate(loop, 2 * d, alpha_min=config.min_decay_rate, alpha_exact=ex,
                                 order=order)
        pap = paper_condition(config, forward_delay=d, backward_delay=d)
        rows.append(SweepRow(d, pap.feasible, pap.status, pap.margin,
                             None if best is None else best.alpha, ex))
    return rows


@dataclass(frozen=True)
class MaxDelay:
    """Largest symmetric delay T_m = T_s = T with decay rate >= min_decay_rate."""

    min_decay_rate: float
    lmi: float
    """From the sound LMI (0.0 if not even T = 0 is proved), s (one-way)."""
    exact: float
    """From the exact spectrum, s (one-way); DELAY_CAP if no crossing below it."""
    exact_capped: bool

    @property
    def ratio(self) -> float:
        """Lmi / exact: the LMI's conservatism (1 = exact)."""
        return self.lmi / self.exact if self.exact > 0 else float('nan')

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready view."""
        out = asdict(self)
        out['ratio'] = self.ratio
        out['lmi_round_trip'] = 2 * self.lmi
        out['exact_round_trip'] = 2 * self.exact
        return out


def max_delay(config: TeleopConfig, *, tol: float = DELAY_TOL,
              order: int = LEGENDRE_ORDER) -> MaxDelay:
    """Bisect the largest T (T_m = T_s = T) with decay >= min_decay_rate, LMI and exact.

    The exact boundary is bracketed by doubling from 0.05 s, then located by Brent's method to
    tol / 8; the LMI boundary is bisected to ``tol`` below it, starting from 0.75 of the exact
    one (the LMI never proves more than the exact rate). Assumes the
    decay rate falls with the delay, as it does on the sweep (docs/stability.md, section 7).
    """
    loop = linear_loop(config)
    exact = _exact_max_delay(loop, config.min_decay_rate, tol)
    if exact is None:
        return MaxDelay(config.min_decay_rate, 0.0, 0.0, exact_capped=False)
    boundary, capped = exact
    return MaxDelay(config.min_decay_rate, _lmi_max_delay(loop, config.min_decay_rate, boundary,
                                                          tol, order), boundary, capped)


def _exact_max_delay(loop: LinearLoop, alpha_min: float, tol: float
                     ) -> tuple[float, bool] | None:
    """(largest T with exact rate >= alpha_min, capped at DELAY_CAP); None if not even T = 0."""

    def gap(t: float) -> float:
        try:
            return exact_decay_rate(loop, t, t)[0] - alpha_min
        except SpectrumError:
            # Very long delays can need more collocation nodes than allowed: count the delay
            # as not meeting the rate (the reported boundary can only come out lower).
            return -alpha_min

    if gap(0.0) < 0.0:
        return None
    lo, hi = 0.0, 0.05
    while hi < DELAY_CAP and gap(hi) >= 0.0:
        lo, hi = hi, min(2 * hi, DELAY_CAP)
    if hi >= DELAY_CAP and gap(hi) >= 0.0:
        return hi, True
    exact = float(optimize.brentq(gap, lo, hi, xtol=tol / 8))
    if gap(exact) < 0.0:
        exact -= tol / 8  # stay on the side where the rate holds
    return exact, False


def _lmi_max_delay(loop: LinearLoop, alpha_min: float, exact: float, tol: float,
                   order: int) -> float:
    """Largest T (to ``tol``) at which the sound LMI proves alpha_min, 0 if not even T = 0."""
    a, b = loop.round_trip()
    solver = DecayLmi(order=order)

    def ok(t: float) -> bool:
        return solver.solve(a, b, 2 * t, alpha_min).feasible

    upper = exact + tol
    guess = 0.75 * exact
    if ok(guess):
        return upper if ok(upper) else _bisect(ok, guess, upper, _halvings(guess, upper, tol))
    if ok(0.0):
        return _bisect(ok, 0.0, guess, _halvings(0.0, guess, tol))
    return 0.0
