"""Benchmark of teleop-lmi: one certify call, one sweep of 6 delays, one max-delay (warm).

Run: ``python benchmarks/bench_lmi.py [--config config/teleop.yaml] [--gains baseline]``.
Targets: certify < 0.3 s warm, max-delay < 2 s.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

from teleop_core.config import load_config
from teleop_lmi import certify, max_delay, sweep

ROOT = Path(__file__).resolve().parents[1]


def _best(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--config', default=str(ROOT / 'config' / 'teleop.yaml'))
    parser.add_argument('--gains', default=None)
    parser.add_argument('--repeat', type=int, default=3)
    args = parser.parse_args()
    cfg = load_config(args.config, gains=args.gains)
    t0 = time.perf_counter()
    certify(cfg)
    cold = time.perf_counter() - t0
    delays = [0.05, 0.1, 0.15, 0.2, 0.256, 0.3]
    rows = [
        ('certify (cold, first call in process)', cold, None),
        ('certify (warm, best of repeats)', _best(lambda: certify(cfg), args.repeat), 0.3),
        ('sweep of 6 delays', _best(lambda: sweep(cfg, delays), 1), None),
        ('max-delay', _best(lambda: max_delay(cfg), max(1, args.repeat - 1)), 2.0),
    ]
    print(f'gains {cfg.gains}')
    for name, secs, target in rows:
        verdict = 'ok' if target is not None and secs < target else 'MISSED'
        goal = '' if target is None else f'  (target < {target:g} s: {verdict})'
        print(f'{name:40s} {secs:7.3f} s{goal}')


if __name__ == '__main__':
    main()
