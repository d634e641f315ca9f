"""Plausibility of one incoming sample against the configuration (``safety.*``), pure.

A sample is refused when it cannot describe the real arm or operator behind its topic: a joint
state of the wrong shape, with a NaN or an infinity, outside the position window or faster than the
velocity limit; an operator force larger than the force limit; or a stamp that does not fit the
receiver's clock (ahead by more than ``future_tolerance``, older than the stream's age limit, or not
later than the stream's last accepted stamp). Refusing it is the receiver's business (drop it, log
the reason, count it); this module only decides. See docs/safety.md.

Checks run in the order shape, non_finite, future, stale, not_monotonic, position, velocity
(force); the first failing one is the reason. Only accepted samples advance a stream's last stamp,
so a refused sample (one stamped 10 s ahead, say) cannot block the samples after it. Every bound is
inclusive: a value on the bound is accepted.
"""

from __future__ import annotations

import math
from enum import StrEnum

import numpy as np

from teleop_core.config import SafetyParams, Side, TeleopConfig

__all__ = [
    'Reason',
    'SampleGate',
    'check_force',
    'check_stamp',
    'check_state',
    'local_state_gate',
    'operator_force_gate',
    'remote_max_age_ns',
    'remote_state_gate',
]


class Reason(StrEnum):
    """Why a sample was refused."""

    SHAPE = 'shape'
    NON_FINITE = 'non_finite'
    POSITION = 'position'
    VELOCITY = 'velocity'
    FORCE = 'force'
    FUTURE = 'future'
    STALE = 'stale'
    NOT_MONOTONIC = 'not_monotonic'
    GAIN = 'gain'
    """A negative gain in a driver's impedance command (:mod:`teleop_core.impedance`)."""


def _vector(value: object, sizes: tuple[int, ...]) -> np.ndarray | Reason:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return Reason.SHAPE
    if arr.ndim != 1 or arr.shape[0] not in sizes:
        return Reason.SHAPE
    if not np.all(np.isfinite(arr)):
        return Reason.NON_FINITE
    return arr


def _pair(value: object) -> tuple[float, float] | Reason:
    """Two finite floats, or why not (plain floats: this runs for every sample, at kHz rates)."""
    try:
        if len(value) != 2:  # type: ignore[arg-type]
            return Reason.SHAPE
        a, b = float(value[0]), float(value[1])  # type: ignore[index]
    except (TypeError, ValueError):
        return Reason.SHAPE
    if not (math.isfinite(a) and math.isfinite(b)):
        return Reason.NON_FINITE
    return a, b


def check_state(safety: SafetyParams, q: object, qd: object) -> Reason | None:
    """The reason to refuse a joint state (q, qd), or None.

    Two joints each, finite, q in [position_min, position_max] per joint, |qd| <= velocity_limit.
    """
    qp, qdp = _pair(q), _pair(qd)
    bad = {v for v in (qp, qdp) if isinstance(v, Reason)}
    if bad:
        return Reason.SHAPE if Reason.SHAPE in bad else Reason.NON_FINITE
    assert not isinstance(qp, Reason)
    assert not isinstance(qdp, Reason)
    lo, hi = safety.position_min, safety.position_max
    if not (lo[0] <= qp[0] <= hi[0] and lo[1] <= qp[1] <= hi[1]):
        return Reason.POSITION
    vmax = safety.velocity_limit
    if abs(qdp[0]) > vmax or abs(qdp[1]) > vmax:
        return Reason.VELOCITY
    return None


def check_force(safety: SafetyParams, force: object) -> Reason | None:
    """The reason to refuse an operator force, or None.

    Task space [fx, fy] or [fx, fy, fz] in N, finite, with |f| <= force_limit.
    """
    f = _vector(force, (2, 3))
    if isinstance(f, Reason):
        return f
    if float(np.linalg.norm(f)) > safety.force_limit:
        return Reason.FORCE
    return None


def check_stamp(stamp_ns: int, now_ns: int, *, future_ns: int, max_age_ns: int | None = None,
                last_ns: int | None = None) -> Reason | None:
    """Check a stamp against the receiver's clock ``now_ns`` (both ns, the same clock).

    Integers throughout: this runs for every sample, at kHz rates.

    :param future_ns: how far the stamp may be ahead of ``now_ns``.
    :param max_age_ns: how old the stamp may be; None: no age limit.
    :param last_ns: the stream's last accepted stamp; the new one must be strictly later.
    """
    if not math.isfinite(stamp_ns):
        return Reason.NON_FINITE
    ahead = stamp_ns - now_ns
    if ahead > future_ns:
        return Reason.FUTURE
    if max_age_ns is not None and -ahead > max_age_ns:
        return Reason.STALE
    if last_ns is not None and stamp_ns <= last_ns:
        return Reason.NOT_MONOTONIC
    return None


class SampleGate:
    """The plausibility check of one stream: the bounds, the age limit and its last stamp.

    Every side node keeps one per input (remote state, operator force, driver measurement);
    counting and logging a refusal is the receiver's business. A duplicate (the stamp of the
    last accepted sample again) is refused as ``not_monotonic``: pushed into the receiver's
    interpolation it would collapse the line between the last two samples for one period.

    :param safety: the bounds (``TeleopConfig.safety``).
    :param max_age_ns: age limit of a sample or None; see the factories below. It may be
        changed while the stream runs (a channel's delay change), see :attr:`max_age_ns`.
    """

    def __init__(self, safety: SafetyParams, *, max_age_ns: int | None = None):
        self.safety = safety
        self._future_ns = round(safety.future_tolerance * 1e9)
        self.max_age_ns = max_age_ns
        self.last_ns: int | None = None

    @property
    def max_age_ns(self) -> int | None:
        """The age limit (ns), None for none."""
        return self._max_age_ns

    @max_age_ns.setter
    def max_age_ns(self, value: int | None) -> None:
        if value is not None and not (isinstance(value, int) and value >= 0):
            raise ValueError(f'max_age_ns must be an integer >= 0 or None, got {value!r}')
        self._max_age_ns = value

    def _stamp(self, stamp_ns: int, now_ns: int) -> Reason | None:
        return check_stamp(stamp_ns, now_ns, future_ns=self._future_ns,
                           max_age_ns=self._max_age_ns, last_ns=self.last_ns)

    def _accept(self, stamp_ns: int, reason: Reason | None) -> Reason | None:
        if reason is None:
            self.last_ns = int(stamp_ns)
        return reason

    def check_state(self, stamp_ns: int, now_ns: int, q: object, qd: object) -> Reason | None:
        """Check one joint-state sample; None: accepted (the stream's stamp advances)."""
        reason = check_state(self.safety, q, qd)
        if reason in (None, Reason.POSITION, Reason.VELOCITY):
            # A malformed sample is named as such before its stamp is looked at.
            reason = self._stamp(stamp_ns, now_ns) or reason
        return self._accept(stamp_ns, reason)

    def check_force(self, stamp_ns: int, now_ns: int, force: object) -> Reason | None:
        """Check one operator-force sample; None: accepted."""
        reason = check_force(self.safety, force)
        if reason in (None, Reason.FORCE):
            reason = self._stamp(stamp_ns, now_ns) or reason
        return self._accept(stamp_ns, reason)


def remote_max_age_ns(config: TeleopConfig, line_delay_ns: int) -> int:
    """Age limit of a remote sample on a line of ``line_delay_ns``: plus ``safety.remote_timeout``.

    A side holds once its newest remote sample is that old, and drops an arriving one as stale;
    the channel drops an input that old, as it would arrive stale.
    """
    return line_delay_ns + round(config.safety.remote_timeout * 1e9)


def remote_state_gate(config: TeleopConfig, side: Side | str) -> SampleGate:
    """The gate of the remote samples that ``side`` receives.

    A sample is stale when older than the configured delay to ``side`` plus
    ``safety.remote_timeout``.
    """
    line_delay_ns = round(config.line_delay_to(side) * 1e9)
    return SampleGate(config.safety, max_age_ns=remote_max_age_ns(config, line_delay_ns))


def local_state_gate(config: TeleopConfig) -> SampleGate:
    """The gate of a driver's joint-state measurements: stale after ``safety.state_timeout``."""
    return SampleGate(config.safety, max_age_ns=round(config.safety.state_timeout * 1e9))


def operator_force_gate(config: TeleopConfig) -> SampleGate:
    """The gate of ``master/operator_force``: bounds and stamp order, no age limit."""
    return SampleGate(config.safety)
