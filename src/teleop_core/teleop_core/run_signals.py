"""What the paper's figures are drawn from: the signals of one run, and its title.

Kept apart from :mod:`teleop_core.plots` (matplotlib) and :mod:`teleop_core.sim` (numba) so that
reading a bag (``teleop-report info``, the recorder, the launcher) loads neither.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ['RunSignals', 'run_title']


@dataclass(frozen=True)
class RunSignals:
    """What the figures need from one run; times in s from the start of the run."""

    title: str
    label: str
    t: np.ndarray
    q_master: np.ndarray
    q_slave: np.ndarray
    tau_master: np.ndarray
    tau_slave: np.ndarray
    estimates_master: np.ndarray
    """(N, 3): t, theta_hat, d_hat."""
    estimates_slave: np.ndarray
    operator: np.ndarray
    """(N, 2): t, f_h* along x."""



def run_title(gains: str, k: float | None, a: float | None, t_m: float | None,
              t_s: float | None, extra: str = '') -> str:
    """Figure title naming the run's configuration."""
    def num(x: float | None, unit: str = '') -> str:
        return '?' if x is None else f'{x:g}{unit}'
    return (f'gains {gains} (k={num(k)}, a={num(a)}), T_m={num(t_m, " s")}, '
            f'T_s={num(t_s, " s")}' + (f', {extra}' if extra else ''))
