"""Small ROS helpers of the nodes (no DDS)."""

from __future__ import annotations

import time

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


class _Counting:
    """A logger that counts what reaches it."""

    name = 'counting_logger'

    def __init__(self) -> None:
        self.messages: list[str] = []

    def error(self, msg: str) -> None:
        self.messages.append(msg)


class _CountingOwner:
    def __init__(self, logger: _Counting):
        self._logger = logger

    def get_logger(self) -> _Counting:
        return self._logger


def test_a_suppressed_message_never_reaches_rclpy() -> None:
    """Throttled at the call site: 1000 calls in a row reach the logger once."""
    logger = _Counting()
    log = Log(_CountingOwner(logger))  # type: ignore[arg-type]
    for i in range(1000):
        log.error(f'refused {i}', throttle_duration_sec=60.0)
    assert logger.messages == ['refused 0']


def test_a_throttled_site_speaks_again_after_its_period() -> None:
    logger = _Counting()
    log = Log(_CountingOwner(logger))  # type: ignore[arg-type]

    def emit(i: int) -> None:
        log.error(f'refused {i}', throttle_duration_sec=0.05)

    emit(0)
    emit(1)
    time.sleep(0.06)
    emit(2)
    assert logger.messages == ['refused 0', 'refused 2']


def test_an_unthrottled_message_always_reaches_the_logger() -> None:
    logger = _Counting()
    log = Log(_CountingOwner(logger))  # type: ignore[arg-type]
    for i in range(3):
        log.error(f'bad {i}')
    assert logger.messages == ['bad 0', 'bad 1', 'bad 2']
