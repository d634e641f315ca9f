"""The certification rule, the max-delay boundary and the command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from teleop_core.config import TeleopConfig, load_config
from teleop_core.errors import ConfigError
from teleop_lmi import Certificate, certify, max_delay, sweep
from teleop_lmi.cli import main
from teleop_lmi.decay_lmi import DecayLmi
from teleop_lmi.errors import LmiInputError
from teleop_lmi.linear_loop import linear_loop

from ..teleop_core.cli.loaded_modules import heavy_modules_loaded_by
from .conftest import assert_sound_certificate


def _at(config: TeleopConfig, delay: float) -> TeleopConfig:
    # Interpolating the remote samples needs a delay of one sample period; below, hold them.
    hold = {'timing.reconstruction': 'zoh'} if delay < 1.0 / config.publish_rate else {}
    return config.with_overrides(**{'channel.forward_delay': delay,
                                    'channel.backward_delay': delay, **hold})


def test_certificate_contract(baseline: TeleopConfig) -> None:
    """Certified means: LMI rate >= min_decay_rate, verified in numpy, below the exact rate."""
    cert = certify(baseline)
    assert isinstance(cert, Certificate)
    assert cert.condition == 'sound'
    assert_sound_certificate(cert, baseline.min_decay_rate)
    assert cert.solver_status == 'optimal'
    assert cert.message.startswith('CERTIFIED')


def test_certified_rate_is_reverified(baseline: TeleopConfig) -> None:
    """Re-solving at the reported alpha gives a numpy-verified certificate again."""
    cert = certify(baseline)
    assert cert.alpha_lmi is not None
    a, b = linear_loop(baseline).round_trip()
    res = DecayLmi().solve(a, b, baseline.forward_delay + baseline.backward_delay, cert.alpha_lmi)
    assert res.feasible
    assert res.verified_max_eig is not None
    assert res.verified_max_eig < 0.0


def test_paper_condition_certifies_nothing(baseline: TeleopConfig) -> None:
    """condition='paper' is never certified, carries no rate, and shows the witness."""
    cert = certify(baseline, condition='paper')
    assert not cert.certified
    assert cert.alpha_lmi is None
    assert cert.verified_max_eig is not None
    assert cert.verified_max_eig > 0.0
    assert 'witness' in cert.message


def test_unknown_condition_is_bad_input(baseline: TeleopConfig) -> None:
    """An unknown condition raises LmiInputError, which is a ConfigError."""
    with pytest.raises(ConfigError, match='condition must be one of'):
        certify(baseline, condition='optimistic')
    assert issubclass(LmiInputError, ConfigError)


def test_both_sides_of_the_max_delay_boundary(baseline: TeleopConfig) -> None:
    """Certified at the LMI's max delay, not certified 2 ms past the exact one."""
    res = max_delay(baseline)
    assert 0.0 < res.lmi <= res.exact + 1e-3
    assert res.ratio >= 0.8
    inside = certify(_at(baseline, res.lmi))
    assert inside.certified
    outside = certify(_at(baseline, res.exact + 2e-3))
    assert not outside.certified
    assert outside.alpha_exact is not None
    assert outside.alpha_exact < baseline.min_decay_rate
    assert outside.alpha_lmi is None or outside.alpha_lmi < baseline.min_decay_rate
    # The exact boundary really is where the exact rate crosses min_decay_rate.
    below = certify(_at(baseline, max(res.exact - 2e-3, 0.0)))
    assert below.alpha_exact is not None
    assert below.alpha_exact >= baseline.min_decay_rate


def test_high_gains_are_not_certified_at_the_configured_delay(config_path: Path) -> None:
    """The high preset decays slower than 0.1 1/s at T = 0.1 s: exact rate below, no certificate."""
    cert = certify(load_config(config_path, gains='high'))
    assert not cert.certified
    assert cert.alpha_exact is not None
    assert cert.alpha_exact < cert.min_decay_rate


def test_sweep_rows(baseline: TeleopConfig) -> None:
    """Per delay: the paper condition fails, the LMI rate is below the exact rate."""
    rows = sweep(baseline, [0.05, 0.15])
    assert [r.delay for r in rows] == [0.05, 0.15]
    for row in rows:
        assert not row.paper_feasible
        assert row.alpha_lmi is not None
        assert row.alpha_lmi <= row.alpha_exact
    assert rows[1].alpha_exact < rows[0].alpha_exact


def test_cli_exit_codes(config_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Certify exits 0 when certified, 1 when not, 2 on bad input."""
    assert main(['certify', '--config', str(config_path)]) == 0
    assert main(['certify', '--config', str(config_path), '--gains', 'high']) == 1
    assert main(['certify', '--config', str(config_path), '--condition', 'paper']) == 1
    assert main(['certify', '--config', str(config_path) + '.missing']) == 2
    assert main(['certify', '--config', str(config_path), '--gains', 'huge']) == 2
    assert main(['sweep', '--config', str(config_path), '--delays', '0.1,abc']) == 2
    err = capsys.readouterr().err
    assert 'teleop-lmi: error' in err


def test_cli_json(config_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--json prints one JSON document with the certificate's fields."""
    assert main(['certify', '--config', str(config_path), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['certified'] is True
    assert np.isfinite(doc['alpha_lmi'])
    assert main(['sweep', '--config', str(config_path), '--delays', '0.1', '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['rows'][0]['paper_printed']['status'] == 'Feasible'


def test_zero_delay_is_certified_below_the_exact_rate(baseline: TeleopConfig) -> None:
    """At T_m = T_s = 0 the delay-free Lyapunov LMI proves a rate close to, not above, exact."""
    cert = certify(_at(baseline, 0.0))
    assert cert.certified
    assert cert.alpha_lmi is not None
    assert cert.alpha_exact is not None
    assert 0.8 * cert.alpha_exact <= cert.alpha_lmi <= cert.alpha_exact


def test_asymmetric_delays_use_the_round_trip(baseline: TeleopConfig) -> None:
    """(0.05, 0.15) has the exact rate and LMI verdict of (0.1, 0.1)."""
    sym = certify(baseline)
    asym = certify(baseline.with_overrides(**{'channel.forward_delay': 0.05,
                                              'channel.backward_delay': 0.15}))
    assert asym.certified == sym.certified
    assert asym.alpha_exact == pytest.approx(sym.alpha_exact, rel=1e-8)


def test_equilibrium_error_is_a_config_error() -> None:
    """A configuration without an equilibrium is bad input for the launcher (ConfigError)."""
    from teleop_lmi.errors import EquilibriumError

    assert issubclass(EquilibriumError, ConfigError)


@pytest.mark.parametrize(('argv', 'code'), [
    (['--help'], 0),
    (['certify', '--help'], 0),
    (['certify', '--config', 'missing.yaml'], 2),
    (['sweep', '--config', 'config/teleop.yaml', '--delays', 'abc'], 2),
])
def test_help_and_bad_input_do_not_load_the_solvers(argv: list[str], code: int) -> None:
    """--help and bad input answer without cvxpy, scipy or numba (each costs a second or so)."""
    assert heavy_modules_loaded_by('teleop_lmi.cli', argv) == (code, set())


def test_certify_does_load_the_solvers() -> None:
    """The other side: a real certificate needs cvxpy, and nothing draws a figure."""
    code, heavy = heavy_modules_loaded_by('teleop_lmi.cli', ['certify', '--config',
                                                             'config/teleop.yaml'])
    assert code == 0
    assert {'cvxpy', 'scipy'} <= heavy
    assert 'matplotlib' not in heavy


def test_package_names_are_the_certificate_functions() -> None:
    """teleop_lmi.certify is the function, however the certificate module was loaded first."""
    import teleop_lmi
    import teleop_lmi.certificate

    assert teleop_lmi.certify is teleop_lmi.certificate.certify
    assert teleop_lmi.Certificate is teleop_lmi.certificate.Certificate
    with pytest.raises(AttributeError, match='no attribute'):
        _ = teleop_lmi.not_a_name  # type: ignore[attr-defined]


def test_a_refusal_without_exact_rate_or_proof_says_so(baseline: TeleopConfig) -> None:
    """A verdict with neither an exact rate nor a proved one says what is missing.

    At delays of tens of seconds the spectrum does not converge and the solver may fail.
    """
    from teleop_lmi.certificate import _sound_message

    config = baseline.with_overrides(**{'channel.forward_delay': 59.0})
    text = _sound_message(config, False, None, None, 'solver_error')
    assert text.startswith('NOT CERTIFIED: at T_m = 59 s, T_s = 0.1 s')
    assert 'proves no decay rate, required 0.1 1/s' in text
    assert 'exact not computed: the spectrum did not converge' in text
    assert 'n/a' not in text
    short = _sound_message(config, False, 0.05, 0.2, 'optimal')
    assert 'proves 0.05 1/s, below the required 0.1 1/s' in short
