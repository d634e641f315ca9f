"""Small ROS helpers of the nodes (no DDS)."""

from __future__ import annotations

import pytest
import rclpy.logging

from teleop_runtime.node_log import Log


class _Owner:
    """Stands for a node: all Log needs is its logger."""

    def __init__(self, name: str):
        self._logger = rclpy.logging.get_logger(name)

    def get_logger(self) -> object:
        return self._logger


def test_each_call_site_has_its_own_throttle(capfd: pytest.CaptureFixture[str]) -> None:
    """Two throttled errors from different lines both appear; a repeat of one within 1 s not."""
    log = Log(_Owner('wire_throttle_test'))  # type: ignore[arg-type]
    for _ in range(2):
        log.error('first site', throttle_duration_sec=1.0)
        log.error('second site', throttle_duration_sec=1.0)
    err = capfd.readouterr().err
    assert err.count('first site') == 1, err
    assert err.count('second site') == 1, err
