"""Benchmark of the compiled inner loop and the offline scenario.

Prints: microseconds per side step (arm RK4 step plus controller, one side, through
SideStepper.advance), the wall time of the full closed loop (both sides and the channel) for the
configured scenario (25 s baseline by default), and its speed relative to real time.

    .venv/bin/python benchmarks/bench_sim.py [--config config/teleop.yaml] [--repeat 7]
"""

from __future__ import annotations

import argparse
import statistics
import time

from teleop_core.config import Side, load_config
from teleop_core.sim import simulate
from teleop_core.stepper import SideStepper


def main() -> None:
    """Run the benchmark and print its figures."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--config', default='config/teleop.yaml')
    p.add_argument('--gains', default=None)
    p.add_argument('--repeat', type=int, default=7)
    args = p.parse_args()
    config = load_config(args.config, gains=args.gains)

    t0 = time.perf_counter()
    simulate(config.with_overrides(**{'scenario.duration': 0.01}))
    warmup = time.perf_counter() - t0

    n = 200_000
    per_step = []
    for _ in range(args.repeat):
        stepper = SideStepper(config, Side.SLAVE)
        t0 = time.perf_counter()
        stepper.advance(n)
        per_step.append((time.perf_counter() - t0) / n * 1e6)

    walls = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        simulate(config)
        walls.append(time.perf_counter() - t0)
    wall = statistics.median(walls)
    steps = config.n_steps
    print(f'config: {args.config} gains={config.gains} dt={config.dt:g} s '
          f'duration={config.duration:g} s ({steps} steps per side)')
    print(f'first call (compile or cache load): {warmup:.2f} s')
    print(f'side step (RK4 + controller): median {statistics.median(per_step):.2f} us, '
          f'min {min(per_step):.2f} us over {args.repeat} x {n} steps')
    print(f'closed loop, both sides + channel: median {wall:.3f} s, min {min(walls):.3f} s '
          f'over {args.repeat} runs ({wall / (2 * steps) * 1e6:.2f} us per side step)')
    print(f'real-time factor: {config.duration / wall:.0f}x faster than real time')


if __name__ == '__main__':
    main()
