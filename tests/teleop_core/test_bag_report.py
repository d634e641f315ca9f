"""Bags of offline runs: round trip, metrics from the bag alone, damaged bags, figures, CSV."""

from __future__ import annotations

import csv
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from teleop_core.bag import BagError, BagReader, stamp_ns, write_sim_bag
from teleop_core.config import TeleopConfig
from teleop_core.plots import gain_study_figure, run_figures
from teleop_core.report import export_csv, scan_bag
from teleop_core.sim import SimResult, simulate
from teleop_core.topics import CONTROLLER_STATE_FIELDS, RUN_TOPICS


@pytest.fixture(scope='module')
def run(config: TeleopConfig) -> SimResult:
    return simulate(config.with_overrides(**{'scenario.duration': 6.0}))


@pytest.fixture(scope='module')
def bag(run: SimResult, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp('bags') / 'offline'
    write_sim_bag(run, path, custom={'teleop.gains': run.config.gains})
    return path


def test_round_trip_values_identical(run: SimResult, bag: Path) -> None:
    """Every published sample reads back with the same stamp and values."""
    got: dict[str, list[tuple[int, np.ndarray]]] = {'master': [], 'slave': []}
    ctrl = []
    with BagReader(bag) as reader:
        assert {t.name for t in reader.info().topics} == {'/' + t for t in RUN_TOPICS}
        for topic, _, msg in reader.messages(['master/joint_states', 'slave/joint_states',
                                              'slave/controller_state']):
            if topic.endswith('controller_state'):
                ctrl.append(np.asarray(msg.data))
                continue
            row = np.concatenate([msg.position, msg.velocity, msg.effort])
            got[topic.split('/')[0]].append((stamp_ns(msg), row))
    for side, log in (('master', run.master), ('slave', run.slave)):
        stamps = np.array([s for s, _ in got[side]])
        np.testing.assert_array_equal(stamps, np.round(log.t * 1e9).astype(np.int64))
        np.testing.assert_array_equal(np.array([r for _, r in got[side]]), log.data[:, 1:7])
    ctrl_arr = np.array(ctrl)
    every = round(run.config.publish_rate / 50.0)
    rows = run.slave.data[::every]
    assert ctrl_arr.shape == (rows.shape[0], len(CONTROLLER_STATE_FIELDS))
    np.testing.assert_array_equal(ctrl_arr[:, CONTROLLER_STATE_FIELDS.index('theta_hat')],
                                  rows[:, 11])


def test_metrics_from_the_bag_equal_the_simulator(run: SimResult, bag: Path) -> None:
    report = scan_bag(bag)
    assert report.error is None
    assert report.metrics is not None
    ours, ref = report.metrics.to_dict(), run.metrics.to_dict()
    assert ours.keys() == ref.keys()
    for key, value in ref.items():
        assert ours[key] == pytest.approx(value, rel=1e-12, abs=1e-12), key
    # What the channel delivered: the delay less the reconstruction's lead.
    for key, delay in (('to_slave', run.config.line_delay_to('slave')),
                       ('to_master', run.config.line_delay_to('master'))):
        d = report.delays[key]
        assert d.median_ms == d.max_ms == d.min_ms == pytest.approx(delay * 1e3)
    assert report.remote_lost == {'master': 0, 'slave': 0}
    assert all(js['lost'] == 0 and js['reordered'] == 0 for js in report.joint_states.values())
    share = report.saturation_share['master']
    assert share is not None
    assert 0.0 < share < 0.05


def test_samples_missing_before_the_first_recorded_one_are_counted(run: SimResult,
                                                                    bag: Path) -> None:
    """A stream that starts after the scenario start is reported, one sample per period."""
    end = round(run.config.duration * 1e9)
    period = round(1e9 / run.config.publish_rate)
    on_time = scan_bag(bag, window=(0, end))
    assert {js['missing_at_start'] for js in on_time.joint_states.values()} == {0}
    # The same bag seen from a start five periods (and a fraction) earlier.
    early = scan_bag(bag, window=(-5 * period - period // 2, end))
    assert {js['missing_at_start'] for js in early.joint_states.values()} == {5}
    late = scan_bag(bag, window=(3 * period, end))  # recorded before the start: nothing missing
    assert {js['missing_at_start'] for js in late.joint_states.values()} == {0}


def _truncate(src: Path, dst: Path, fraction: float) -> Path:
    shutil.copytree(src, dst)
    mcap = next(dst.glob('*.mcap'))
    os.truncate(mcap, int(mcap.stat().st_size * fraction))
    return dst


def test_truncated_bag_reports_what_was_readable(bag: Path, tmp_path: Path) -> None:
    cut = _truncate(bag, tmp_path / 'cut', 0.5)
    report = scan_bag(cut)
    assert report.error is not None
    assert 'truncated or corrupted' in report.error
    assert report.metrics is not None
    full = scan_bag(bag).metrics
    assert full is not None
    assert 0 < report.metrics.samples < full.samples
    with BagReader(cut) as reader:
        assert reader.damaged is not None


def test_corrupted_bytes_and_non_bags(bag: Path, tmp_path: Path) -> None:
    bad = tmp_path / 'bad'
    shutil.copytree(bag, bad)
    mcap = next(bad.glob('*.mcap'))
    data = bytearray(mcap.read_bytes())
    third = len(data) // 3
    data[third:third + 4000] = b'\xab' * 4000
    mcap.write_bytes(bytes(data))
    report = scan_bag(bad)
    assert report.error is not None
    assert report.metrics is not None  # the part before the damage
    with pytest.raises(BagError, match='no bag'):
        scan_bag(tmp_path / 'missing')
    empty = tmp_path / 'empty'
    empty.mkdir()
    with pytest.raises(BagError):
        scan_bag(empty)


def test_figures_have_the_expected_axes_and_data(bag: Path) -> None:
    report = scan_bag(bag, series=True, max_points=1000)
    run = report.signals()
    assert 500 <= run.t.size <= 1000          # decimated to the requested size
    figs = run_figures(run)
    assert set(figs) == {'tracking', 'estimates', 'torques', 'operator_force'}
    tracking = figs['tracking'].axes
    assert [a.get_ylabel() for a in tracking[2:]] == ['e1 = q_m1 - q_s1 (rad)',
                                                     'e2 = q_m2 - q_s2 (rad)']
    for fig in figs.values():
        for ax in fig.axes:
            assert ax.lines, ax.get_title()
            assert all(len(line.get_xdata()) > 10 for line in ax.lines)
    assert 'gains baseline' in figs['tracking'].texts[0].get_text()
    study = gain_study_figure([run, run])
    assert [a.get_ylabel() for a in study.axes] == ['e1 (rad)', 'tau_m1 (N m)']
    assert all(len(a.lines) == 2 for a in study.axes)


def test_csv_export(run: SimResult, bag: Path, tmp_path: Path) -> None:
    paths, error = export_csv(bag, tmp_path / 'csv')
    assert error is None
    assert set(paths) == set(RUN_TOPICS)
    with paths['master/joint_states'].open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == run.master.data.shape[0]
    assert {'bag_time_ns', 'header.stamp.sec', 'position[0]', 'effort[1]'} <= set(rows[0])
    assert float(rows[10]['position[0]']) == pytest.approx(run.master.q[10, 0], rel=1e-15)


def test_losses_are_counted_from_the_stamps_not_the_log_time() -> None:
    """A sample never received before a later one arrived is lost; a lagging recorder is not.

    The recorder's take of remote_state lags: the bag ends 1 s after the last remote sample it
    holds, while the joint states go on; those samples were in flight in the recorder, not lost.
    One sample missing from the middle of the stream is lost.
    """
    from types import SimpleNamespace

    from teleop_core.bag import BagInfo
    from teleop_core.report import _Scanner

    def msg(stamp: int) -> SimpleNamespace:
        return SimpleNamespace(header=SimpleNamespace(
            stamp=SimpleNamespace(sec=stamp // 10**9, nanosec=stamp % 10**9)))

    info = BagInfo('bag', 'mcap', 0, 0, 0, (), {})
    scan = _Scanner(info, series=False, max_points=0, window=None)
    period, delay = 1_000_000, 100_000_000
    stamps = [k * period for k in range(2000)]
    for st in stamps[:900]:
        scan.feed('master/joint_states', st, msg(st))
        if st != stamps[500]:  # lost in the middle
            scan.feed('slave/remote_state', st + delay, msg(st))
    for st in stamps[900:]:  # recorded on time; their remote samples not yet taken at the end
        scan.feed('master/joint_states', st, msg(st))
    report = scan.finish(info, None)
    assert report.remote_lost == {'master': 0, 'slave': 1}


def test_an_impaired_offline_bag_holds_the_impaired_deliveries(config: TeleopConfig,
                                                              tmp_path: Path) -> None:
    """Lost samples are missing from remote_state, late ones are late by their extra delay."""
    from teleop_core.report import scan_bag
    from teleop_core.topics import CUSTOM_IMPAIRMENT, run_metadata

    imp = 'channel.impairment.'
    cfg = config.with_overrides(**{'scenario.duration': 1.0, imp + 'loss.good': 0.05,
                                   imp + 'jitter.bound': 0.01, imp + 'seed': 9})

    def bag(c: TeleopConfig, name: str) -> Path:
        meta = run_metadata(c, config_path='-', certified='true', source='test')
        return write_sim_bag(simulate(c), tmp_path / name, custom=meta)

    clean = scan_bag(bag(config.with_overrides(**{'scenario.duration': 1.0}), 'clean'))
    lossy = scan_bag(bag(cfg, 'lossy'))
    assert '"seed": 9' in lossy.info.custom[CUSTOM_IMPAIRMENT]
    assert clean.remote_lost == {'master': 0, 'slave': 0}
    assert clean.late == {'master': 0, 'slave': 0}
    for side in ('master', 'slave'):
        assert 20 < lossy.remote_lost[side] < 90  # about 5 % of 900 samples in flight-free time
        assert lossy.late[side] > 100
        assert lossy.lateness[f'to_{side}'].max_ms <= 10.0 + 1e-3
