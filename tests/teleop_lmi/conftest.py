"""Shared fixtures of the teleop_lmi tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from teleop_core.config import TeleopConfig, load_config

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
