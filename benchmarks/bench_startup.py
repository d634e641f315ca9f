"""Benchmark of the command-line start-up: whole-process wall time of each command.

Each command runs as a fresh process (``python -m <module> ...``, the code the console scripts
load), once untimed to warm the numba cache and the OS file cache, then ``--repeat`` times; the
median is printed, next to a bare interpreter for reference. ``--help`` and bad input must not
import the solver stack (cvxpy), the plots (matplotlib) or numba.

    .venv/bin/python benchmarks/bench_startup.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = 'config/teleop.yaml'

COMMANDS: tuple[tuple[str, list[str]], ...] = (
    ('python -c pass (interpreter)', ['-c', 'pass']),
    ('teleop-sim --help', ['-m', 'teleop_core.cli.sim', '--help']),
    ('teleop-lmi --help', ['-m', 'teleop_lmi.cli', '--help']),
    ('teleop-report --help', ['-m', 'teleop_core.cli.report', '--help']),
    ('teleop-launch --help', ['-m', 'teleop_bringup.launcher', '--help']),
    ('teleop-launch, bad value (exit 2)', ['-m', 'teleop_bringup.launcher', '--config', CONFIG,
                                           '--set', 'timing.publish_rate=0']),
    ('teleop-sim, missing config (exit 2)', ['-m', 'teleop_core.cli.sim', '--config',
                                             'missing.yaml']),
    ('teleop-lmi certify, missing config (exit 2)', ['-m', 'teleop_lmi.cli', 'certify',
                                                     '--config', 'missing.yaml']),
    (f'teleop-lmi certify --config {CONFIG}', ['-m', 'teleop_lmi.cli', 'certify', '--config',
                                               CONFIG]),
    (f'teleop-sim --config {CONFIG} --duration 1', ['-m', 'teleop_core.cli.sim', '--config',
                                                    CONFIG, '--duration', '1',
                                                    '--no-progress']),
)


def _wall(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *args], cwd=ROOT, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, check=False)
    return time.perf_counter() - t0


def main() -> None:
    """Run every command and print the median wall time."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--repeat', type=int, default=5)
    args = p.parse_args()
    print(f'median of {args.repeat} fresh processes, {sys.executable}')
    for name, argv in COMMANDS:
        _wall(argv)
        walls = [_wall(argv) for _ in range(args.repeat)]
        print(f'{name:52s} {statistics.median(walls):6.2f} s  (min {min(walls):.2f} s)')


if __name__ == '__main__':
    main()
