"""The gain table of the default configuration against the continuous reference of the same loop.

    .venv/bin/python benchmarks/gain_table.py [--config config/teleop.yaml]    # about 40 s

For each gain preset: the default run (1 kHz link, ``timing.reconstruction`` of the file), the
reference (the same loop with the link sampled at 8 kHz, half the step, the samples held) and the
default run with the samples held (``zoh``). Prints mean |e1|, settling time, RMS tau_m1, the
share of published samples after 1 s with a saturated joint (worst side), the largest |tau| after
5 s, and the differences to the reference.
"""

from __future__ import annotations

import argparse

import numpy as np

from teleop_core.config import TeleopConfig, load_config
from teleop_core.schema import GAIN_PRESETS
from teleop_core.sim import SimResult, simulate

REFERENCE = {'timing.dt': 1.25e-4, 'timing.publish_rate': 8000.0, 'timing.reconstruction': 'zoh'}
"""The continuous reference; it agrees with dt = 6.25e-5 s / 16 kHz to 0.15 % (sampled_link.md)."""


def _late(r: SimResult) -> tuple[float, float]:
    """(saturated share after 1 s, largest |tau| after 5 s), worst side."""
    sat = max(float(np.mean(log['saturated'][log.t > 1.0])) for log in (r.master, r.slave))
    tau = max(float(np.max(np.abs(log.tau[log.t > 5.0]))) for log in (r.master, r.slave))
    return sat, tau


def _row(preset: str, label: str, r: SimResult, ref: SimResult) -> str:
    m, mr = r.metrics, ref.metrics
    sat, tau = _late(r)
    d_e1 = (m.mean_abs_e1 / mr.mean_abs_e1 - 1.0) * 100
    settle = m.settling_time if m.settling_time is not None else float('nan')
    d_set = (settle / mr.settling_time - 1.0) * 100 if mr.settling_time else float('nan')
    return (f'{preset:<9} {label:<12} {m.mean_abs_e1:>9.5f} {d_e1:>+7.2f}% {settle:>7.3f} '
            f'{d_set:>+7.2f}% {m.rms_tau_m1:>7.2f} {sat * 100:>8.3f} {tau:>8.1f}')


def table(config: TeleopConfig) -> list[str]:
    """The rows of every preset: default, reference, hold."""
    rows = [f"{'preset':<9} {'run':<12} {'mean|e1|':>9} {'d_e1':>8} {'settle':>7} {'d_set':>8} "
            f"{'rms_tau':>7} {'sat%>1s':>8} {'|tau|>5s':>8}"]
    for preset in GAIN_PRESETS:
        c = config.with_overrides(gains=preset)
        ref = simulate(c.with_overrides(**REFERENCE))
        rows.append(_row(preset, c.reconstruction, simulate(c), ref))
        rows.append(_row(preset, 'reference', ref, ref))
        rows.append(_row(preset, 'zoh', simulate(c.with_overrides(
            **{'timing.reconstruction': 'zoh'})), ref))
    return rows


def main() -> None:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--config', default='config/teleop.yaml')
    args = p.parse_args()
    print('\n'.join(table(load_config(args.config))))


if __name__ == '__main__':
    main()
