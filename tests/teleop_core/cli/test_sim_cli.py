"""The teleop-sim command line."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from teleop_core.cli.sim import main

from ...conftest import DEFAULT_CONFIG

CFG = str(DEFAULT_CONFIG)


def test_json_has_the_documented_keys(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['--config', CFG, '--duration', '5', '--json', '--no-progress']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['gains'] == 'baseline'
    assert doc['duration_s'] == 5.0
    assert set(doc['metrics']) == {
        'mean_abs_e1', 'mean_abs_e2', 'max_abs_e1_after_settling', 'max_abs_e2_after_settling',
        'settling_time', 'rms_tau_m1', 'peak_tau_m1', 'samples'}
    assert doc['metrics']['samples'] == 5000


def test_figures_are_written(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['--config', CFG, '--duration', '2', '--gains', 'low', '--out', str(tmp_path),
                 '--no-progress']) == 0
    out = capsys.readouterr().out
    assert 'gains low' in out
    for name in ('tracking.png', 'estimates.png', 'torques.png'):
        img = mpimg.imread(tmp_path / name)
        assert img.shape[0] > 300
        assert np.std(img) > 0.01  # not a blank canvas


@pytest.mark.parametrize('argv', [
    ['--set', 'gain_presets.low.k=-5'],
    ['--set', 'bogus=1'],
    ['--config', '/nonexistent.yaml'],
    ['study', 'delays'],
])
def test_bad_input_exits_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['--config', CFG, *argv] if argv[0] != 'study' else argv) == 2
    assert 'error' in capsys.readouterr().err


def test_existing_bag_directory_is_refused_before_running(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / 'bag').mkdir()
    assert main(['--config', CFG, '--duration', '1', '--bag', str(tmp_path / 'bag')]) == 2
    assert 'exists already' in capsys.readouterr().err


def test_bad_argument_exits_2() -> None:
    with pytest.raises(SystemExit) as exc:
        main(['--gains', 'medium'])
    assert exc.value.code == 2


def test_study_gains_prints_table_next_to_paper(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['study', 'gains', '--config', CFG, '--duration', '6', '--no-progress',
                 '--out', str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for name in ('low', 'baseline', 'high'):
        assert name in out
    assert '0.047' in out
    assert '0.015' in out
    assert 'Comment:' in out
    assert (tmp_path / 'gain_study.png').stat().st_size > 10_000


def test_a_diverging_arm_is_one_line_and_exit_3(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(['--config', CFG, '--duration', '1', '--no-progress',
                 '--set', 'master.arm.link_masses=[0.001, 0.001]',
                 '--set', 'master.impedance.mass=0.0'])
    err = capsys.readouterr().err
    assert code == 3
    assert err.count('\n') == 1
    assert err.startswith('teleop-sim: error: the simulated master arm diverged')


def test_a_huge_duration_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['--config', CFG, '--duration', '1e6', '--no-progress']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1
    assert "'scenario.duration' = 1e+06 s" in err
