"""The paper's figures (fig:tracking, fig:params, fig:cont, fig:gainstudy) from run signals.

The figures take plain arrays (:class:`RunSignals`), so an offline run and a recorded bag are
drawn by the same code.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from teleop_core.run_signals import RunSignals

__all__ = ['gain_study_figure', 'plot_gain_study', 'plot_run', 'run_figures']


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_figures(run: RunSignals) -> dict[str, Figure]:
    """The four figures of one run, by file stem (callers save and close them)."""
    t = run.t
    figs = {}

    fig, ax = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    for j in range(2):
        ax[0, j].plot(t, run.q_master[:, j], label=f'q_m{j + 1}')
        ax[0, j].plot(t, run.q_slave[:, j], '--', label=f'q_s{j + 1}')
        ax[0, j].set_ylabel('rad')
        ax[0, j].legend(loc='best')
        ax[0, j].set_title(f'joint {j + 1}')
        ax[1, j].plot(t, run.q_master[:, j] - run.q_slave[:, j], color='C3')
        ax[1, j].set_ylabel(f'e{j + 1} = q_m{j + 1} - q_s{j + 1} (rad)')
        ax[1, j].set_xlabel('t (s)')
        ax[1, j].grid(alpha=0.3)
    fig.suptitle('Joint tracking and synchronization error\n' + run.title, fontsize=10)
    figs['tracking'] = fig

    fig, ax = plt.subplots(1, 2, figsize=(11, 3.6), sharex=True)
    for est, name in ((run.estimates_master, 'master'), (run.estimates_slave, 'slave')):
        ax[0].plot(est[:, 0], est[:, 1], label=f'theta_hat ({name})')
        ax[1].plot(est[:, 0], est[:, 2], label=f'd_hat ({name})')
    for a in ax:
        a.set_xlabel('t (s)')
        a.legend(loc='best')
        a.grid(alpha=0.3)
    fig.suptitle('Adaptive estimates\n' + run.title, fontsize=10)
    figs['estimates'] = fig

    fig, ax = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    for a, tau, name in ((ax[0], run.tau_master, 'm'), (ax[1], run.tau_slave, 's')):
        a.plot(t, tau[:, 0], lw=0.6, label=f'tau_{name}1')
        a.plot(t, tau[:, 1], lw=0.6, label=f'tau_{name}2')
        a.set_ylabel('N m')
        a.legend(loc='best')
        a.grid(alpha=0.3)
    ax[1].set_xlabel('t (s)')
    fig.suptitle('Control torques (after saturation)\n' + run.title, fontsize=10)
    figs['torques'] = fig

    fig, ax = plt.subplots(figsize=(11, 2.8))
    ax.step(run.operator[:, 0], run.operator[:, 1], where='post', color='k')
    ax.set_xlabel('t (s)')
    ax.set_ylabel('f_h* along x (N)')
    ax.grid(alpha=0.3)
    fig.suptitle('Operator force on the master\n' + run.title, fontsize=10)
    figs['operator_force'] = fig
    return figs


def plot_run(run: RunSignals, out_dir: str | Path) -> list[Path]:
    """Write tracking.png, estimates.png, torques.png and operator_force.png; return the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [_save(fig, out / f'{name}.png') for name, fig in run_figures(run).items()]


def gain_study_figure(runs: Sequence[RunSignals], horizon: float = 10.0) -> Figure:
    """fig:gainstudy: joint-1 error and master joint-1 torque over the first ``horizon`` s."""
    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for r in runs:
        keep = r.t <= horizon
        ax[0].plot(r.t[keep], (r.q_master[:, 0] - r.q_slave[:, 0])[keep], lw=0.9, label=r.label)
        ax[1].plot(r.t[keep], r.tau_master[keep, 0], lw=0.6, label=r.label)
    ax[0].set_ylabel('e1 (rad)')
    ax[1].set_ylabel('tau_m1 (N m)')
    ax[1].set_xlabel('t (s)')
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(loc='best')
    fig.suptitle('Effect of the controller gains (tab:gainsets)', fontsize=10)
    return fig


def plot_gain_study(runs: Sequence[RunSignals], out_dir: str | Path,
                    horizon: float = 10.0) -> Path:
    """Write gain_study.png (see :func:`gain_study_figure`); return its path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return _save(gain_study_figure(runs, horizon), out / 'gain_study.png')
