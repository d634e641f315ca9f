"""Shared fixtures of the teleop_lmi tests."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from teleop_core.config import TeleopConfig, load_config
from teleop_lmi import Certificate

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'teleop.yaml'
PRESETS = ('low', 'baseline', 'high')


@pytest.fixture(scope='session')
def config_path() -> Path:
    """Return the workspace's default configuration file."""
    return CONFIG


@pytest.fixture(scope='session', params=PRESETS)
def preset_config(request: pytest.FixtureRequest) -> TeleopConfig:
    """Return the default configuration under each gain preset."""
    return load_config(CONFIG, gains=request.param)


@pytest.fixture(scope='session')
def baseline() -> TeleopConfig:
    """Return the default configuration (baseline gains)."""
    return load_config(CONFIG)


def assert_sound_certificate(cert: Certificate, min_rate: float) -> None:
    """The contract of a certified verdict, for the delay and the driver certificates alike.

    The proved rate is at least the required one and at most the exact one, the certificate
    passed the numpy check, and it serializes.
    """
    assert cert.certified
    assert cert.alpha_lmi is not None
    assert cert.alpha_exact is not None
    assert min_rate <= cert.alpha_lmi <= cert.alpha_exact
    assert cert.verified_max_eig is not None
    assert cert.verified_max_eig < 0.0
    json.dumps(cert.to_dict())
