"""The report of a run: node statistics, host stalls, metrics, ``teleop_run.json``.

Every node writes its statistics (rates, CPU time, link figures) to ``<run dir>/<node>.json``
when it stops; the metrics come from the recorded joint states (``teleop_core.report``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from teleop_bringup.errors import NoMetricsError
from teleop_core.config import Side, TeleopConfig
from teleop_core.metrics import GainMetrics
from teleop_core.report import scan_bag
from teleop_core.stalls import StallMonitor, classify_late

__all__ = ['RUN_REPORT', 'bag_metrics', 'compare_offline', 'host_stalls', 'node_stats',
           'print_metrics', 'print_node_stats', 'write_run_report']

RUN_REPORT = 'teleop_run.json'
"""File name of the run report, next to the bag's metadata."""


def node_stats(run_dir: Path) -> dict[str, Any]:
    """The statistics every node wrote, by node name."""
    return {path.stem: json.loads(path.read_text(encoding='utf-8'))
            for path in sorted(run_dir.glob('*.json'))}


def print_node_stats(stats: dict[str, Any]) -> None:
    """One line per node (CPU share, rates, link figures) and the total CPU."""
    for name, st in stats.items():
        cpu = st.get('cpu', {}).get('cpu_share', 0.0)
        if 'remote' in st:
            r = st['remote']
            e = r['delay_error_ms']
            print(f"  {name:10s} cpu {cpu:5.2f}  step {st['step_rate_hz']:7.1f} Hz  publish "
                  f"{st['published'].get('rate_hz', 0.0):7.1f} Hz  remote {r['received']} "
                  f"lost {r['lost']} reordered {r['reordered']}  delay error median "
                  f"{e['median']:.3f} p99 {e['p99']:.3f} max {e['max']:.3f} ms")
        elif name == 'channel':
            for line in ('forward', 'backward'):
                e = st[line]['delivery_error_ms']
                print(f"  channel    cpu {cpu:5.2f}  {line:8s} {st[line]['delivered']} "
                      f"delivered, error median {e['median']:.3f} p99 {e['p99']:.3f} max "
                      f"{e['max']:.3f} ms")
        else:
            print(f'  {name:10s} cpu {cpu:5.2f}')
    total = sum(st.get('cpu', {}).get('cpu_share', 0.0) for st in stats.values())
    print(f'  total      cpu {total:5.2f} cores (CPU time / wall time of each node, summed)')


def host_stalls(monitor: StallMonitor, stats: dict[str, Any], config: TeleopConfig,
                start_ns: int) -> dict[str, Any]:
    """Match each side's late remote samples against the host stalls; print and return it.

    Adds ``late_in_run``, ``late_after_run``, ``late_during_host_stalls`` and
    ``late_unexplained`` to each side's ``remote`` statistics. Only samples due inside the
    scenario window count: the monitor covers it, and what is still in flight when the nodes are
    stopped meets the shutdown, not the run.
    """
    out: dict[str, Any] = monitor.summary()
    stalls = monitor.stalls  # merged and sorted on every access: once here
    out['intervals_ns'] = [list(iv) for iv in stalls[:10_000]]
    per_cpu = ', '.join(f"CPU {c} {v['count']}" for c, v in out['per_cpu'].items())
    print(f"host stalls during the run: {out['count']} over {out['threshold_ms']:g} ms "
          f"({per_cpu}), longest {out['max_ms']:.1f} ms, some CPU stalled for "
          f"{out['total_ms']:.1f} ms in all ({out['scheduling']})")
    window = (start_ns, start_ns + round(config.duration * 1e9))
    for side in Side:
        remote = stats.get(side.value, {}).get('remote')
        if remote is not None:
            _classify_side(side, remote, round(config.delay_to(side) * 1e9), window, stalls)
    return out


def _classify_side(side: Side, remote: dict[str, Any], delay_ns: int, window: tuple[int, int],
                   stalls: list[tuple[int, int]]) -> None:
    """Sort one side's late remote samples into in the run / after it, during stalls / not."""
    late = [(stamp + delay_ns, stamp + delay_ns + round(err_ms * 1e6))
            for stamp, err_ms in remote.get('late', [])]
    inside = [m for m in late if window[0] <= m[0] <= window[1]]
    got = classify_late(inside, stalls)
    remote['late_in_run'] = got.late
    remote['late_after_run'] = len(late) - len(inside)
    remote['late_during_host_stalls'] = got.during_stalls
    remote['late_unexplained'] = got.unexplained
    print(f'  {side.value:6s} remote_state more than 1 ms off during the run: {got.late} of '
          f"{remote['received']}, {got.during_stalls} during host stalls, "
          f'{got.unexplained} otherwise ({len(late) - len(inside)} more after its end)')


def bag_metrics(bag: Path, window: tuple[int, int]) -> GainMetrics:
    """The gain metrics of the joint states recorded inside ``window`` (ns).

    :raises BagError: the bag cannot be opened.
    :raises NoMetricsError: it holds no common master/slave samples (or broke off).
    """
    scanned = scan_bag(bag, window=window)
    if scanned.metrics is None or scanned.error:
        raise NoMetricsError(f'the bag {bag} gives no metrics: '
                             f"{scanned.error or 'no common master/slave samples'}")
    return scanned.metrics


def print_metrics(metrics: GainMetrics) -> None:
    """One line per metric."""
    print(f'metrics over {metrics.samples} common samples:')
    for key, value in metrics.to_dict().items():
        print(f'  {key:28s} {value}')


def compare_offline(config: TeleopConfig, metrics: GainMetrics) -> dict[str, Any]:
    """Run the offline simulator on the same scenario; print and return the comparison."""
    from teleop_core.sim import simulate  # the compiled loop (numba): only for --compare

    offline = simulate(config).metrics
    rel = abs(metrics.mean_abs_e1 - offline.mean_abs_e1) / offline.mean_abs_e1
    print(f'offline teleop-sim mean |e1| {offline.mean_abs_e1:.5f} rad, distributed '
          f'{metrics.mean_abs_e1:.5f} rad: relative difference {rel * 100:.1f} %')
    return {'offline_metrics': offline.to_dict(), 'mean_abs_e1_relative_difference': rel}


def write_run_report(bag: Path, report: dict[str, Any]) -> Path:
    """Write ``report`` as ``<bag>/teleop_run.json``; returns its path."""
    path = bag / RUN_REPORT
    path.write_text(json.dumps(report, indent=2), encoding='utf-8')
    return path
