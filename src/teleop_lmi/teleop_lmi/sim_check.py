"""Cross-check of the exact decay rate against the nonlinear simulator (stability.md, section 8).

The scenario is moved to its equilibrium: operator force off, both arms started at rest at the
solved equilibrium, the spring anchors left where the configuration puts them. Two runs of
``teleop_core.sim.simulate`` follow: one
from the equilibrium, one with ``q_m1`` perturbed. The difference of the two runs cancels what
remains of the equilibrium mismatch; its envelope (maxima over windows) is fitted by an
exponential. The same fit on the nominal linear loop's response (:func:`linear_response`) is
what the simulator must match; the exact alpha is the asymptotic rate both tend to (the rightmost
roots form a chain with close real parts, so a finite window sees a somewhat faster envelope).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
from scipy import linalg

from teleop_core.config import TeleopConfig
from teleop_core.sim import simulate
from teleop_lmi.certificate import exact_decay_rate
from teleop_lmi.linear_loop import LinearLoop, linear_loop, solve_equilibrium

__all__ = ['SimDecay', 'equilibrium_config', 'linear_response', 'simulated_decay']


@dataclass(frozen=True)
class SimDecay:
    """Decay of a small perturbation in the nonlinear loop next to the exact rate."""

    perturbation: float
    alpha_sim: float
    """Envelope rate of the nonlinear simulator's response."""
    alpha_linear: float
    """Envelope rate of the nominal linear loop's response to the same perturbation, same fit."""
    alpha_exact: float
    """Minus the spectral abscissa: the asymptotic rate of the linear loop."""
    fit_start: float
    fit_end: float
    saturated: bool
    """Whether any torque hit the actuator limit in the perturbed run."""
    equilibrium_gap: float
    """max |q(end) - q*| of the unperturbed run: how far the simulator's equilibrium is from the
    solved one of the nominal loop (the adaptive terms shift it)."""

    @property
    def relative_error(self) -> float:
        """(alpha_sim - alpha_linear) / alpha_linear: nonlinear loop against the nominal one."""
        return (self.alpha_sim - self.alpha_linear) / self.alpha_linear

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready view."""
        out = asdict(self)
        out['relative_error'] = self.relative_error
        return out


def equilibrium_config(config: TeleopConfig, *, duration: float | None = None) -> TeleopConfig:
    """Return the configuration with the operator force off, both arms at rest at q*.

    The spring anchors stay where the configuration puts them (``scenario.anchor``); only the
    initial positions move (through ``dataclasses.replace``, since in ``common`` mode the file
    derives the anchor from the slave's initial position).

    :raises EquilibriumError: no equilibrium found.
    """
    values: dict[str, Any] = {'operator.forces': [0.0] * len(config.operator.forces)}
    if duration is not None:
        values['scenario.duration'] = duration
    cfg = config.with_overrides(**values)
    qm, qs = solve_equilibrium(cfg)
    rest = (0.0, 0.0)
    return replace(cfg, master=replace(cfg.master, q0=(float(qm[0]), float(qm[1])), qd0=rest),
                   slave=replace(cfg.slave, q0=(float(qs[0]), float(qs[1])), qd0=rest))


def _envelope_rate(t: np.ndarray, d: np.ndarray, start: float, window: float
                   ) -> tuple[float, float]:
    peak0 = float(np.max(d))
    edges = np.arange(start, t[-1] - window / 2, window)
    centers, peaks = [], []
    for lo in edges:
        mask = (t >= lo) & (t < lo + window)
        if not np.any(mask):
            continue
        peak = float(np.max(d[mask]))
        if peak < 1e-11 * peak0:
            break
        centers.append(lo + window / 2)
        peaks.append(peak)
    slope = np.polyfit(np.asarray(centers), np.log(np.asarray(peaks)), 1)[0]
    return -float(slope), float(centers[-1] + window / 2)


def linear_response(loop: LinearLoop, x0: np.ndarray, tm: float, ts: float, duration: float, *,
                    h: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Response of x' = A0 x + A1 x(t - T_m) + A2 x(t - T_s) with history x0 at rest.

    Method of steps with the delays rounded to whole steps: over each step the delayed input is
    linear between its grid values and the step is integrated exactly (matrix exponential of the
    augmented system, Van Loan), so the stiff local modes cost nothing. Returns (t, x).
    """
    n = x0.size
    n_m, n_s = max(1, round(tm / h)), max(1, round(ts / h))
    lag = max(n_m, n_s)
    steps = round(duration / h)
    aug = np.zeros((3 * n, 3 * n))
    aug[:n, :n] = loop.a0
    aug[:n, n:2 * n] = np.eye(n)
    aug[n:2 * n, 2 * n:] = np.eye(n)
    ex = linalg.expm(aug * h)
    phi, g0, g1 = ex[:n, :n], ex[:n, n:2 * n], ex[:n, 2 * n:] / h
    x = np.empty((steps + 1 + lag, n))
    x[:lag + 1] = x0
    a1, a2 = loop.a1, loop.a2
    for k in range(steps):
        i = k + lag
        u0 = a1 @ x[i - n_m] + a2 @ x[i - n_s]
        u1 = a1 @ x[i - n_m + 1] + a2 @ x[i - n_s + 1]
        x[i + 1] = phi @ x[i] + g0 @ u0 + g1 @ (u1 - u0)
    return np.arange(steps + 1) * h, x[lag:]


def simulated_decay(config: TeleopConfig, *, perturbation: float = 0.01, duration: float = 60.0,
                    fit_start: float | None = None, window: float = 0.5) -> SimDecay:
    """Fit the decay rate of the simulator's response to a perturbation of q_m1.

    :param perturbation: offset of q_m1 at t = 0, rad (small: no saturation at any preset).
    :param fit_start: start of the fit, s (default min(30, 8 / alpha_exact)); it skips the
        faster modes: the rightmost roots come in a
        chain about 31 rad/s apart whose real parts differ little, so the envelope reaches the
        slowest rate late).
    :param window: envelope window, s (a few periods of the slow mode).
    """
    base = equilibrium_config(config, duration=duration)
    q0 = base.master.q0
    pert = replace(base, master=replace(base.master, q0=(q0[0] + perturbation, q0[1])))
    loop = linear_loop(base)
    tm, ts = base.forward_delay, base.backward_delay
    alpha_exact, _ = exact_decay_rate(loop, tm, ts)
    start = min(30.0, 8.0 / alpha_exact) if fit_start is None else fit_start
    ref, run = simulate(base), simulate(pert)
    d = np.hypot(np.linalg.norm(run.master.q - ref.master.q, axis=1),
                 np.linalg.norm(run.slave.q - ref.slave.q, axis=1))
    rate, end = _envelope_rate(run.master.t, d, start, window)
    x0 = np.zeros(8)
    x0[0] = perturbation
    t_lin, x_lin = linear_response(loop, x0, tm, ts, duration)
    d_lin = np.hypot(np.linalg.norm(x_lin[:, 0:2], axis=1), np.linalg.norm(x_lin[:, 4:6], axis=1))
    rate_lin, _ = _envelope_rate(t_lin, d_lin, start, window)
    sat = bool(np.any(run.master['saturated'] > 0) or np.any(run.slave['saturated'] > 0))
    q_end = np.concatenate([ref.master.q[-1], ref.slave.q[-1]])
    gap = float(np.max(np.abs(q_end - np.concatenate([base.master.q0, base.slave.q0]))))
    return SimDecay(perturbation=perturbation, alpha_sim=rate, alpha_linear=rate_lin,
                    alpha_exact=alpha_exact, fit_start=start, fit_end=end, saturated=sat,
                    equilibrium_gap=gap)
