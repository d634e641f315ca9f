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

Between samples the loop is exactly linear time-invariant, so it is a finite-dimensional
discrete system; :func:`lifted_matrix` builds it. Its characteristic polynomial is
:math:`z^{n_b} \det \Delta(z)` with the 8x8 :func:`characteristic` matrix, and
:func:`sampled_decay_rate` finds the exact decay rate :math:`-\ln\rho / h` by counting the
roots of :math:`\det\Delta` inside circles (argument principle), without forming the large
matrix.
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
    'DriverTiming',
    'characteristic',
    'lifted_matrix',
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


def characteristic(loop: LinearLoop, tm: float, ts: float, timing: DriverTiming
                   ) -> Callable[[np.ndarray], np.ndarray]:
    """det Delta(z) of the sampled loop, vectorized over z (see the module docstring).

    Delta(z) = z I - Phi + Gamma(z) U(z), Gamma_i(z) = g0 z^-l + g1 z^-(l+1), and U(z) the
    controller: -K_c x_i + ((1 - f) z^-m + f z^-(m+1)) K_c x_j.
    :raises LmiInputError: a negative or non-finite delay.
    """
    steps, (lag, _) = _side_steps(loop, tm, ts, timing)
    kc = pd_gain(loop)

    def det(z: np.ndarray) -> np.ndarray:
        z = np.asarray(z, dtype=complex).reshape(-1)
        zz = z[:, None, None]
        d = np.zeros((z.size, 8, 8), dtype=complex)
        for i, st in enumerate(steps):
            own, other = slice(4 * i, 4 * i + 4), slice(4 - 4 * i, 8 - 4 * i)
            m, f = st.remote
            gam = st.g0[None] * zz ** (-lag) + st.g1[None] * zz ** (-lag - 1)
            gk = gam @ kc[None]
            d[:, own, own] = zz * np.eye(4) - st.phi[None] + gk
            d[:, own, other] = -gk * ((1.0 - f) * zz ** (-m) + f * zz ** (-m - 1))
        return np.asarray(np.linalg.det(d))

    return det


def lifted_matrix(loop: LinearLoop, tm: float, ts: float, timing: DriverTiming) -> np.ndarray:
    """The sampled loop as one discrete system X_{n+1} = A X_n (dense; for short delays).

    X_n = [x_m(t_n), x_s(t_n), past commands u_{i,n-1..n-l-1}, past outputs y_{i,n-1..n-m-1}].
    Built directly from the update equations, independently of :func:`characteristic`.
    """
    steps, (lag, _) = _side_steps(loop, tm, ts, timing)
    kc = pd_gain(loop)
    index: dict[tuple[str, int, int], slice] = {}
    size = 0
    for key, width in ([(('x', i, 0), 4) for i in range(2)]
                       + [(('u', i, d), 2) for i in range(2) for d in range(1, lag + 2)]
                       + [(('y', i, d), 2) for i in range(2)
                          for d in range(1, steps[1 - i].remote[0] + 2)]):
        index[key] = slice(size, size + width)
        size += width

    def pick(key: tuple[str, int, int], mat: np.ndarray) -> np.ndarray:
        row = np.zeros((mat.shape[0], size))
        row[:, index[key]] = mat
        return row

    def y_at(i: int, d: int) -> np.ndarray:
        return pick(('x', i, 0), kc) if d == 0 else pick(('y', i, d), np.eye(2))

    def u_at(i: int, d: int) -> np.ndarray:
        if d > 0:
            return pick(('u', i, d), np.eye(2))
        m, f = steps[i].remote
        out = -y_at(i, 0) + (1.0 - f) * y_at(1 - i, m)
        return out + f * y_at(1 - i, m + 1) if f > 0.0 else out

    a = np.zeros((size, size))
    for i, st in enumerate(steps):
        a[index[('x', i, 0)]] = (pick(('x', i, 0), st.phi) + st.g0 @ u_at(i, lag)
                                 + st.g1 @ u_at(i, lag + 1))
        for d in range(1, lag + 2):
            a[index[('u', i, d)]] = u_at(i, d - 1)
        for d in range(1, steps[1 - i].remote[0] + 2):
            a[index[('y', i, d)]] = y_at(i, d - 1)
    return a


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


def sampled_decay_rate(loop: LinearLoop, tm: float, ts: float, timing: DriverTiming, *,
                       tol: float = RATE_TOL) -> float:
    """The exact decay rate -ln(rho) / h of the sampled loop, 1/s (negative: unstable).

    rho is the spectral radius of :func:`lifted_matrix`: the loop decays at least at alpha
    exactly when every root of det Delta lies inside |z| = e^{-alpha h}, i.e. when det Delta
    turns 8 times along that circle (its polynomial z^{n_b} det Delta has degree n_b + 8).
    The rate is bisected to ``tol``; -inf beyond a growth of 1e5 1/s. A count that stays
    ambiguous after refining (a root on the circle) counts as not decaying.
    :raises SpectrumError: no bound on the rate below 1e9 1/s.
    """
    det = characteristic(loop, tm, ts, timing)
    h = timing.period
    lag = split_period(timing.latency, h)[0]
    points = 16 * (split_period(tm, h)[0] + split_period(ts, h)[0] + 2 * lag + 8) + 512

    def decays(alpha: float) -> bool:
        return _winding(det, math.exp(-alpha * h), points) == 8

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
