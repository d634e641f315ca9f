"""Speed and memory of teleop-report on offline bags of growing length.

    .venv/bin/python benchmarks/bench_report.py [--durations 25,100]

For each duration: writes an offline run to a temporary bag (teleop-sim --bag), then prints the
bag size, the wall time of one metrics scan and of one scan with plot series, and the peak Python
heap of each (tracemalloc, in a second, untimed scan). Streaming means the peak stays flat as the
bag grows.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import tracemalloc
from pathlib import Path

from teleop_core.bag import write_sim_bag
from teleop_core.config import load_config
from teleop_core.report import scan_bag
from teleop_core.sim import simulate


def _measure(path: Path, series: bool) -> tuple[float, float]:
    # Timed without tracemalloc (it slows Python down several times), then traced once.
    t0 = time.perf_counter()
    scan_bag(path, series=series)
    wall = time.perf_counter() - t0
    tracemalloc.start()
    scan_bag(path, series=series)
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    return wall, peak


def main() -> None:
    """Run the benchmark and print its figures."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--config', default='config/teleop.yaml')
    p.add_argument('--durations', default='25,100')
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for duration in (float(d) for d in args.durations.split(',')):
            config = load_config(args.config, duration=duration)
            path = Path(tmp) / f'run{duration:g}'
            write_sim_bag(simulate(config), path)
            size = sum(f.stat().st_size for f in path.iterdir()) / 2**20
            m_wall, m_peak = _measure(path, series=False)
            s_wall, s_peak = _measure(path, series=True)
            print(f'{duration:>6g} s bag, {size:6.1f} MiB: metrics {m_wall:5.2f} s, peak heap '
                  f'{m_peak:5.1f} MiB; with plot series {s_wall:5.2f} s, peak heap '
                  f'{s_peak:5.1f} MiB')


if __name__ == '__main__':
    main()
