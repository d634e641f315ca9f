"""Make the shared DDS harness (tests/ros_harness.py) importable and warm the kernels once."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


@pytest.fixture(scope='session')
def kernels() -> None:
    """Compile or load the numba kernels before any node process needs them."""
    from ros_harness import warm_kernels  # noqa: PLC0415 - importable once sys.path is set

    warm_kernels()
