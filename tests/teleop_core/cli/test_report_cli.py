"""The teleop-report command line."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from teleop_core.cli.report import main
from teleop_core.cli.sim import main as sim_main
from teleop_core.config import load_config

from ...conftest import DEFAULT_CONFIG


@pytest.fixture(scope='module')
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp('runs')
    out = {}
    for gains in ('low', 'baseline'):
        out[gains] = root / gains
        assert sim_main(['--config', str(DEFAULT_CONFIG), '--gains', gains, '--duration', '4',
                         '--bag', str(out[gains]), '--no-progress']) == 0
    return out


def test_info_lists_topics_and_run_configuration(bags: dict[str, Path],
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['info', str(bags['low'])]) == 0
    out = capsys.readouterr().out
    assert '/master/joint_states' in out
    assert 'sensor_msgs/msg/JointState' in out
    assert 'teleop.gains = low' in out
    assert main(['info', str(bags['low']), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['storage'] == 'mcap'
    assert doc['duration_s'] == pytest.approx(4.0, abs=0.01)


def test_metrics_json(bags: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['metrics', str(bags['baseline']), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['metrics']['samples'] == 4000
    # The channel delivers one sample period early; the interpolation reads one period late.
    line = load_config(DEFAULT_CONFIG).line_delay_to('slave')
    assert line == pytest.approx(0.099)
    assert doc['delay']['to_slave']['median_ms'] == pytest.approx(line * 1e3)
    assert doc['error'] is None


def test_compare_and_plot(bags: dict[str, Path], tmp_path: Path,
                          capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['compare', str(bags['low']), str(bags['baseline']), '--out',
                 str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert 'low' in out
    assert 'baseline' in out
    assert (tmp_path / 'gain_study.png').stat().st_size > 10_000
    assert main(['plot', str(bags['low']), '--out', str(tmp_path / 'p')]) == 0
    assert len(list((tmp_path / 'p').glob('*.png'))) == 4


def test_damaged_bag_exits_2_after_reporting(bags: dict[str, Path], tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    cut = tmp_path / 'cut'
    shutil.copytree(bags['baseline'], cut)
    mcap = next(cut.glob('*.mcap'))
    os.truncate(mcap, mcap.stat().st_size // 2)
    assert main(['metrics', str(cut)]) == 2
    captured = capsys.readouterr()
    assert 'mean |e1|' in captured.out      # what was readable is still reported
    assert 'truncated or corrupted' in captured.err
    assert main(['info', str(tmp_path / 'nothing')]) == 2
    assert main(['export', str(cut), '--csv', str(tmp_path / 'csv')]) == 2
    assert (tmp_path / 'csv' / 'master__joint_states.csv').exists()
