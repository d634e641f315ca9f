"""NodeThread: an error in a worker thread ends the node; a publish racing shutdown does not."""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.utilities import try_shutdown
from std_msgs.msg import Float64MultiArray

from teleop_runtime.errors import ArmDivergedError
from teleop_runtime.runner import EXIT_DIVERGED, EXIT_FAILED, NodeThread, RCLError, run_node

pytestmark = pytest.mark.ros


@pytest.fixture
def context() -> Iterator[Context]:
    """A live rclpy context of its own."""
    ctx = Context()
    rclpy.init(context=ctx, domain_id=56)
    try:
        yield ctx
    finally:
        try_shutdown(context=ctx)


def _quiet_excepthook(monkeypatch: pytest.MonkeyPatch) -> list[BaseException | None]:
    seen: list[BaseException | None] = []
    monkeypatch.setattr(threading, 'excepthook', lambda args: seen.append(args.exc_value))
    return seen


def _thread_raising(context: Context, error: Exception, name: str) -> NodeThread:
    """A NodeThread whose target raises ``error``, run to its end."""

    def target() -> None:
        raise error

    thread = NodeThread(context, target, name)
    thread.start()
    thread.join(5.0)
    return thread


def test_an_error_records_the_failure_and_shuts_the_context_down(
        context: Context, monkeypatch: pytest.MonkeyPatch) -> None:
    seen = _quiet_excepthook(monkeypatch)
    thread = _thread_raising(context, ValueError('boom'), 'worker')
    assert thread.failure is not None
    assert "'worker'" in thread.failure
    assert not context.ok()
    assert isinstance(seen[0], ValueError)  # the traceback still reaches threading.excepthook
    assert thread.exit_code == EXIT_FAILED


def test_a_diverged_arm_is_one_line_and_exit_4(context: Context,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """A simulated arm whose state stops being finite ends the node: its message, no traceback."""
    seen = _quiet_excepthook(monkeypatch)
    thread = _thread_raising(context, ArmDivergedError('master arm state diverged at t = 1.234 s'),
                             'loop')
    assert thread.failure == 'master arm state diverged at t = 1.234 s'
    assert thread.exit_code == EXIT_DIVERGED == 4
    assert not context.ok()
    assert seen == []


def test_a_finished_target_leaves_the_node_running(context: Context) -> None:
    thread = NodeThread(context, lambda: None, 'worker')
    thread.start()
    thread.join(5.0)
    assert thread.failure is None
    assert context.ok()


def test_an_rcl_error_after_shutdown_ends_the_thread_normally(context: Context) -> None:
    def publish_after_shutdown() -> None:
        try_shutdown(context=context)
        raise RCLError('context is not valid')

    thread = NodeThread(context, publish_after_shutdown, 'worker')
    thread.start()
    thread.join(5.0)
    assert thread.failure is None


def test_an_rcl_error_while_running_is_a_failure(
        context: Context, monkeypatch: pytest.MonkeyPatch) -> None:
    _quiet_excepthook(monkeypatch)

    def rcl_error() -> None:
        raise RCLError('publisher is invalid')

    thread = NodeThread(context, rcl_error, 'worker')
    thread.start()
    thread.join(5.0)
    assert thread.failure is not None
    assert not context.ok()


def test_a_shutdown_while_the_node_is_built_is_a_clean_exit(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """SIGINT during a slow construction (ros2 launch's end timer) exits 0, no traceback.

    An RCL error with the context still valid stays an error.
    """
    monkeypatch.setenv('ROS_DOMAIN_ID', '56')
    handler = signal.getsignal(signal.SIGINT)

    def built_through_shutdown(shut: bool) -> Node:
        node = Node('slow_start')
        if shut:
            rclpy.shutdown()  # what rclpy's signal handler does on SIGINT
            node.create_publisher(Float64MultiArray, 'x', 10)  # raises: context invalid
        raise RCLError('boom')

    try:
        assert run_node(lambda: built_through_shutdown(True), ['test']) == 0
        with pytest.raises(RCLError, match='boom'):
            run_node(lambda: built_through_shutdown(False), ['test'])
    finally:
        signal.signal(signal.SIGINT, handler)
