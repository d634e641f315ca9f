"""The LMI gate per arm backend: sim keeps the continuous certificate, driver the sampled one.

The gate runs in ``steps.prepare``, before any process starts, so these tests need no DDS.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from teleop_bringup import steps
from teleop_bringup.cli import EXIT_CONFIG, EXIT_REFUSED, main, parse_args
from teleop_bringup.errors import NotCertifiedError
from teleop_bringup.gate import certify_config
from teleop_bringup.processes import NodeProcess
from teleop_core.config import load_config

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'teleop.yaml'


@pytest.fixture
def no_process(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if a node process would start."""

    def refuse(self: NodeProcess, env: object) -> None:
        raise AssertionError(f'{self.name} started')

    monkeypatch.setattr(NodeProcess, 'start', refuse)


def test_certified_driver_combination_passes_the_gate(capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    """Low at the default driver (1 kHz, 0.5 ms) is certified; the verdict names both."""
    prep = steps.prepare(parse_args(['--config', str(CONFIG), '--arm', 'driver',
                                     '--gains', 'low']))
    assert prep.gate.certified
    out = capsys.readouterr().out
    assert 'LMI gate: CERTIFIED' in out
    assert 'driver 1000 Hz, latency 0.5 ms' in out


def test_uncertified_driver_combination_exits_1_with_the_verdict(
        no_process: None, capsys: pytest.CaptureFixture[str]) -> None:
    """Baseline at 1 kHz is refused in driver mode although sim mode certifies it."""
    args = ['--config', str(CONFIG), '--gains', 'baseline']
    with pytest.raises(NotCertifiedError):
        steps.prepare(parse_args([*args, '--arm', 'driver']))
    assert main([*args, '--arm', 'driver']) == EXIT_REFUSED
    out = capsys.readouterr().out
    assert 'LMI gate: NOT CERTIFIED' in out
    assert 'driver 1000 Hz, latency 0.5 ms' in out
    assert 'required 0.1 1/s' in out
    assert steps.prepare(parse_args(args)).gate.certified  # sim mode: today's gate


@pytest.mark.slow
def test_arm_latency_counts_in_the_driver_gate(capsys: pytest.CaptureFixture[str]) -> None:
    """The simulated arm's extra command latency is added: low at 1 kHz fails with +0.5 ms."""
    config = load_config(CONFIG, gains='low')
    assert certify_config(config, arm='driver').certified
    gate = certify_config(config, arm='driver', arm_latency=0.0005)
    assert not gate.certified
    assert 'latency 1 ms' in gate.message


@pytest.mark.slow
def test_faster_driver_rate_certifies_baseline() -> None:
    """One source of truth for the driver's rate: timing.publish_rate (2 kHz divides 1/dt)."""
    config = load_config(CONFIG, overrides={'timing.publish_rate': 2000.0,
                                            'driver.latency': 0.0})
    assert certify_config(config, arm='driver').certified


def test_bad_driver_latency_exits_2(no_process: None, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(['--config', str(CONFIG), '--arm', 'driver', '--set', 'driver.latency=-0.001'])
    assert code == EXIT_CONFIG
    assert 'driver.latency' in capsys.readouterr().err


def test_impedance_command_keeps_the_continuous_certificate(tmp_path: Path) -> None:
    """driver_command impedance: the law runs at the driver's step, the sim certificate decides.

    Baseline is then certified at 1 kHz, and the verdict says which model was used.
    """
    import yaml

    from teleop_bringup.gate import driver_command

    doc = yaml.safe_load(CONFIG.read_text(encoding='utf-8'))
    assert driver_command(CONFIG) == 'effort'
    for node in ('/master', '/slave'):
        doc[node]['ros__parameters']['driver_command'] = 'impedance'
    path = tmp_path / 'impedance.yaml'
    path.write_text(yaml.safe_dump(doc), encoding='utf-8')
    assert driver_command(path) == 'impedance'
    gate = certify_config(load_config(path), arm='driver', driver_command='impedance')
    assert gate.certified
    assert 'impedance command' in gate.message
