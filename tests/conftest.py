"""Shared fixtures of the workspace tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from teleop_core.config import TeleopConfig, load_config

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CONFIG = ROOT / 'config' / 'teleop.yaml'


@pytest.fixture(scope='session')
def kernels() -> None:
    """Compile or load the numba kernels before any node process needs them."""
    from tests.ros_harness import warm_kernels

    warm_kernels()


@pytest.fixture(scope='session')
def config() -> TeleopConfig:
    """The default scenario."""
    return load_config(DEFAULT_CONFIG)
