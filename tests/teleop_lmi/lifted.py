"""A test oracle: the sampled driver loop written out as one discrete system (dense).

Built directly from the update equations of docs/stability.md section 10, independently of
``teleop_lmi.sampled_loop.discrete_loop`` (no round-trip frame, both delay lines explicit), so
that its spectral radius checks the root count of ``sampled_decay_rate`` on short delays.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import linalg

from teleop_lmi.linear_loop import LinearLoop
from teleop_lmi.sampled_loop import DriverTiming, open_loop, pd_gain


def _split(x: float, h: float) -> tuple[int, float]:
    m = math.floor(x / h + 1e-9)
    f = x / h - m
    return int(m), (0.0 if f < 1e-9 else float(f))


def _zoh(f: np.ndarray, g: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = g.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = f * t, g * t
    e = linalg.expm(big)
    return e[:n, :n], e[:n, n:]


def lifted_matrix(loop: LinearLoop, tm: float, ts: float, timing: DriverTiming) -> np.ndarray:
    """X_{n+1} = A X_n with X = [x_m, x_s, past commands, past PD outputs of each side]."""
    h = timing.period
    lag, lam = _split(timing.latency, h)
    kc = pd_gain(loop)
    sides = []
    for lin, delay in ((loop.master, ts), (loop.slave, tm)):
        f, g = open_loop(lin)
        phi, _ = _zoh(f, g, h)
        late_phi, late = _zoh(f, g, (1.0 - lam) * h)
        _, early = _zoh(f, g, lam * h)
        sides.append((phi, late, late_phi @ early, _split(delay, h)))
    index: dict[tuple[str, int, int], slice] = {}
    size = 0
    keys = ([(('x', i, 0), 4) for i in range(2)]
            + [(('u', i, d), 2) for i in range(2) for d in range(1, lag + 2)]
            + [(('y', i, d), 2) for i in range(2) for d in range(1, sides[1 - i][3][0] + 2)])
    for key, width in keys:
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
        m, f = sides[i][3]
        out = -y_at(i, 0) + (1.0 - f) * y_at(1 - i, m)
        return out + f * y_at(1 - i, m + 1) if f > 0.0 else out

    a = np.zeros((size, size))
    for i, (phi, g0, g1, _) in enumerate(sides):
        a[index[('x', i, 0)]] = pick(('x', i, 0), phi) + g0 @ u_at(i, lag) + g1 @ u_at(i, lag + 1)
        for d in range(1, lag + 2):
            a[index[('u', i, d)]] = u_at(i, d - 1)
        for d in range(1, sides[1 - i][3][0] + 2):
            a[index[('y', i, d)]] = y_at(i, d - 1)
    return a


def lifted_rate(loop: LinearLoop, tm: float, ts: float, timing: DriverTiming) -> float:
    """-ln(spectral radius) / h of :func:`lifted_matrix`, 1/s."""
    rho = float(np.max(np.abs(np.linalg.eigvals(lifted_matrix(loop, tm, ts, timing)))))
    return -math.log(rho) / timing.period
