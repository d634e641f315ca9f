"""Recovery of the offline loop from the worst in-range remote outliers (docs/safety.md).

The plausibility check lets through any sample inside the safety window, so the controller itself
must shrug off the worst one: a remote sample at the position limit moving at the velocity limit.
Two steppers and two delay lines (the offline closed loop, stepped one published sample at a time)
run the default scenario twice, once clean and once with the slave's incoming samples replaced by
that outlier from t0 on (one sample, then bursts). Printed per case: the peak estimates, the
largest torque and joint deviation from the clean run, and the recovery time: from the end of the
outlier until the slave's joints stay within 10 mrad and its torque within 5 N m of the clean run,
and until its d_hat stays within 0.1 N m of the clean run's.

Usage: PYTHONPATH=... python benchmarks/bench_safety.py [--config config/teleop.yaml]
"""

from __future__ import annotations

import argparse

import numpy as np

from teleop_core.config import Side, TeleopConfig, load_config
from teleop_core.delay import DelayLine
from teleop_core.stepper import SideStepper

T0 = 10.0  # s; between two operator switches, the loop at rest
Q_TOL, TAU_TOL, D_TOL = 1e-2, 5.0, 0.1  # rad (the clean run's mean |e1| is 0.015), N m, N m


def run(cfg: TeleopConfig, burst: int) -> dict[str, np.ndarray]:
    """The closed loop; the slave's ``burst`` incoming samples from T0 on are the outlier."""
    sides = {s: SideStepper(cfg, s) for s in Side}
    lines = {Side.MASTER: DelayLine(round(cfg.forward_delay * 1e9), cfg.master.q0),
             Side.SLAVE: DelayLine(round(cfg.backward_delay * 1e9), cfg.slave.q0)}
    every = cfg.publish_every
    k0 = round(T0 / cfg.dt)
    bad_q = np.array(cfg.safety.position_max)
    bad_qd = np.full(2, cfg.safety.velocity_limit)
    rows = []
    for k in range(0, cfg.n_steps, every):
        t_ns = sides[Side.MASTER].t_ns
        for s, st in sides.items():
            lines[s].push(t_ns, st.q, st.qd)
        for s, st in sides.items():
            for sample in lines[s.remote].pop_due(t_ns):
                outlier = s is Side.SLAVE and k0 <= k < k0 + burst * every
                st.receive(sample.stamp, bad_q if outlier else sample.q,
                           bad_qd if outlier else sample.qd)
        for st in sides.values():
            st.advance(every)
        sl = sides[Side.SLAVE]
        rows.append(np.concatenate([[sl.t], sl.q, sl.torque, sl.estimates]))
    data = np.array(rows)
    return {'t': data[:, 0], 'q': data[:, 1:3], 'tau': data[:, 3:5], 'est': data[:, 5:7]}


def recovery(cfg: TeleopConfig, clean: dict[str, np.ndarray], hit: dict[str, np.ndarray],
             burst: int) -> dict[str, float]:
    """Peak deviations and the time from the outlier's end to staying within tolerance."""
    dq = np.abs(hit['q'] - clean['q']).max(axis=1)
    dtau = np.abs(hit['tau'] - clean['tau']).max(axis=1)
    end = T0 + burst / cfg.publish_rate
    out = dq > Q_TOL
    out |= dtau > TAU_TOL
    last = hit['t'][out].max() if out.any() else end
    d_out = np.abs(hit['est'][:, 1] - clean['est'][:, 1]) > D_TOL
    d_last = hit['t'][d_out].max() if d_out.any() else end
    return {'d_recovery': max(0.0, float(d_last) - end),
            'peak_theta': float(hit['est'][:, 0].max()), 'peak_d': float(hit['est'][:, 1].max()),
            'max_dq': float(dq.max()), 'max_dtau': float(dtau.max()),
            'recovery': max(0.0, float(last) - end)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', default='config/teleop.yaml')
    args = parser.parse_args()
    cfg = load_config(args.config)
    c = cfg.controller
    print(f'slave outlier q = {list(cfg.safety.position_max)} rad, qd = '
          f'{cfg.safety.velocity_limit:g} rad/s from t0 = {T0:g} s; theta_hat_max = '
          f'{c.theta_hat_max:g}, d_hat_max = {c.d_hat_max:g} N m, gains {cfg.gains}')
    clean = run(cfg, 0)
    print(f'clean run: peak theta_hat {clean["est"][:, 0].max():.4g}, '
          f'peak d_hat {clean["est"][:, 1].max():.4g} N m')
    print('burst (samples)  peak theta_hat  peak d_hat N m  max |dq| rad  max |dtau| N m  '
          'recovery s  d_hat recovery s')
    for burst in (1, 10, 100, 1000):
        r = recovery(cfg, clean, run(cfg, burst), burst)
        print(f'{burst:15d}  {r["peak_theta"]:14.4g}  {r["peak_d"]:14.4g}  {r["max_dq"]:12.4g}  '
              f'{r["max_dtau"]:14.1f}  {r["recovery"]:10.2f}  {r["d_recovery"]:16.2f}')


if __name__ == '__main__':
    main()
