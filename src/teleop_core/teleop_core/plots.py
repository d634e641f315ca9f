"""The paper's figures from run logs (fig:tracking, fig:params, fig:cont, fig:gainstudy)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt

from teleop_core.sim import SimResult

__all__ = ['plot_gain_study', 'plot_run']


def _title(result: SimResult) -> str:
    c = result.config
    return (f'gains {c.gains} (k={c.controller.k:g}, a={c.controller.a:g}), '
            f'T_m={c.forward_delay:g} s, T_s={c.backward_delay:g} s, anchor {c.anchor_mode}')


def plot_run(result: SimResult, out_dir: str | Path) -> list[Path]:
    """Write tracking.png, estimates.png and torques.png; return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    m, s = result.master, result.slave
    t = m.t
    paths = []

    fig, ax = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    for j in range(2):
        ax[0, j].plot(t, m.q[:, j], label=f'q_m{j + 1}')
        ax[0, j].plot(t, s.q[:, j], '--', label=f'q_s{j + 1}')
        ax[0, j].set_ylabel('rad')
        ax[0, j].legend(loc='best')
        ax[0, j].set_title(f'joint {j + 1}')
        ax[1, j].plot(t, m.q[:, j] - s.q[:, j], color='C3')
        ax[1, j].set_ylabel(f'e{j + 1} = q_m{j + 1} - q_s{j + 1} (rad)')
        ax[1, j].set_xlabel('t (s)')
        ax[1, j].grid(alpha=0.3)
    fig.suptitle('Joint tracking and synchronization error\n' + _title(result), fontsize=10)
    fig.tight_layout()
    paths.append(out / 'tracking.png')
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(1, 2, figsize=(11, 3.6), sharex=True)
    for log, name in ((m, 'master'), (s, 'slave')):
        ax[0].plot(t, log['theta_hat'], label=f'theta_hat ({name})')
        ax[1].plot(t, log['d_hat'], label=f'd_hat ({name})')
    for a in ax:
        a.set_xlabel('t (s)')
        a.legend(loc='best')
        a.grid(alpha=0.3)
    fig.suptitle('Adaptive estimates\n' + _title(result), fontsize=10)
    fig.tight_layout()
    paths.append(out / 'estimates.png')
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    for a, log, name in ((ax[0], m, 'master'), (ax[1], s, 'slave')):
        a.plot(t, log.tau[:, 0], lw=0.6, label=f'tau_{name[0]}1')
        a.plot(t, log.tau[:, 1], lw=0.6, label=f'tau_{name[0]}2')
        a.set_ylabel('N m')
        a.legend(loc='best')
        a.grid(alpha=0.3)
    ax[0].plot(t, m['operator_force'], 'k:', lw=1, label='f_h* (N)')
    ax[0].legend(loc='best')
    ax[1].set_xlabel('t (s)')
    fig.suptitle('Control torques (after saturation)\n' + _title(result), fontsize=10)
    fig.tight_layout()
    paths.append(out / 'torques.png')
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def plot_gain_study(results: Sequence[SimResult], out_dir: str | Path,
                    horizon: float = 10.0) -> Path:
    """fig:gainstudy: joint-1 error and master joint-1 torque over the first ``horizon`` s."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for r in results:
        t = r.master.t
        keep = t <= horizon
        label = f'{r.config.gains} (k={r.config.controller.k:g}, a={r.config.controller.a:g})'
        ax[0].plot(t[keep], (r.master.q[:, 0] - r.slave.q[:, 0])[keep], lw=0.9, label=label)
        ax[1].plot(t[keep], r.master.tau[keep, 0], lw=0.6, label=label)
    ax[0].set_ylabel('e1 (rad)')
    ax[1].set_ylabel('tau_m1 (N m)')
    ax[1].set_xlabel('t (s)')
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(loc='best')
    fig.suptitle('Effect of the controller gains (tab:gainsets)', fontsize=10)
    fig.tight_layout()
    path = out / 'gain_study.png'
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
