"""Start-up cost: help and bad input load neither numba, the plots nor the solvers."""

from __future__ import annotations

import pytest

from .loaded_modules import heavy_modules_loaded_by


@pytest.mark.parametrize(('module', 'argv', 'code'), [
    ('teleop_core.cli.sim', ['--help'], 0),
    ('teleop_core.cli.sim', ['--config', 'missing.yaml'], 2),
    ('teleop_core.cli.sim', ['study', 'delays'], 2),
    ('teleop_core.cli.report', ['--help'], 0),
    ('teleop_core.cli.report', ['metrics', 'missing-bag'], 2),
])
def test_help_and_bad_input_load_no_heavy_library(module: str, argv: list[str],
                                                  code: int) -> None:
    assert heavy_modules_loaded_by(module, argv) == (code, set())


def test_a_run_does_load_the_compiled_loop() -> None:
    """The probe sees imports: a real run loads numba (the other side of the boundary)."""
    code, heavy = heavy_modules_loaded_by(
        'teleop_core.cli.sim', ['--config', 'config/teleop.yaml', '--duration', '0.01',
                                '--no-progress'])
    assert code == 0
    assert 'numba' in heavy
    assert 'matplotlib' not in heavy  # no --out: no figures
