"""The command line of teleop-launch: what --help shows and loads, the diagnostics switch."""

from __future__ import annotations

import subprocess
import sys

import pytest

from teleop_bringup import cli
from teleop_bringup.dds_env import TRANSPORTS
from teleop_core.schema import GAIN_PRESETS
from teleop_runtime.node_schema import ARM_MODES

HEAVY = ('rclpy', 'numba', 'cvxpy', 'numpy', 'scipy', 'rosbags')


def _help(*argv: str) -> None:
    with pytest.raises(SystemExit) as done:
        cli.parse_args([*argv, '--help'])
    assert done.value.code == 0


def test_help_lists_what_a_user_needs_and_hides_the_measurement_options(
        capsys: pytest.CaptureFixture[str]) -> None:
    _help()
    text = capsys.readouterr().out
    for option in ('--config', '--gains', '--duration', '--bag', '--force', '--arm', '--set',
                   '--domain-id', '--dds-profile', '--diagnostics'):
        assert option in text, option
    for option in ('--transport', '--compare', '--lead', '--arm-latency'):
        assert option not in text, option
    assert 'teleop-launch --diagnostics --help' in text
    _help('--diagnostics')
    text = capsys.readouterr().out
    for option in ('--transport', '--compare', '--lead', '--arm-latency'):
        assert option in text, option


@pytest.mark.parametrize('argv', [['--transport', 'UDPv4'], ['--compare'], ['--lead', '2'],
                                  ['--arm-latency', '0.001']])
def test_measurement_options_need_the_diagnostics_switch(
        argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        cli.parse_args(['--config', 'c.yaml', *argv])
    assert done.value.code == 2  # a usage error, before anything is loaded
    assert f'{argv[0]} needs --diagnostics' in capsys.readouterr().err
    args = cli.parse_args(['--config', 'c.yaml', '--diagnostics', *argv])
    assert args.diagnostics


def test_defaults_are_a_plain_run() -> None:
    args = cli.parse_args(['--config', 'c.yaml'])
    assert not args.diagnostics
    for name, default in cli.DIAGNOSTIC_DEFAULTS.items():
        assert getattr(args, name) == default
    assert args.arm == 'sim'
    assert args.realtime_priority == 10


def test_choices_are_the_ones_of_the_packages() -> None:
    """The parser writes the arm modes out (cheap --help); they must stay the nodes' own."""
    assert cli.ARM_MODES == ARM_MODES
    parser = cli.build_parser(show_diagnostics=True)
    choices = {a.dest: a.choices for a in parser._actions if a.choices}
    assert tuple(choices['gains']) == GAIN_PRESETS
    assert tuple(choices['arm']) == ARM_MODES
    assert tuple(choices['transport']) == TRANSPORTS


def test_help_loads_no_ros_and_no_numerics() -> None:
    """``teleop-launch --help`` answers without rclpy, numba, cvxpy (or numpy) loaded."""
    code = ('import sys\n'
            'from teleop_bringup.launcher import main\n'
            'try:\n'
            "    main(['--help'])\n"
            'except SystemExit:\n'
            '    pass\n'
            f'print(sorted({{m.split(".")[0] for m in sys.modules}} & set({HEAVY!r})))\n')
    out = subprocess.run([sys.executable, '-c', code], check=True, capture_output=True,
                         text=True, timeout=60).stdout
    assert out.strip().splitlines()[-1] == '[]', out


@pytest.mark.parametrize('argv', [['--set', 'timing.publish_rate=0'], ['--gains', 'low',
                                                                         '--duration', '-1']])
def test_a_refused_configuration_loads_neither_solvers_nor_kernels(argv: list[str]) -> None:
    """Exit 2 before the LMI gate: cvxpy, scipy and numba are never imported (2 s here)."""
    from ..teleop_core.cli.loaded_modules import heavy_modules_loaded_by

    code, heavy = heavy_modules_loaded_by('teleop_bringup.launcher',
                                          ['--config', 'config/teleop.yaml', *argv])
    assert code == 2
    assert heavy == set()
