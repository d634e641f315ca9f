"""The steps of teleop-launch one by one, without DDS.

What is refused before any process starts, what the started nodes get, and the exit code of
each way a run ends.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from teleop_bringup import steps
from teleop_bringup.cli import EXIT_CONFIG, EXIT_DIED, EXIT_REFUSED, EXIT_STOP, main, parse_args
from teleop_bringup.dds_env import DOMAIN_ENV, RANGE_ENV
from teleop_bringup.errors import NotCertifiedError
from teleop_bringup.processes import NodeProcess
from teleop_bringup.supervise import RunOutcome
from teleop_runtime.runner import RT_PRIORITY_ENV

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / 'config' / 'teleop.yaml'
UNCERTIFIED = ['--set', 'channel.forward_delay=1.0', '--set', 'channel.backward_delay=1.0']


@pytest.fixture
def no_process(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Fail the test if a node process would start; otherwise record nothing."""
    started: list[str] = []

    def refuse(self: NodeProcess, env: object) -> None:
        started.append(self.name)
        raise AssertionError(f'{self.name} started')

    monkeypatch.setattr(NodeProcess, 'start', refuse)
    return started


@pytest.mark.parametrize(('argv', 'message'), [
    (['--set', 'channel.forward_delay=-1'], 'channel.forward_delay'),
    (['--set', 'no.such.key=1'], 'no.such.key'),
    (['--duration', '-3'], 'scenario.duration'),
])
def test_bad_configuration_exits_2_before_the_gate_and_any_process(
        argv: list[str], message: str, no_process: list[str],
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['--config', str(CONFIG), *argv]) == EXIT_CONFIG
    out = capsys.readouterr()
    assert 'teleop-launch: configuration error' in out.err
    assert message in out.err
    assert 'LMI gate' not in out.out
    assert not no_process


def test_missing_configuration_file_exits_2(tmp_path: Path, no_process: list[str],
                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['--config', str(tmp_path / 'none.yaml')]) == EXIT_CONFIG
    assert 'configuration error' in capsys.readouterr().err


def test_gate_refuses_uncertified_delays_with_exit_1(no_process: list[str],
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(NotCertifiedError):
        steps.prepare(parse_args(['--config', str(CONFIG), *UNCERTIFIED]))
    assert main(['--config', str(CONFIG), *UNCERTIFIED]) == EXIT_REFUSED
    out = capsys.readouterr()
    assert 'LMI gate: NOT CERTIFIED' in out.out
    assert 'refusing to start: the configured delays are not certified' in out.err
    assert 'starting' not in out.out
    assert not no_process


def test_forced_run_is_prepared_with_the_warning(capsys: pytest.CaptureFixture[str]) -> None:
    prep = steps.prepare(parse_args(['--config', str(CONFIG), '--force', *UNCERTIFIED]))
    assert not prep.gate.certified
    assert 'WARNING: FORCED RUN' in capsys.readouterr().err
    assert 'teleop.certified=false' in prep.custom_data
    assert any(c.startswith('teleop.warning=WARNING: FORCED RUN') for c in prep.custom_data)
    # A certified run carries no warning.
    prep = steps.prepare(parse_args(['--config', str(CONFIG)]))
    assert prep.gate.certified
    assert 'teleop.certified=true' in prep.custom_data
    assert not any(c.startswith('teleop.warning') for c in prep.custom_data)
    assert 'teleop.source=teleop-launch' in prep.custom_data


def test_existing_bag_directory_exits_2_before_any_process(
        tmp_path: Path, no_process: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / 'bag'
    bag.mkdir()
    assert main(['--config', str(CONFIG), '--bag', str(bag)]) == EXIT_CONFIG
    assert f'bag directory {bag} exists already' in capsys.readouterr().err
    assert not no_process


def test_start_gives_every_node_its_domain_packages_and_priority(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    envs: dict[str, dict[str, str]] = {}
    monkeypatch.setattr(NodeProcess, 'start', lambda self, env: envs.setdefault(self.name, env))
    monkeypatch.setattr(NodeProcess, 'pid', 1234)
    monkeypatch.setattr('teleop_core.stepper.warm_kernels', lambda config: None)
    monkeypatch.delenv(RANGE_ENV, raising=False)
    # low: the preset the driver certificate passes at the default 1 kHz driver
    prep = steps.prepare(parse_args(['--config', str(CONFIG), '--domain-id', '17',
                                     '--arm', 'driver', '--gains', 'low']))
    started = steps.start(prep)
    out = capsys.readouterr().out
    assert f'starting {len(started.procs)} nodes on ROS_DOMAIN_ID=17' in out
    assert list(envs) == [p.name for p in started.procs]  # every node, in start order
    assert {'master_arm', 'slave_arm'} <= set(envs)
    for name, env in envs.items():
        assert f'  started {name} (pid 1234)' in out
        assert env[DOMAIN_ENV] == '17'
        assert env[RANGE_ENV] == 'LOCALHOST'
        assert env[RT_PRIORITY_ENV] == '10'
        # This checkout's packages come first, so the nodes run the launcher's code.
        assert env['PYTHONPATH'].split(os.pathsep)[0] == str(REPO / 'src' / 'teleop_bringup')
    assert started.monitor is None  # the host-stall monitor is a diagnostics option
    assert started.bag.parent == started.run_dir  # no --bag: a temporary one
    steps.clean_up(started)
    assert not started.run_dir.exists()


def _ended(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, outcome: RunOutcome,
           codes: dict[str, int]) -> None:
    """Make start and run a stand-in run that ended with ``outcome`` and these exit codes."""
    procs = []
    for name, code in codes.items():
        proc = NodeProcess(name, ['true'], tmp_path / f'{name}.log')
        proc.log.write_text(f'{name} log line\n')
        proc.returncode = code
        procs.append(proc)
    started = steps.Started([], procs, 7, tmp_path, tmp_path / 'bag', None)
    monkeypatch.setattr(steps, 'start', lambda prep: started)
    monkeypatch.setattr(steps, 'run', lambda prep, s: outcome)


def test_a_node_that_died_gives_exit_3_naming_it(monkeypatch: pytest.MonkeyPatch,
                                                 tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    died = NodeProcess('channel', ['true'], tmp_path / 'channel.log')
    died.log.write_text('the channel said goodbye\n')
    died.returncode = -9
    _ended(monkeypatch, tmp_path, RunOutcome(start_ns=1, died=died), {'master': 0})
    assert main(['--config', str(CONFIG)]) == EXIT_DIED
    err = capsys.readouterr().err
    assert "node 'channel' died (exit code -9); stopped the rest" in err
    assert '| the channel said goodbye' in err  # the tail of its log


def test_failed_start_up_gives_exit_3(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    _ended(monkeypatch, tmp_path, RunOutcome(failure='node(s) x not discovered'), {'x': 0})
    assert main(['--config', str(CONFIG)]) == EXIT_DIED


def test_interrupted_run_gives_exit_130_and_no_report(monkeypatch: pytest.MonkeyPatch,
                                                    tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    _ended(monkeypatch, tmp_path, RunOutcome(start_ns=1, stopped_by=signal.SIGINT),
           {'master': 0})
    assert main(['--config', str(CONFIG)]) == 128 + signal.SIGINT
    assert 'metrics' not in capsys.readouterr().out


def test_node_exiting_with_an_error_gives_exit_4_after_the_report(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    _ended(monkeypatch, tmp_path, RunOutcome(start_ns=1), {'master': 0, 'recorder': 1})
    reported: list[bool] = []
    monkeypatch.setattr(steps, 'report', lambda *a: reported.append(True))
    assert main(['--config', str(CONFIG)]) == EXIT_STOP
    assert reported == [True]
    err = capsys.readouterr().err
    assert "node 'recorder' exited with code 1" in err
    assert "'master'" not in err
    assert tmp_path.exists()  # the logs are kept


def test_a_bag_without_metrics_gives_exit_4(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    _ended(monkeypatch, tmp_path, RunOutcome(start_ns=1), {'master': 0})
    assert main(['--config', str(CONFIG)]) == EXIT_STOP  # the stand-in run wrote no bag
    assert f"teleop-launch: no bag at {tmp_path / 'bag'}" in capsys.readouterr().err
