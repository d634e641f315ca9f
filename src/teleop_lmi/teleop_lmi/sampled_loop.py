r"""The nominal loop as the driver runs it: sampled, held, and acting after a latency.

docs/stability.md, section 10. In ``--arm driver`` mode each side's controller runs once per
measurement of the arm (period :math:`h`, the driver's rate) and its effort acts from
:math:`L` after the measurement until :math:`L` after the next one (sample-and-hold with an
actuation latency). The remote samples arrive at the same rate on the same clock (they are the
other side's driver measurements), and the receiver interpolates them linearly at
:math:`t_n - T`. Per side, with the open-loop arm :math:`\dot x = F x + G u` and the PD output
:math:`y = K_c x`, :math:`K_c = [k\Lambda, k]`:

.. math::
    u(t) = -y(t_n) + \bar y_j(t_n - T_j), \qquad t \in [t_n + L, t_{n+1} + L).

Between samples the loop is linear time-invariant, so over one period it is the discrete delay
system :class:`DiscreteLoop` (:func:`discrete_loop`), and :func:`sampled_decay_rate` finds its
exact decay rate :math:`-\ln\rho / h` by counting the roots of its characteristic function
inside circles (argument principle), without writing out the long delay line.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import linalg

from teleop_lmi.errors import LmiInputError, SpectrumError
from teleop_lmi.linear_loop import LinearLoop, SideLinearization

__all__ = [
    'DiscreteLoop',
    'DriverTiming',
    'characteristic',
    'decays_at',
    'discrete_loop',
    'open_loop',
    'pd_gain',
    'sampled_decay_rate',
    'split_period',
]

RATE_TOL = 1e-4
"""Resolution of the exact decay rate, 1/s (absolute, or relative above 1 1/s)."""
_PHASE_STEP = math.pi / 4
"""Largest phase change of det Delta between two points of the circle before refining."""
_REFINE_LEVELS = 6
_GROWTH_CAP = 1e5
"""Largest growth rate looked for, 1/s: faster means unstable by far (reported as -inf)."""


@dataclass(frozen=True)
class DriverTiming:
    """The driver loop's sampling period and actuation latency."""

    rate: float
    """Driver rate: measurements per second, and commands, Hz."""
    latency: float
    """From a measurement to the moment the command computed from it acts, s."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate) and self.rate > 0.0):
            msg = f'driver rate must be finite and > 0 Hz, got {self.rate!r}'
            raise LmiInputError(msg)
        if not (math.isfinite(self.latency) and self.latency >= 0.0):
            msg = f'driver latency must be finite and >= 0 s, got {self.latency!r}'
            raise LmiInputError(msg)

    @property
    def period(self) -> float:
        """Sampling period h = 1 / rate, s."""
        return 1.0 / self.rate


def split_period(x: float, h: float) -> tuple[int, float]:
    """(m, f) with x = (m + f) h, m integer, 0 <= f < 1 (f = 0 within 1e-9)."""
    m = math.floor(x / h + 1e-9)
    f = x / h - m
    return int(m), (0.0 if f < 1e-9 else float(f))


def open_loop(side: SideLinearization) -> tuple[np.ndarray, np.ndarray]:
    """(F, G) of one arm without its controller: M qdd + D qd + K q = u."""
    minv = np.linalg.inv(side.mass)
    f = np.zeros((4, 4))
    f[:2, 2:] = np.eye(2)
    f[2:, :2] = -minv @ side.stiffness
    f[2:, 2:] = -minv @ side.damping
    g = np.zeros((4, 2))
    g[2:, :] = minv
    return f, g


def pd_gain(loop: LinearLoop) -> np.ndarray:
    """K_c = [k Lambda I, k I]: the PD output y = K_c x the controller samples (2x4)."""
    return np.hstack([loop.k * loop.sliding_lambda * np.eye(2), loop.k * np.eye(2)])


def _zoh(f: np.ndarray, g: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{F t}, int_0^t e^{F s} ds G) by one matrix exponential (Van Loan)."""
    n, m = g.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = f * t
    big[:n, n:] = g * t
    e = linalg.expm(big)
    return e[:n, :n], e[:n, n:]


@dataclass(frozen=True)
class _SideStep:
    """One side over one period: x+ = Phi x + g0 u_{n-l} + g1 u_{n-l-1}; remote at (m, f)."""

    phi: np.ndarray
    g0: np.ndarray
    g1: np.ndarray
    remote: tuple[int, float]


def _side_steps(loop: LinearLoop, tm: float, ts: float, timing: DriverTiming
                ) -> tuple[tuple[_SideStep, _SideStep], tuple[int, float]]:
    """Per side (master, slave) the exact one-period map, and the latency as (l, lambda)."""
    for name, val in (('forward delay', tm), ('backward delay', ts)):
        if not (math.isfinite(val) and val >= 0.0):
            msg = f'{name} must be finite and >= 0, got {val!r}'
            raise LmiInputError(msg)
    h = timing.period
    lat = split_period(timing.latency, h)
    steps = []
    # The master receives the slave after T_s, the slave the master after T_m.
    for side, delay in ((loop.master, ts), (loop.slave, tm)):
        f, g = open_loop(side)
        phi, _ = _zoh(f, g, h)
        # u_{n-l-1} acts over the first lambda h of the period, u_{n-l} over the rest.
        p_late, g_late = _zoh(f, g, (1.0 - lat[1]) * h)
        _, g_early = _zoh(f, g, lat[1] * h)
        steps.append(_SideStep(phi, g_late, p_late @ g_early, split_period(delay, h)))
    return (steps[0], steps[1]), lat


@dataclass(frozen=True)
class DiscreteLoop:
    """The sampled loop over one period: X_{n+1} = A X_n + E y_{n-N}, y = C X (eq. S).

    The slave's samples are counted from n - m_s (the round-trip frame of section 3.2), so that
    only the master's output reaches the slave late, N = m_m + m_s periods; the rest of the
    state (both arms, the commands in flight, the previous remote output for the
    interpolation) is in X.
    """

    a: np.ndarray
    e: np.ndarray
    c: np.ndarray
    steps: int
    """N: the round trip in whole periods."""
    period: float


def discrete_loop(loop: LinearLoop, tm: float, ts: float, timing: DriverTiming) -> DiscreteLoop:
    """Build :class:`DiscreteLoop` from the arms, the gains, the delays and the driver timing.

    X = [x_m, x_s, u_m(n-1..n-l-1), u_s(n-1..n-l-1), y_s(n-1), y_m(n-1)] with L = (l + lambda) h,
    and the late output is the slave's interpolated remote term y = (1 - f) K_c x_m + f y_m(n-1).
    :raises LmiInputError: a negative or non-finite delay.
    """
    (st_m, st_s), (lag, _) = _side_steps(loop, tm, ts, timing)
    kc = pd_gain(loop)
    nu = 2 * (lag + 1)
    dim = 8 + 2 * nu + 4
    ub = (slice(8, 8 + nu), slice(8 + nu, 8 + 2 * nu))
    prev_s, prev_m = slice(dim - 4, dim - 2), slice(dim - 2, dim)
    # Rows over [X_n, y_{n-N}]: the master's remote is in the frame now, the slave's N late.
    width = dim + 2
    u = np.zeros((2, 2, width))
    f_s, f_m = st_m.remote[1], st_s.remote[1]
    u[0][:, :4] = -kc
    u[0][:, 4:8] = (1.0 - f_s) * kc
    u[0][:, prev_s] = f_s * np.eye(2)
    u[1][:, 4:8] = -kc
    u[1][:, dim:] = np.eye(2)
    rows = np.zeros((dim, width))
    for i, st in enumerate((st_m, st_s)):
        past = [u[i]] + [_pick(ub[i].start + 2 * d, width) for d in range(lag + 1)]
        rows[4 * i:4 * i + 4, 4 * i:4 * i + 4] = st.phi
        rows[4 * i:4 * i + 4] += st.g0 @ past[lag] + st.g1 @ past[lag + 1]
        rows[ub[i]] = np.vstack(past[:lag + 1])
    rows[prev_s, 4:8] = kc
    rows[prev_m, :4] = kc
    c = np.zeros((2, dim))
    c[:, :4] = (1.0 - f_m) * kc
    c[:, prev_m] = f_m * np.eye(2)
    n_steps = st_m.remote[0] + st_s.remote[0]
    a, e = rows[:, :dim], rows[:, dim:]
    if n_steps == 0:  # nothing is late: the "delayed" output is the current one
        a, e = a + e @ c, np.zeros_like(e)
    keep = _used(a, c)
    return DiscreteLoop(a=a[np.ix_(keep, keep)], e=e[keep], c=c[:, keep],
                        steps=max(n_steps, 1), period=timing.period)


def _used(a: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Indices of the states that reach the dynamics or the output.

    A state no other state and no output reads (the previous remote sample without
    interpolation, the oldest command with a latency of whole periods) only adds a root at
    z = 0: dropping it changes no decay rate and keeps the LMI small.
    """
    keep = np.arange(a.shape[0])
    while True:
        read = np.any(a[np.ix_(keep, keep)] != 0.0, axis=0) | np.any(c[:, keep] != 0.0, axis=0)
        if read.all():
            return keep
        keep = keep[read]


def _pick(col: int, width: int) -> np.ndarray:
    """The 2 x width selection of the pair of columns starting at ``col``."""
    out = np.zeros((2, width))
    out[:, col:col + 2] = np.eye(2)
    return out


def characteristic(model: DiscreteLoop) -> Callable[[np.ndarray], np.ndarray]:
    """det(z I - A - z^-N E C), vectorized over z.

    z^{N r} times it is the characteristic polynomial of the loop with its delay line written
    out (degree dim A + N r).
    """
    a, ec, n = model.a, model.e @ model.c, model.steps
    eye = np.eye(a.shape[0])

    def det(z: np.ndarray) -> np.ndarray:
        zz = np.asarray(z, dtype=complex).reshape(-1)[:, None, None]
        return np.asarray(np.linalg.det(zz * eye - a[None] - zz ** (-n) * ec[None]))

    return det


def _winding(det: Callable[[np.ndarray], np.ndarray], radius: float, points: int) -> int | None:
    """Turns of det Delta along |z| = radius; None when a root sits (numerically) on it."""
    theta = np.linspace(0.0, 2.0 * math.pi, points + 1)
    for _ in range(_REFINE_LEVELS):
        g = det(radius * np.exp(1j * theta))
        if not np.all(np.isfinite(g)) or np.any(g == 0):
            return None
        step = np.angle(g[1:] / g[:-1])
        bad = np.abs(step) > _PHASE_STEP
        if not bad.any():
            return round(float(step.sum()) / (2.0 * math.pi))
        lo, hi = theta[:-1][bad], theta[1:][bad]
        fine = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, 9)[None, :-1]
        theta = np.unique(np.concatenate([theta, fine.ravel()]))
    return None


def decays_at(model: DiscreteLoop, alpha: float,
              det: Callable[[np.ndarray], np.ndarray] | None = None) -> bool:
    """Whether the sampled loop decays at least at ``alpha`` (1/s), exactly (root count).

    Every root of the loop's characteristic polynomial is inside |z| = e^{-alpha h} exactly
    when :func:`characteristic` turns dim A times along that circle (argument principle); a
    count that stays ambiguous (a root on the circle) counts as not decaying.
    """
    det = characteristic(model) if det is None else det
    points = 16 * (model.steps + 2 * model.a.shape[0]) + 512
    radius = math.exp(-alpha * model.period)
    return bool(_winding(det, radius, points) == model.a.shape[0])


def sampled_decay_rate(model: DiscreteLoop, *, tol: float = RATE_TOL) -> float:
    """The exact decay rate -ln(rho) / h of the sampled loop, 1/s (negative: unstable).

    rho is the spectral radius of the loop with its delay line written out; the rate is
    bisected to ``tol`` with :func:`decays_at` (so it is never above the true rate), -inf
    beyond a growth of 1e5 1/s.
    :raises SpectrumError: no bound on the rate below 1e9 1/s.
    """
    det = characteristic(model)

    def decays(alpha: float) -> bool:
        return decays_at(model, alpha, det)

    lo, hi = _bracket(decays)
    if lo == -math.inf:
        return lo
    while hi - lo > tol * max(1.0, abs(lo)):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if decays(mid) else (lo, mid)
    return lo


def _bracket(decays: Callable[[float], bool]) -> tuple[float, float]:
    """(lo, hi) with decays(lo) and not decays(hi), by factors of 4 from 0."""
    if decays(0.0):
        lo, hi = 0.0, 1.0
        while decays(hi):
            lo, hi = hi, 4.0 * hi
            if hi > 1e9:
                msg = 'sampled loop: no decay rate bound found below 1e9 1/s'
                raise SpectrumError(msg)
        return lo, hi
    hi, lo = 0.0, -1.0
    while not decays(lo):
        hi, lo = lo, 4.0 * lo
        if lo < -_GROWTH_CAP:
            return -math.inf, hi
    return lo, hi
