"""Remote-signal reconstruction at the receiver, measured in the closed loop (docs/sampled_link.md).

    .venv/bin/python benchmarks/bench_reconstruction.py [--rates 1000 500] [--pd-only]

For each gain preset: the continuous reference (the same loop with the link sampled at 1/dt and
dt halved, see ``REF_DT``), then every reconstruction of :mod:`teleop_core.reconstruction` at each
link rate, with the project's dt. Prints mean |e1|, settling time, RMS tau_m1 (all from 1 kHz
samples of both runs, so that they are measured alike), the relative differences to the
reference at T (d_e1, d_set) and at T + the reconstruction's extra delay (d_e1+, d_set+), the
share of controller steps with a saturated joint after the first second, the largest |tau| after
5 s, the torque split after 5 s (the PD term k r, the jump k |delta qd_r| of the reconstructed
remote velocity between two steps, the adaptive and robust terms), the extra delay of the
reconstruction and the sound LMI verdict with that delay added to T.

The closed loop below is :func:`teleop_core.sim.closed_loop` with two changes: the remote sample
the controller sees is the reconstruction (:func:`recon_step`) instead of the held sample, and
statistics are gathered at every step rather than at the published ones.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import numpy as np

from teleop_core._jit import njit
from teleop_core.arm import rk4_step
from teleop_core.config import Side, TeleopConfig, load_config
from teleop_core.controller import (
    C_A,
    C_GAMMA,
    C_K,
    C_LAM,
    C_TMAX,
    O_R,
    O_SIG2,
    O_TAU,
    O_TAU_RAW,
    S_D,
    S_Q,
    S_QDR,
    S_QR,
    S_THETA,
    receive_remote,
    side_control,
)
from teleop_core.delay import dl_due, dl_push
from teleop_core.metrics import GainMetrics, gain_metrics
from teleop_core.reconstruction import (
    R_SIZE,
    R_X1,
    extra_delay,
    recon_init,
    recon_params,
    recon_push,
    recon_step,
)
from teleop_core.schema import GAIN_PRESETS
from teleop_core.stepper import SideStepper

REF_DT = 1.25e-4
"""s; the reference's step. At the project's dt = 2.5e-4 a link at 1/dt makes the high preset's
joint 2 chatter at the torque limit (docs/sampled_link.md); at 1.25e-4 (8 kHz link) the reference
agrees with dt = 6.25e-5 (16 kHz link) to 0.15 % in mean |e1|."""
TRANSIENT = 1.0
"""s; saturation before this counts as the initial transient."""
LATE = 5.0
"""s; the largest torques are taken after this."""
LOG_RATE = 1000.0
"""Hz; rows for the gain metrics, the same for every run."""

# Step statistics (both sides, both joints).
ST_STEPS, ST_SAT, ST_TAU, ST_PD, ST_JUMP, ST_ADAPT, ST_ROBUST = range(7)
ST_SIZE = 7


@njit
def _receive(stamps: np.ndarray, data: np.ndarray, meta: np.ndarray, t_ns: int, delay_ns: int,
             cp: np.ndarray, s: np.ndarray, rs: np.ndarray) -> None:
    while True:
        slot = dl_due(stamps, meta, t_ns, delay_ns)
        if slot < 0:
            return
        # The acceleration estimate differences raw samples, as today: give it the raw newest.
        for i in range(4):
            s[S_QR + i] = rs[R_X1 + i]
        d = data[slot]
        stamp = stamps[slot] * 1e-9
        receive_remote(cp, s, stamp, d[0], d[1], d[2], d[3])
        recon_push(rs, stamp, d[0], d[1], d[2], d[3])


@njit
def _control(cp: np.ndarray, centers: np.ndarray, rp: np.ndarray, rs: np.ndarray, s: np.ndarray,
             o: np.ndarray, prev: np.ndarray, buf: np.ndarray, t: float, h: float, delay: float,
             st: np.ndarray) -> None:
    recon_step(rp, rs, t - delay, h, buf)
    for i in range(4):
        s[S_QR + i] = buf[i]
    theta, d = s[S_THETA], s[S_D]
    side_control(cp, centers, s, t, h, o)
    if t >= TRANSIENT:
        st[ST_STEPS] += 1.0
        tmax = cp[C_TMAX]
        if abs(o[O_TAU_RAW]) > tmax or abs(o[O_TAU_RAW + 1]) > tmax:
            st[ST_SAT] += 1.0
    if t >= LATE:
        a = cp[C_A]
        r0, r1 = o[O_R], o[O_R + 1]
        adapt = theta * o[O_SIG2] / (2.0 * a * a)
        robust = d / (math.sqrt(r0 * r0 + r1 * r1) + math.exp(-a * t))
        k = cp[C_K]
        for j in range(2):
            r = o[O_R + j]
            st[ST_TAU] = max(st[ST_TAU], abs(o[O_TAU + j]))
            st[ST_PD] = max(st[ST_PD], abs(k * r))
            st[ST_JUMP] = max(st[ST_JUMP], abs(k * (s[S_QDR + j] - prev[j])))
            st[ST_ADAPT] = max(st[ST_ADAPT], abs(adapt * r))
            st[ST_ROBUST] = max(st[ST_ROBUST], abs(robust * r))
    prev[0], prev[1] = s[S_QDR], s[S_QDR + 1]


@njit
def closed_loop(pm: np.ndarray, ps: np.ndarray, cpm: np.ndarray, cps: np.ndarray,
                centers: np.ndarray, op_times: np.ndarray, op_forces: np.ndarray,
                no_times: np.ndarray, sm: np.ndarray, ss: np.ndarray, rp: np.ndarray,
                rsm: np.ndarray, rss: np.ndarray, fwd: tuple[np.ndarray, np.ndarray, np.ndarray],
                bwd: tuple[np.ndarray, np.ndarray, np.ndarray], tm_ns: int, ts_ns: int,
                h_ns: int, pub_every: int, log_every: int, n_steps: int, log: np.ndarray,
                st: np.ndarray) -> None:
    """The whole run; the order of teleop_core.sim.closed_loop, logging every ``log_every``."""
    h = h_ns * 1e-9
    om, os_ = np.zeros(10), np.zeros(10)
    prev_m, prev_s, buf = np.zeros(2), np.zeros(2), np.zeros(4)
    for k in range(n_steps):
        t_ns = k * h_ns
        t = t_ns * 1e-9
        if k % pub_every == 0:
            dl_push(fwd[0], fwd[1], fwd[2], t_ns, sm[0], sm[1], sm[2], sm[3])
            dl_push(bwd[0], bwd[1], bwd[2], t_ns, ss[0], ss[1], ss[2], ss[3])
        _receive(fwd[0], fwd[1], fwd[2], t_ns, tm_ns, cps, ss, rss)
        _receive(bwd[0], bwd[1], bwd[2], t_ns, ts_ns, cpm, sm, rsm)
        _control(cpm, centers, rp, rsm, sm, om, prev_m, buf, t, h, ts_ns * 1e-9, st)
        _control(cps, centers, rp, rss, ss, os_, prev_s, buf, t, h, tm_ns * 1e-9, st)
        if k % log_every == 0:
            row = k // log_every
            log[row, 0] = t
            log[row, 1:3] = sm[S_Q:S_Q + 2]
            log[row, 3:5] = ss[S_Q:S_Q + 2]
            log[row, 5:7] = om[O_TAU:O_TAU + 2]
        rk4_step(pm, sm[0:4], om[O_TAU:O_TAU + 2], t, h, op_times, op_forces)
        rk4_step(ps, ss[0:4], os_[O_TAU:O_TAU + 2], t, h, no_times, no_times)


@dataclass(frozen=True)
class Run:
    """Metrics and step statistics of one closed-loop run."""

    metrics: GainMetrics
    sat_share: float
    tau_late: float
    pd_late: float
    jump_late: float
    adapt_late: float
    robust_late: float


def _line(delay: float, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    cap = math.ceil(delay * rate) + 4
    return np.zeros(cap, dtype=np.int64), np.zeros((cap, 4)), np.zeros(2, dtype=np.int64)


def run(config: TeleopConfig, mode: str, tau: float = 0.0, *, pd_only: bool = False) -> Run:
    """The closed loop with reconstruction ``mode``; ``pd_only`` zeroes the adaptive laws' gains."""
    master, slave = SideStepper(config, Side.MASTER), SideStepper(config, Side.SLAVE)
    cpm, cps = master.controller.vector.copy(), slave.controller.vector.copy()
    if pd_only:   # theta_hat and d_hat start at 0 and stay there: tau = k r
        for cp in (cpm, cps):
            cp[C_LAM], cp[C_GAMMA] = 0.0, 0.0
    rp = recon_params(mode, tau)
    rsm, rss = np.zeros(R_SIZE), np.zeros(R_SIZE)
    for rs, side in ((rsm, Side.SLAVE), (rss, Side.MASTER)):
        q0 = config.side(side).q0
        recon_init(rs, q0[0], q0[1], 0.0, 0.0)
    log_every = round(1.0 / (LOG_RATE * config.dt))
    log = np.zeros(((config.n_steps + log_every - 1) // log_every, 7))
    st = np.zeros(ST_SIZE)
    closed_loop(master.arm.params, slave.arm.params, cpm, cps, master.controller.centers,
                master.arm.op_times, master.arm.op_forces, np.zeros(0), master.state,
                slave.state, rp, rsm, rss, _line(config.forward_delay, config.publish_rate),
                _line(config.backward_delay, config.publish_rate),
                round(config.forward_delay * 1e9), round(config.backward_delay * 1e9),
                master.h_ns, config.publish_every, log_every, config.n_steps, log, st)
    m = gain_metrics(log[:, 0], log[:, 1:3], log[:, 3:5], log[:, 5:7])
    return Run(m, st[ST_SAT] / max(st[ST_STEPS], 1.0), st[ST_TAU], st[ST_PD], st[ST_JUMP],
               st[ST_ADAPT], st[ST_ROBUST])


def candidates(period: float) -> list[tuple[str, float]]:
    """(mode, tau) of every reconstruction measured at sample period ``period``."""
    return [('zoh', 0.0), ('extrapolate', 0.0), ('interpolate', 0.0), ('filter1', period),
            ('filter1', 2 * period), ('filter2', period / 2), ('filter2', period)]


def certified(config: TeleopConfig, extra: float) -> str:
    """Sound LMI verdict and proved decay rate with ``extra`` added to both delays."""
    from teleop_lmi import certify
    c = certify(config.with_overrides(**{
        'channel.forward_delay': config.forward_delay + extra,
        'channel.backward_delay': config.backward_delay + extra}))
    alpha = 'none' if c.alpha_lmi is None else f'{c.alpha_lmi:.4f}'
    return f"{'yes' if c.certified else 'no':>3} {alpha:>7}"


def _settle(m: GainMetrics) -> str:
    return 'never' if m.settling_time is None else f'{m.settling_time:.3f}'


def _rel(x: float | None, ref: float | None) -> str:
    if x is None or ref is None:
        return 'n/a'
    return f'{(x - ref) / ref * 100:+.1f}%'


def row(label: str, r: Run, ref: Run, ref_extra: Run, extra: str, cert: str) -> str:
    """One table row: differences to the reference at T and at T + the extra delay."""
    m, mr, mx = r.metrics, ref.metrics, ref_extra.metrics
    return (f'{label:<20} {m.mean_abs_e1:>8.5f} {_rel(m.mean_abs_e1, mr.mean_abs_e1):>7}'
            f' {_settle(m):>7} {_rel(m.settling_time, mr.settling_time):>7}'
            f' {_rel(m.mean_abs_e1, mx.mean_abs_e1):>7}'
            f' {_rel(m.settling_time, mx.settling_time):>7}'
            f' {m.rms_tau_m1:>6.2f} {r.sat_share * 100:>7.3f} {r.tau_late:>7.1f}'
            f' {r.pd_late:>7.1f} {r.jump_late:>7.1f} {r.adapt_late:>6.2f} {r.robust_late:>6.2f}'
            f' {extra:>6} {cert}')


HEADER = (f"{'run':<20} {'mean|e1|':>8} {'d_e1':>7} {'settle':>7} {'d_set':>7} {'d_e1+':>7}"
          f" {'d_set+':>7} {'rms_t':>6} {'sat%>1s':>7} {'|t|>5s':>7} {'|kr|':>7} {'k|dqd|':>7}"
          f" {'adapt':>6} {'robust':>6} {'+T ms':>6} {'LMI':>3} {'alpha':>7}")


class References:
    """The continuous reference of one preset at T + extra, computed once per extra delay."""

    def __init__(self, base: TeleopConfig):
        self.base = base
        self._runs: dict[float, Run] = {}

    def at(self, extra: float) -> Run:
        """The reference with ``extra`` added to both delays."""
        key = round(extra, 9)
        if key not in self._runs:
            b = self.base
            self._runs[key] = run(b.with_overrides(**{
                'timing.dt': REF_DT, 'timing.publish_rate': 1.0 / REF_DT,
                'channel.forward_delay': b.forward_delay + extra,
                'channel.backward_delay': b.backward_delay + extra}), 'zoh')
        return self._runs[key]


def preset_table(base: TeleopConfig, rates: list[float], pd_only: bool) -> None:
    """Print the reference and every candidate at every rate for one preset."""
    refs = References(base)
    ref = refs.at(0.0)
    print(f'--- {base.gains} (k={base.controller.k:g}, T={base.forward_delay:g} s)')
    print(row(f'reference {1 / REF_DT / 1000:g} kHz', ref, ref, ref, '0', certified(base, 0.0)))
    for rate in rates:
        cfg = base.with_overrides(**{'timing.publish_rate': rate})
        period = 1.0 / rate
        for mode, tau in candidates(period):
            label = f'{rate:g} Hz {mode}' + (f' {tau * 1e3:g}ms' if tau else '')
            extra = extra_delay(mode, period, tau)
            print(row(label, run(cfg, mode, tau), ref, refs.at(extra), f'{extra * 1e3:.2f}',
                      certified(base, extra)))
        if pd_only:
            print(row(f'{rate:g} Hz zoh PD only', run(cfg, 'zoh', pd_only=True), ref,
                      refs.at(period / 2), '', ''))


def main() -> None:
    """Print the table for every preset."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--config', default='config/teleop.yaml')
    p.add_argument('--rates', type=float, nargs='+', default=[1000.0, 500.0])
    p.add_argument('--presets', nargs='+', default=list(GAIN_PRESETS))
    p.add_argument('--pd-only', action='store_true',
                   help='also run ZOH with the adaptive and robust terms switched off')
    args = p.parse_args()
    print(HEADER)
    for preset in args.presets:
        preset_table(load_config(args.config, gains=preset), args.rates, args.pd_only)


if __name__ == '__main__':
    main()
