"""The run report: late samples against host stalls, node statistics, metrics (no DDS)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from teleop_bringup.errors import NoMetricsError
from teleop_bringup.run_report import (
    RUN_REPORT,
    bag_metrics,
    host_stalls,
    node_stats,
    print_node_stats,
    write_run_report,
)
from teleop_core.bag import BagError, write_sim_bag
from teleop_core.config import Side, TeleopConfig
from teleop_core.sim import simulate
from teleop_core.stalls import StallMonitor

MS = 1_000_000


def _monitor(stalls: list[tuple[int, int]]) -> StallMonitor:
    """A monitor that saw these stalls on CPU 0 (never started: no threads, no timing)."""
    monitor = StallMonitor(cpus=[0])
    monitor.per_cpu[0] = list(stalls)
    monitor.counts[0] = len(stalls)
    return monitor


def test_late_samples_are_split_by_window_and_by_host_stalls(
        config: TeleopConfig, capsys: pytest.CaptureFixture[str]) -> None:
    start = 1_000 * MS
    end = start + round(config.duration * 1e9)
    delay = round(config.delay_to(Side.MASTER) * 1e9)
    stall = (start + 500 * MS, start + 510 * MS)
    # Stamps whose due time (stamp + delay) falls: in a stall, outside it, after the run.
    late = [[stall[0] - delay + 2 * MS, 3.0],
            [start + 100 * MS - delay, 2.0],
            [end + 50 * MS - delay, 5.0]]
    stats = {'master': {'remote': {'received': 1000, 'late': late}}, 'channel': {}}
    out = host_stalls(_monitor([stall]), stats, config, start)
    remote = stats['master']['remote']
    assert remote['late_in_run'] == 2
    assert remote['late_after_run'] == 1
    assert remote['late_during_host_stalls'] == 1
    assert remote['late_unexplained'] == 1
    assert out['count'] == 1
    assert out['intervals_ns'] == [list(stall)]
    text = capsys.readouterr().out
    assert 'host stalls during the run: 1 over 0.5 ms' in text
    assert 'master remote_state more than 1 ms off during the run: 2 of 1000' in text


def test_node_statistics_are_read_back_by_node_name(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    side = {'cpu': {'cpu_share': 0.25}, 'step_rate_hz': 4000.0, 'published': {'rate_hz': 1000.0},
            'remote': {'received': 10, 'lost': 0, 'reordered': 0,
                       'delay_error_ms': {'median': 0.1, 'p99': 0.2, 'max': 0.3}}}
    line = {'delivered': 10, 'delivery_error_ms': {'median': 0.1, 'p99': 0.2, 'max': 0.3}}
    channel = {'cpu': {'cpu_share': 0.5}, 'forward': line, 'backward': line}
    for name, st in (('master', side), ('channel', channel), ('operator', {})):
        (tmp_path / f'{name}.json').write_text(json.dumps(st))
    stats = node_stats(tmp_path)
    assert stats == {'channel': channel, 'master': side, 'operator': {}}
    print_node_stats(stats)
    text = capsys.readouterr().out
    assert 'master     cpu  0.25  step  4000.0 Hz' in text
    assert 'channel    cpu  0.50  backward 10 delivered' in text
    assert 'total      cpu  0.75 cores' in text


def test_a_missing_bag_has_no_metrics(tmp_path: Path) -> None:
    with pytest.raises(BagError):
        bag_metrics(tmp_path / 'none', (0, 1))


def test_metrics_come_from_the_samples_inside_the_window(config: TeleopConfig,
                                                        tmp_path: Path) -> None:
    """A short offline run as the bag: metrics inside its window, none in a later one."""
    short = config.with_overrides(**{'scenario.duration': 0.5})
    bag = write_sim_bag(simulate(short), tmp_path / 'bag')
    metrics = bag_metrics(bag, (0, round(0.5e9)))
    assert metrics.samples > 0.9 * 0.5 * short.publish_rate
    with pytest.raises(NoMetricsError, match=f'the bag {bag} gives no metrics'):
        bag_metrics(bag, (10**12, 2 * 10**12))


def test_run_report_lands_beside_the_bag(tmp_path: Path) -> None:
    path = write_run_report(tmp_path, {'gains': 'low'})
    assert path == tmp_path / RUN_REPORT
    assert json.loads(path.read_text()) == {'gains': 'low'}
