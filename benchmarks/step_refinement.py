"""Step-size convergence of the offline scenario: mean |e1| and settling per preset and step.

    .venv/bin/python benchmarks/step_refinement.py [--config config/teleop.yaml]

Prints, for each gain preset, the metrics at dt, dt/2, dt/4 (dt from the config) and the relative
change of mean |e1| when the step is halved.
"""

from __future__ import annotations

import argparse

from teleop_core.config import load_config
from teleop_core.schema import GAIN_PRESETS
from teleop_core.sim import simulate


def main() -> None:
    """Run the refinement study and print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--config', default='config/teleop.yaml')
    args = p.parse_args()
    print(f"{'preset':<9} {'dt (s)':>10} {'mean|e1| (rad)':>15} {'change':>8} {'settling (s)':>13}"
          f" {'RMS tau_m1':>11}")
    for preset in GAIN_PRESETS:
        base = load_config(args.config, gains=preset)
        prev = None
        for div in (1, 2, 4):
            cfg = base.with_overrides(**{'timing.dt': base.dt / div})
            m = simulate(cfg).metrics
            change = '' if prev is None else f'{(m.mean_abs_e1 - prev) / prev * 100:+.2f}%'
            settle = 'never' if m.settling_time is None else f'{m.settling_time:.3f}'
            print(f'{preset:<9} {cfg.dt:>10.3g} {m.mean_abs_e1:>15.5f} {change:>8} {settle:>13}'
                  f' {m.rms_tau_m1:>11.2f}')
            prev = m.mean_abs_e1


if __name__ == '__main__':
    main()
