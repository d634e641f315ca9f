"""The offline closed loop: both sides and an in-process constant-delay channel, no DDS.

Per step k (time t_k), in this order, so that T = 0 is symmetric:

1. every ``publish_every`` steps both sides publish (q, qd) stamped t_k into their delay line;
2. each side takes the samples due at t_k from the other side's line (stamp + T <= t_k, less the
   reconstruction's lead: :meth:`teleop_core.config.TeleopConfig.line_delay_to`);
3. both remote views are reconstructed at t_k - T, both controllers run at t_k; published steps
   are logged (state, torque, controller state);
4. both arms are integrated to t_{k+1}.

This is the same stepper the side nodes run (:mod:`teleop_core.stepper`) and the same delay line
(:mod:`teleop_core.delay`); only the scheduling differs. Each queued sample carries its release
time: stamp + T by default, or, with ``channel.impairment.*`` active, the release that
:func:`teleop_core.impairments.schedule` gives it (lost and overtaken samples are never queued),
computed before the run from the same seeded fates the channel node applies.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from teleop_core._jit import njit
from teleop_core.arm import _step_force, diverged, rk4_step, state_finite
from teleop_core.config import Side, TeleopConfig
from teleop_core.controller import (
    O_E,
    O_R,
    O_SAT,
    O_SIG2,
    O_TAU,
    S_D,
    S_Q,
    S_QD,
    S_THETA,
    receive_remote,
    remote_view,
    side_control,
)
from teleop_core.delay import dl_due, dl_push
from teleop_core.errors import ConfigError
from teleop_core.impairments import line_fates, schedule
from teleop_core.metrics import GainMetrics, gain_metrics
from teleop_core.run_signals import RunSignals, run_title
from teleop_core.stepper import SideStepper

__all__ = ['LOG_COLUMNS', 'MAX_LOG_SAMPLES', 'SideLog', 'SimResult', 'check_size',
           'release_plan', 'simulate']

LOG_COLUMNS = ('t', 'q1', 'q2', 'qd1', 'qd2', 'tau1', 'tau2', 'r1', 'r2', 'e1', 'e2',
               'theta_hat', 'd_hat', 'sigma_sq', 'saturated', 'operator_force')
_NCOL = len(LOG_COLUMNS)
MAX_LOG_SAMPLES = 2**22
"""Published samples per side an offline run may log: 2 sides x 2^22 rows x 16 columns x 8 B is
1 GiB of log buffers (70 min of simulated time at 1 kHz)."""


def check_size(config: TeleopConfig) -> None:
    """Refuse a run whose log buffers would not fit the bound, before anything is allocated.

    :raises ConfigError: ``scenario.duration`` x ``timing.publish_rate`` above
        :data:`MAX_LOG_SAMPLES`; the message names the keys, the bound and the value.
    """
    samples = math.ceil(config.n_steps / config.publish_every)
    if samples > MAX_LOG_SAMPLES:
        longest = MAX_LOG_SAMPLES / config.publish_rate
        raise ConfigError(
            f"parameter 'scenario.duration' = {config.duration:g} s at 'timing.publish_rate' = "
            f'{config.publish_rate:g} Hz gives {samples} logged samples per side, more than the '
            f'offline bound of {MAX_LOG_SAMPLES} (1 GiB of logs); the longest run is '
            f'{longest:g} s')


@njit
def _log_row(log: np.ndarray, row: int, t: float, s: np.ndarray, o: np.ndarray,
             force: float) -> None:
    log[row, 0] = t
    log[row, 1], log[row, 2] = s[S_Q], s[S_Q + 1]
    log[row, 3], log[row, 4] = s[S_QD], s[S_QD + 1]
    log[row, 5], log[row, 6] = o[O_TAU], o[O_TAU + 1]
    log[row, 7], log[row, 8] = o[O_R], o[O_R + 1]
    log[row, 9], log[row, 10] = o[O_E], o[O_E + 1]
    log[row, 11], log[row, 12] = s[S_THETA], s[S_D]
    log[row, 13], log[row, 14] = o[O_SIG2], o[O_SAT]
    log[row, 15] = force


@njit
def _deliver(line_stamps: np.ndarray, line_data: np.ndarray, line_due: np.ndarray,
             line_meta: np.ndarray, t_ns: int, cp: np.ndarray, s: np.ndarray) -> None:
    while True:
        slot = dl_due(line_due, line_meta, t_ns, 0)  # the head's release time, not its stamp
        if slot < 0:
            return
        d = line_data[slot]
        receive_remote(cp, s, line_stamps[slot] * 1e-9, d[0], d[1], d[2], d[3])


@njit
def _send(line_stamps: np.ndarray, line_data: np.ndarray, line_due: np.ndarray,
          line_meta: np.ndarray, plan: np.ndarray, row: int, t_ns: int, delay_ns: int,
          s: np.ndarray) -> None:
    """Queue the published sample ``row`` with its release time (``plan``; none: t + delay)."""
    due = t_ns + delay_ns if plan.size == 0 else plan[row]
    if due < 0:
        return  # lost, or overtaken and refused by the receiver
    line_due[line_meta[1] % line_due.shape[0]] = due  # the slot dl_push writes next
    dl_push(line_stamps, line_data, line_meta, t_ns, s[S_Q], s[S_Q + 1], s[S_QD], s[S_QD + 1])


@njit
def closed_loop(pm: np.ndarray, ps: np.ndarray, cpm: np.ndarray, cps: np.ndarray,
                centers: np.ndarray, op_times: np.ndarray, op_forces: np.ndarray,
                no_times: np.ndarray, no_forces: np.ndarray,
                sm: np.ndarray, ss: np.ndarray, om: np.ndarray, os_: np.ndarray,
                fwd_stamps: np.ndarray, fwd_data: np.ndarray, fwd_due: np.ndarray,
                fwd_meta: np.ndarray, fwd_plan: np.ndarray,
                bwd_stamps: np.ndarray, bwd_data: np.ndarray, bwd_due: np.ndarray,
                bwd_meta: np.ndarray, bwd_plan: np.ndarray,
                tm_ns: int, ts_ns: int, h_ns: int, pub_every: int, k0: int, k1: int,
                log_m: np.ndarray, log_s: np.ndarray) -> tuple[int, int]:
    """Steps [k0, k1) of the closed loop; see the module docstring for the order.

    ``*_plan`` holds each published sample's release time (-1: never delivered), or is empty
    for the constant delays ``tm_ns``/``ts_ns``. Returns (-1, -1), or (step, side: 0 master,
    1 slave) of the first arm state that stopped being finite; the loop stops after that step.
    """
    h = h_ns * 1e-9
    for k in range(k0, k1):
        t_ns = k * h_ns
        t = t_ns * 1e-9
        publish = k % pub_every == 0
        if publish:
            row = k // pub_every
            _send(fwd_stamps, fwd_data, fwd_due, fwd_meta, fwd_plan, row, t_ns, tm_ns, sm)
            _send(bwd_stamps, bwd_data, bwd_due, bwd_meta, bwd_plan, row, t_ns, ts_ns, ss)
        _deliver(fwd_stamps, fwd_data, fwd_due, fwd_meta, t_ns, cps, ss)
        _deliver(bwd_stamps, bwd_data, bwd_due, bwd_meta, t_ns, cpm, sm)
        remote_view(cpm, sm, t, h)
        remote_view(cps, ss, t, h)
        side_control(cpm, centers, sm, t, h, om)
        side_control(cps, centers, ss, t, h, os_)
        if publish:
            _log_row(log_m, row, t, sm, om, _step_force(op_times, op_forces, t))
            _log_row(log_s, row, t, ss, os_, 0.0)
        rk4_step(pm, sm[0:4], om[O_TAU:O_TAU + 2], t, h, op_times, op_forces)
        rk4_step(ps, ss[0:4], os_[O_TAU:O_TAU + 2], t, h, no_times, no_forces)
        if not state_finite(sm[0:4]):
            return k, 0
        if not state_finite(ss[0:4]):
            return k, 1
    return -1, -1


@dataclass(frozen=True)
class SideLog:
    """What one side published during a run, one row per published sample."""

    data: np.ndarray

    def __getitem__(self, column: str) -> np.ndarray:
        """Column by name (see LOG_COLUMNS)."""
        return self.data[:, LOG_COLUMNS.index(column)]

    @property
    def t(self) -> np.ndarray:
        """Sample times, s."""
        return self['t']

    @property
    def q(self) -> np.ndarray:
        """Joint positions, (N, 2)."""
        return self.data[:, 1:3]

    @property
    def tau(self) -> np.ndarray:
        """Applied (saturated) torques, (N, 2)."""
        return self.data[:, 5:7]


@dataclass(frozen=True)
class SimResult:
    """Logs of both sides and the gain-table metrics of one run."""

    config: TeleopConfig
    master: SideLog
    slave: SideLog
    metrics: GainMetrics

    def signals(self) -> RunSignals:
        """The run as the figures take it."""
        c = self.config
        m, s = self.master, self.slave
        return RunSignals(
            title=run_title(c.gains, c.controller.k, c.controller.a, c.forward_delay,
                            c.backward_delay, f'anchor {c.anchor_mode}, offline'),
            label=f'{c.gains} (k={c.controller.k:g}, a={c.controller.a:g})',
            t=m.t, q_master=m.q, q_slave=s.q, tau_master=m.tau, tau_slave=s.tau,
            estimates_master=np.column_stack([m.t, m['theta_hat'], m['d_hat']]),
            estimates_slave=np.column_stack([s.t, s['theta_hat'], s['d_hat']]),
            operator=np.column_stack([m.t, m['operator_force']]))


_Queue = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""A line of the closed loop: stamps, data, release times, meta (head, tail), release plan."""


def release_plan(config: TeleopConfig, line: int, n_pub: int) -> tuple[np.ndarray, int]:
    """Release times of the first ``n_pub`` samples of ``line``, and its base delay, ns.

    Line 0 is forward, 1 backward; a release is ns of scenario time, -1 never delivered (lost,
    or overtaken and refused by the receiver). The plan is empty when the line is not impaired
    (every sample at stamp + delay).
    """
    side = Side.SLAVE if line == 0 else Side.MASTER
    delay_ns = round(config.line_delay_to(side) * 1e9)
    imp = config.impairment
    if not imp.active:
        return np.zeros(0, dtype=np.int64), delay_ns
    period_ns = config.publish_every * round(config.dt * 1e9)
    kept, release = schedule(line_fates(imp, line, n_pub, period_ns), delay_ns, period_ns,
                             reorder=imp.reorder)
    return np.where(kept, release, -1).astype(np.int64), delay_ns


def _line(config: TeleopConfig, line: int, n_pub: int) -> tuple[_Queue, int]:
    """The queue of ``line``, its release plan and its base delay, ns.

    The queue holds every sample in flight at once.
    """
    plan, delay_ns = release_plan(config, line, n_pub)
    period_ns = config.publish_every * round(config.dt * 1e9)
    longest = delay_ns
    if plan.size:
        kept = plan >= 0
        stamps = np.arange(n_pub, dtype=np.int64) * period_ns
        longest = int(np.max(plan[kept] - stamps[kept], initial=0))
    cap = math.ceil(longest / period_ns) + 4
    queue: _Queue = (np.zeros(cap, dtype=np.int64), np.zeros((cap, 4)),
                     np.zeros(cap, dtype=np.int64), np.zeros(2, dtype=np.int64), plan)
    return queue, delay_ns


def simulate(config: TeleopConfig, *,
             progress: Callable[[float], None] | None = None,
             chunk_seconds: float = 1.0) -> SimResult:
    """Run the closed loop for ``config.duration`` and return logs and metrics.

    :param progress: called with the simulated time after each chunk (for a progress bar).
    :param chunk_seconds: simulated time per compiled call between progress reports.
    :raises ArmDivergedError: an arm's state stopped being finite.
    :raises ConfigError: the run is longer than the log buffers may be (:func:`check_size`).
    """
    check_size(config)
    master = SideStepper(config, Side.MASTER)
    slave = SideStepper(config, Side.SLAVE)
    h_ns = master.h_ns
    pub_every = config.publish_every
    n_steps = config.n_steps
    n_pub = (n_steps + pub_every - 1) // pub_every
    log_m = np.zeros((n_pub, _NCOL))
    log_s = np.zeros((n_pub, _NCOL))
    # The lines deliver T minus the reconstruction's lead (TeleopConfig.line_delay_to).
    fwd, tm_ns = _line(config, 0, n_pub)
    bwd, ts_ns = _line(config, 1, n_pub)
    chunk = max(1, round(chunk_seconds / config.dt))
    no_op = np.zeros(0)
    for k0 in range(0, n_steps, chunk):
        k1 = min(n_steps, k0 + chunk)
        bad, side = closed_loop(
            master.arm.params, slave.arm.params, master.controller.vector,
            slave.controller.vector, master.controller.centers, master.arm.op_times,
            master.arm.op_forces, no_op, no_op, master.state, slave.state, master.out, slave.out,
            *fwd, *bwd, tm_ns, ts_ns, h_ns, pub_every, k0, k1, log_m, log_s)
        if bad >= 0:
            stepper = slave if side else master
            raise diverged(stepper.side.value, (bad + 1) * config.dt, stepper.state[0:4])
        if progress is not None:
            progress(k1 * config.dt)
    ml, sl = SideLog(log_m), SideLog(log_s)
    metrics = gain_metrics(ml.t, ml.q, sl.q, ml.tau)
    return SimResult(config, ml, sl, metrics)
