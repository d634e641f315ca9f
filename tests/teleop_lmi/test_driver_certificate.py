"""The driver-mode certificate: soundness against the exact sampled loop, verdicts, CLI."""

from __future__ import annotations

import pytest

from teleop_core.config import TeleopConfig, load_config
from teleop_lmi import certify_driver
from teleop_lmi.cli import main
from teleop_lmi.driver import driver_passes
from teleop_lmi.linear_loop import linear_loop
from teleop_lmi.sampled_lmi import SampledDecayLmi
from teleop_lmi.sampled_loop import DriverTiming, discrete_loop, sampled_decay_rate

from .conftest import CONFIG, assert_sound_certificate

# (preset, rate, latency): stable and unstable sampled loops at the default delays.
# One case in the fast set; the others (1-2.5 s each) in the full suite.
GRID = [('low', 1000.0, 0.0005),
        *(pytest.param(*case, marks=pytest.mark.slow) for case in (
            ('low', 1000.0, 0.001), ('baseline', 2000.0, 0.0), ('baseline', 1000.0, 0.0),
            ('high', 4000.0, 0.0)))]


@pytest.mark.parametrize(('gains', 'rate', 'latency'), GRID)
def test_lmi_never_proves_more_than_the_exact_sampled_rate(gains: str, rate: float,
                                                           latency: float) -> None:
    """Soundness: the LMI fails 2 % above the exact rate (and at any rate if unstable)."""
    loop = linear_loop(load_config(CONFIG, gains=gains))
    model = discrete_loop(loop, 0.1, 0.1, DriverTiming(rate, latency))
    exact = sampled_decay_rate(model)
    above = max(0.0, exact) * 1.02 + 1e-3
    assert not SampledDecayLmi().solve(model, above).feasible


@pytest.mark.parametrize('gains', ['low', *(pytest.param(g, marks=pytest.mark.slow)
                                             for g in ('baseline', 'high'))])
def test_certified_driver_run(gains: str) -> None:
    """Low is certified at the default driver (1 kHz, 0.5 ms), proved rate below exact."""
    preset_config = load_config(CONFIG, gains=gains)
    cert = certify_driver(preset_config)
    assert cert.driver_rate == preset_config.publish_rate
    assert cert.driver_latency == preset_config.driver_latency
    if preset_config.gains != 'low':
        assert not cert.certified
        assert cert.message.startswith('NOT CERTIFIED')
        return
    assert_sound_certificate(cert, preset_config.min_decay_rate)
    assert '1000 Hz' in cert.message
    assert '0.5 ms' in cert.message


@pytest.mark.slow
def test_baseline_is_certified_at_a_faster_driver_and_refused_at_1khz(
        baseline: TeleopConfig) -> None:
    """Both sides of the rate boundary: 2 kHz certified, 1 kHz refused with the exact rate."""
    fast = certify_driver(baseline, 2000.0, 0.0)
    slow = certify_driver(baseline, 1000.0, 0.0)
    assert fast.certified
    assert not slow.certified
    assert slow.alpha_exact is not None
    assert slow.alpha_exact < 0.0
    assert 'unstable' in slow.message
    assert driver_passes(baseline, 2000.0, 0.0)
    assert not driver_passes(baseline, 1000.0, 0.0)


def test_latency_boundary_for_low(config_path: object) -> None:
    """Both sides of the latency boundary at 1 kHz: 0.5 ms passes, 1 ms does not."""
    low = load_config(CONFIG, gains='low')
    assert driver_passes(low, 1000.0, 0.0005)
    assert not driver_passes(low, 1000.0, 0.001)


def test_cli_driver_certify_exit_codes(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['certify', '--config', str(CONFIG), '--gains', 'low', '--arm', 'driver']) == 0
    assert 'CERTIFIED' in capsys.readouterr().out
    code = main(['certify', '--config', str(CONFIG), '--arm', 'driver', '--rate', '1000',
                 '--latency', '0'])
    assert code == 1
    out = capsys.readouterr().out
    assert 'NOT CERTIFIED' in out
    assert '1000 Hz' in out


@pytest.mark.parametrize('argv', [['--rate', '0'], ['--rate', 'nan'], ['--latency=-1e-3'],
                                  ['--latency', 'inf']])
def test_cli_bad_driver_input_exits_2(argv: list[str], capsys: pytest.CaptureFixture[str]
                                      ) -> None:
    for command in (['certify', '--arm', 'driver'], ['driver-limits']):
        assert main([*command, '--config', str(CONFIG), *argv]) == 2
        assert 'teleop-lmi: error: --' in capsys.readouterr().err


def test_cli_driver_options_need_driver_mode(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['certify', '--config', str(CONFIG), '--rate', '2000']) == 2
    assert '--rate needs --arm driver' in capsys.readouterr().err
