"""The offline closed loop under seeded channel impairments (docs/impairments.md).

Each case is the default scenario (25 s, baseline gains, 0.1 s delays) with some
``channel.impairment.*`` values; the same seed on every case. Printed per case (a Markdown table):
mean |e1|, settling time (|e1| stays below 0.05 rad), RMS of tau_m1, the master's saturation share,
the largest |e| of either joint after 5 s (the sync error), the share of samples each side applies,
and the receiver's view of the link (worst line): the oldest its newest remote sample gets, how
many times it gets older than delay + ``safety.remote_timeout`` (where a side node would hold),
and the share of samples older than that on arrival (which a side node refuses as stale). The
offline loop has neither the hold nor that refusal: it keeps tracking on what it receives.

Usage: PYTHONPATH=... python benchmarks/bench_impairments.py [--config config/teleop.yaml]
       [--gains G] [--seed N] [--duration S]
"""

from __future__ import annotations

import argparse

import numpy as np

from teleop_core.config import TeleopConfig, load_config
from teleop_core.impairments import staleness
from teleop_core.sim import release_plan, simulate

IMP = 'channel.impairment.'
CASES: dict[str, dict[str, object]] = {
    'none': {},
    '5 % loss': {IMP + 'loss.good': 0.05},
    '10 ms jitter (uniform)': {IMP + 'jitter.bound': 0.01},
    '5 % loss, 10 ms jitter': {IMP + 'loss.good': 0.05, IMP + 'jitter.bound': 0.01},
    '5 % loss, 10 ms jitter, reorder': {IMP + 'loss.good': 0.05, IMP + 'jitter.bound': 0.01,
                                        IMP + 'reorder': 1},
    '10 ms jitter (normal, 5 ms), reorder': {IMP + 'jitter.bound': 0.01,
                                             IMP + 'jitter.distribution': 'normal',
                                             IMP + 'reorder': 1},
    'bursts: 9 % loss, 10 samples': {IMP + 'loss.p_good_bad': 0.01, IMP + 'loss.p_bad_good': 0.1,
                                     IMP + 'loss.bad': 1.0},
    'outages: 9 % loss, 100 ms': {IMP + 'loss.p_good_bad': 0.001, IMP + 'loss.p_bad_good': 0.01,
                                  IMP + 'loss.bad': 1.0},
    'ramp 0.1 -> 0.2 s (5-15 s)': {IMP + 'profile.times': [5.0, 15.0],
                                   IMP + 'profile.offsets': [0.0, 0.1]},
    'ramp 0.1 -> 0.4 s (5-15 s)': {IMP + 'profile.times': [5.0, 15.0],
                                   IMP + 'profile.offsets': [0.0, 0.3]},
}


def link_view(config: TeleopConfig, n_pub: int) -> tuple[float, float, int, float]:
    """Worst line: share applied, oldest newest sample (ms), watchdog trips, share stale."""
    period = config.publish_every * round(config.dt * 1e9)
    timeout = round(config.safety.remote_timeout * 1e9)
    stamps = np.arange(n_pub, dtype=np.int64) * period
    shares, ages, trips, stale = [], [], 0, []
    for line in (0, 1):
        plan, delay = release_plan(config, line, n_pub)
        kept = plan >= 0 if plan.size else np.ones(n_pub, dtype=bool)
        release = plan if plan.size else stamps + delay
        # The limit follows the base delay (what the side's watchdog knows), not the profile.
        limit = delay + timeout
        age, n = staleness(kept, release, period, limit)
        shares.append(kept.mean())
        ages.append(age * 1e-6)
        trips += n
        stale.append(np.mean(release[kept] - stamps[kept] > limit))
    return min(shares), max(ages), trips, max(stale)


def row(name: str, config: TeleopConfig) -> str:
    """One table row of ``config``'s offline run."""
    r = simulate(config)
    m = r.metrics
    after = r.master.t >= 5.0
    sync = float(np.abs(r.master.q[after] - r.slave.q[after]).max())
    sat = float(r.master['saturated'].mean())
    applied, age, trips, stale = link_view(config, len(r.master.t))
    settle = '-' if m.settling_time is None else f'{m.settling_time:.2f}'
    return (f'| {name} | {m.mean_abs_e1:.4f} | {settle} | {m.rms_tau_m1:.2f} | '
            f'{100 * sat:.2f} | {sync:.4f} | {100 * applied:.1f} | {age:.0f} | {trips} | '
            f'{100 * stale:.1f} |')


def main() -> None:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--config', default='config/teleop.yaml')
    p.add_argument('--gains', default=None)
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--duration', type=float, default=None)
    args = p.parse_args()
    base = load_config(args.config, gains=args.gains, duration=args.duration)
    print(f'gains {base.gains}, delays {base.forward_delay:g} / {base.backward_delay:g} s, '
          f'seed {args.seed}, {base.duration:g} s, remote_timeout '
          f'{base.safety.remote_timeout:g} s')
    print('| case | mean \\|e1\\| rad | settling s | rms tau_m1 N m | saturated % | '
          'max \\|e\\| after 5 s rad | applied % | oldest newest sample ms | watchdog trips | '
          'stale on arrival % |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    for name, values in CASES.items():
        print(row(name, base.with_overrides(**{IMP + 'seed': args.seed}, **values)), flush=True)


if __name__ == '__main__':
    main()
