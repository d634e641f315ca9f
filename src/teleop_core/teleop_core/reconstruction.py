r"""Reconstruction of the remote signal between the samples of the link (docs/sampled_link.md).

The channel forwards the remote (q, qd) every sample period P (1 ms at the default 1 kHz); the
controller runs every step h (P / 4 at the defaults) and needs :math:`q_j, \dot q_j` at
:math:`t - T` (eq:err-m, eq:slide). How the receiver fills the steps between two samples:

* ``ZOH``: hold the last sample (what :func:`teleop_core.controller.receive_remote` does today).
  The held signal lags by 0 .. P (P/2 on average) and jumps at every sample.
* ``EXTRAPOLATE`` (first-order hold): continue the line through the last two samples, at most one
  period ahead. No lag for a ramp, but it still jumps at every sample and amplifies noise.
* ``INTERPOLATE``: the line between the last two samples, read one period late. Continuous (from
  the start when the first sample is the initial state), a ramp comes out exactly P late: a
  constant extra delay of one period, the same at every controller step.
* ``FILTER1`` / ``FILTER2``: the held signal through one / two first-order low-pass stages of time
  constant ``tau`` each (FILTER2 is critically damped), advanced exactly over each step.

A sample carries its stamp, the remote time it was measured at; the controller asks for the
signal at remote time ``t_remote = t - T``. Interpolation works on the stamps, so jitter in the
arrival times does not move it; a late sample leaves the output at the newest sample (it never
extrapolates). The history before the first sample is the remote initial state at rest
(docs/paper.md), given to :func:`recon_init`.

The kernels work on a flat state vector per side and compile with numba like the controller.
"""

from __future__ import annotations

import math

import numpy as np

from teleop_core._jit import njit
from teleop_core.schema import RECONSTRUCTION_MODES

__all__ = [
    'EXTRAPOLATE',
    'FILTER1',
    'FILTER2',
    'INTERPOLATE',
    'MODES',
    'R_COUNT',
    'R_S1',
    'R_SIZE',
    'R_X1',
    'ZOH',
    'extra_delay',
    'recon_init',
    'recon_params',
    'recon_push',
    'recon_step',
]

ZOH, EXTRAPOLATE, INTERPOLATE, FILTER1, FILTER2 = range(5)
MODES = {name: code for code, name in enumerate(RECONSTRUCTION_MODES)}
"""Mode names (``timing.reconstruction``) to kernel codes."""

# Reconstruction parameter vector.
P_MODE, P_TAU = 0, 1
P_SIZE = 2
# State vector: stamps of the previous and the newest sample, their values (q0, q1, qd0, qd1),
# the two filter stages, the number of samples pushed.
R_S0, R_S1, R_X0, R_X1, R_Y1, R_Y2, R_COUNT = 0, 1, 2, 6, 10, 14, 18
R_SIZE = 19
N_CH = 4


def recon_params(mode: str, tau: float = 0.0) -> np.ndarray:
    """Pack a reconstruction mode and its filter time constant ``tau`` (s) for the kernels.

    :raises ValueError: unknown mode, or a filter mode with ``tau`` not positive and finite.
    """
    if mode not in MODES:
        raise ValueError(f"reconstruction mode must be one of {', '.join(MODES)}, got {mode!r}")
    code = MODES[mode]
    if code in (FILTER1, FILTER2) and not (math.isfinite(tau) and tau > 0.0):
        raise ValueError(f'reconstruction {mode!r} needs a filter time constant > 0, got {tau!r}')
    v = np.zeros(P_SIZE)
    v[P_MODE], v[P_TAU] = code, tau
    return v


def extra_delay(mode: str, period: float, tau: float = 0.0) -> float:
    """Low-frequency delay (s) the reconstruction adds to the channel's delay T.

    The mean lag of a slow signal through it behind the samples' stamps, in continuous time: ZOH
    P/2 (the held value is 0 .. P old), EXTRAPOLATE 0, INTERPOLATE P exactly, FILTER1 P/2 + tau,
    FILTER2 P/2 + 2 tau. Read at the controller's steps h, the hold and the filters lag up to
    about 1.5 h less. This is what goes into the certified delay (T + extra).

    :raises ValueError: unknown mode.
    """
    lag = {'zoh': period / 2, 'extrapolate': 0.0, 'interpolate': period,
           'filter1': period / 2 + tau, 'filter2': period / 2 + 2 * tau}
    if mode not in lag:
        raise ValueError(f"reconstruction mode must be one of {', '.join(lag)}, got {mode!r}")
    return lag[mode]


@njit
def recon_init(rs: np.ndarray, q0: float, q1: float, qd0: float, qd1: float) -> None:
    """Start from the remote initial state (the history before t = 0); no sample pushed yet."""
    x = (q0, q1, qd0, qd1)
    for i in range(N_CH):
        rs[R_X0 + i] = x[i]
        rs[R_X1 + i] = x[i]
        rs[R_Y1 + i] = x[i]
        rs[R_Y2 + i] = x[i]
    rs[R_S0], rs[R_S1] = 0.0, 0.0
    rs[R_COUNT] = 0.0


@njit
def recon_push(rs: np.ndarray, stamp: float, q0: float, q1: float, qd0: float,
               qd1: float) -> None:
    """Take a new sample stamped ``stamp`` (s, remote time); the newest becomes previous."""
    rs[R_S0] = rs[R_S1]
    rs[R_S1] = stamp
    x = (q0, q1, qd0, qd1)
    for i in range(N_CH):
        rs[R_X0 + i] = rs[R_X1 + i]
        rs[R_X1 + i] = x[i]
    rs[R_COUNT] += 1.0


@njit
def _line(mode: int, rs: np.ndarray, t_remote: float, out: np.ndarray) -> None:
    # EXTRAPOLATE and INTERPOLATE: the line through the last two samples.
    span = rs[R_S1] - rs[R_S0]
    if rs[R_COUNT] < 2.0:
        # No line yet: interpolation is one sample late, so it still shows the history before
        # the first sample (the initial state); extrapolation holds the newest.
        src = R_X0 if mode == INTERPOLATE else R_X1
        for i in range(N_CH):
            out[i] = rs[src + i]
        return
    # Periods elapsed since the newest stamp, clamped: never before the previous sample, never
    # more than one period ahead (a late sample is waited for, not guessed).
    f = 1.0 if span <= 0.0 else min(1.0, max(0.0, (t_remote - rs[R_S1]) / span))
    for i in range(N_CH):
        x0, x1 = rs[R_X0 + i], rs[R_X1 + i]
        if span <= 0.0:
            out[i] = x1
        elif mode == EXTRAPOLATE:
            out[i] = x1 + (x1 - x0) * f
        else:
            out[i] = x0 + (x1 - x0) * f


@njit
def recon_step(rp: np.ndarray, rs: np.ndarray, t_remote: float, h: float,
               out: np.ndarray) -> None:
    """The reconstructed remote (q0, q1, qd0, qd1) at remote time ``t_remote`` into ``out``.

    Call once per controller step of length ``h``: the filter modes advance their state by ``h``
    (exact for the held input); the other modes do not depend on ``h``.
    """
    mode = int(rp[P_MODE])
    if mode in (EXTRAPOLATE, INTERPOLATE):
        _line(mode, rs, t_remote, out)
        return
    if mode in (FILTER1, FILTER2):
        alpha = -math.expm1(-h / rp[P_TAU])
        for i in range(N_CH):
            rs[R_Y1 + i] += alpha * (rs[R_X1 + i] - rs[R_Y1 + i])
            if mode == FILTER2:
                rs[R_Y2 + i] += alpha * (rs[R_Y1 + i] - rs[R_Y2 + i])
                out[i] = rs[R_Y2 + i]
            else:
                out[i] = rs[R_Y1 + i]
        return
    for i in range(N_CH):
        out[i] = rs[R_X1 + i]
