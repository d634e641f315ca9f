"""Run statistics of a node: preallocated event buffers, rates, delay summaries, CPU share.

Every node writes them as JSON (``stats_file``) when it closes; the launcher reads them back.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ['LISTED_MAX', 'CpuClock', 'RateStats', 'listed', 'prefaulted', 'summary', 'write_stats']


def prefaulted(n: int) -> np.ndarray:
    """Return an int64 buffer of ``n`` zeros with every page already touched.

    ``np.zeros`` maps pages lazily; on this VM the first write to each 4 KiB page (every 512
    samples at 1 kHz) cost milliseconds, which showed as a periodic 5 ms delivery stall.
    """
    buf = np.empty(n, dtype=np.int64)
    buf.fill(0)
    return buf


LISTED_MAX = 100_000
"""Most samples :func:`listed` puts into a statistics file."""


def listed(stamps: np.ndarray, values: np.ndarray, where: np.ndarray) -> list[list[float]]:
    """[stamp ns, value] of the samples where ``where`` holds, at most :data:`LISTED_MAX`.

    ``where`` is a boolean mask over the samples or an array of their indices; the lists go into
    the statistics files (late samples, the worst ones) for the launcher to match by stamp.
    """
    idx = np.flatnonzero(where) if where.dtype == bool else where
    return [[int(stamps[i]), float(values[i])] for i in idx[:LISTED_MAX]]


def summary(values: np.ndarray) -> dict[str, float]:
    """Median, p99, max of |values|, the mean, and the fraction with |value| <= 1 (ms)."""
    if values.size == 0:
        return {'count': 0, 'median': 0.0, 'p99': 0.0, 'max': 0.0, 'mean': 0.0,
                'within_1': 1.0}
    a = np.abs(values)
    return {'count': int(values.size), 'median': float(np.median(a)),
            'p99': float(np.percentile(a, 99)), 'max': float(a.max()),
            'mean': float(np.mean(values)), 'within_1': float(np.mean(a <= 1.0))}


class RateStats:
    """Counts events and the intervals between them in a preallocated buffer."""

    def __init__(self, capacity: int = 1 << 19):
        self._stamps = prefaulted(capacity)
        self.count = 0

    def mark(self, t_ns: int) -> None:
        """Record one event at ``t_ns``."""
        if self.count < self._stamps.size:
            self._stamps[self.count] = t_ns
        self.count += 1

    def to_dict(self) -> dict[str, Any]:
        """Count, mean rate and interval statistics (ms)."""
        n = min(self.count, self._stamps.size)
        s = self._stamps[:n]
        if n < 2:
            return {'count': self.count, 'rate_hz': 0.0}
        d = np.diff(s) * 1e-6
        span = (s[-1] - s[0]) * 1e-9
        return {'count': self.count, 'rate_hz': float((n - 1) / span) if span > 0 else 0.0,
                'interval_ms': {'median': float(np.median(d)),
                                'p99': float(np.percentile(d, 99)), 'max': float(d.max())}}


class CpuClock:
    """Process CPU time and wall time since construction."""

    def __init__(self) -> None:
        self.cpu0 = time.process_time()
        self.wall0 = time.monotonic()

    def to_dict(self) -> dict[str, float]:
        """CPU seconds, wall seconds and their ratio (share of one core)."""
        cpu = time.process_time() - self.cpu0
        wall = time.monotonic() - self.wall0
        return {'cpu_s': cpu, 'wall_s': wall, 'cpu_share': cpu / wall if wall > 0 else 0.0}


def write_stats(path: str, stats: dict[str, Any]) -> None:
    """Write ``stats`` as JSON to ``path`` (nothing when ``path`` is empty)."""
    if path:
        Path(path).write_text(json.dumps(stats, indent=2, sort_keys=True), encoding='utf-8')
