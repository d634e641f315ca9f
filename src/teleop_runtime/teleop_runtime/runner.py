"""What every teleop node's ``main()`` runs, and its worker threads.

:func:`run_node`: real-time priority, init, spin, clean shutdown on SIGINT/SIGTERM, exit code.
:class:`NodeThread`: a node's worker thread, whose error ends the node.
"""

from __future__ import annotations

import gc
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.utilities import ok, try_shutdown

from teleop_core.errors import ConfigError
from teleop_runtime.errors import ArmDivergedError, NodeConfigError
from teleop_runtime.node_log import log

__all__ = [
    'EXIT_CONFIG',
    'EXIT_DIVERGED',
    'EXIT_FAILED',
    'RT_PRIORITY_ENV',
    'NodeThread',
    'RCLError',
    'RMWError',
    'apply_realtime_priority',
    'run_node',
]

RCLError = _rclpy.RCLError
"""rclpy's error type; among others, what a publish into a context shut down by SIGINT raises."""
RMWError = _rclpy.RMWError
"""The middleware's error type; among others, what deserializing malformed bytes raises."""

EXIT_FAILED = 1
"""A worker thread of the node stopped on an error."""
EXIT_CONFIG = 2
"""A parameter was refused at start."""
EXIT_DIVERGED = 4
"""A simulated arm's state stopped being finite (:class:`ArmDivergedError`)."""

RT_PRIORITY_ENV = 'TELEOP_RT_PRIORITY'
"""Environment variable: SCHED_RR priority (1-99) for the whole process; unset or 0 = normal."""


def apply_realtime_priority() -> str:
    """Put this process under SCHED_RR at ``$TELEOP_RT_PRIORITY`` before any thread starts.

    The DDS threads created afterwards inherit it. On a shared machine this is what keeps the
    1 kHz paths on time while other processes load the cores (measured: 50-400 ms stalls without
    it). Without the privilege it stays at normal priority and says so.

    :returns: a one-line description of the scheduling actually in effect.
    """
    raw = os.environ.get(RT_PRIORITY_ENV, '0').strip() or '0'
    try:
        prio = int(raw)
    except ValueError:
        return f'{RT_PRIORITY_ENV}={raw!r} is not an integer; normal scheduling'
    if prio <= 0:
        return 'normal scheduling'
    prio = min(prio, 99)
    try:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(prio))
    except PermissionError:
        return f'SCHED_RR {prio} not permitted; normal scheduling'
    return f'SCHED_RR priority {prio}'


class NodeThread(threading.Thread):
    """A node's worker thread (daemon): an error in it ends the node.

    ``target`` runs once. An exception ends the thread (its traceback printed by
    ``threading.excepthook``), sets :attr:`failure` and shuts the node's context down, so the
    spin loop of :func:`run_node` stops, the node closes and the process exits 1 (4 for an
    :class:`ArmDivergedError`, reported in one line without a traceback). An
    :data:`RCLError` raised after the context was shut down (a publish racing SIGINT or SIGTERM)
    ends the thread normally. :func:`run_node` looks for these threads in the node's
    ``threads`` attribute.
    """

    def __init__(self, context: Context, target: Callable[[], None], name: str):
        super().__init__(name=name, daemon=True)
        self._context = context
        self._work = target
        self.failure: str | None = None
        self.exit_code = 0
        """What the process exits with because of this thread (0: it did not fail)."""

    def run(self) -> None:
        """Run the target; see the class docstring."""
        finished = False
        try:
            self._work()
            finished = True
        except RCLError:
            if self._context.ok():
                raise
            finished = True
        except ArmDivergedError as exc:
            # Not a bug of the node: one clear line, no traceback.
            self.failure = str(exc)
            self.exit_code = EXIT_DIVERGED
            finished = True
            try_shutdown(context=self._context)
        finally:
            if not finished:
                self.failure = f'thread {self.name!r} stopped on an error (traceback above)'
                self.exit_code = EXIT_FAILED
                try_shutdown(context=self._context)


def _ignore_signal(signum: int, frame: object) -> None:
    """Python-level SIGINT handler of a node: rclpy's own handler does the shutdown."""


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Create the node, spin it on an events executor until shutdown, then close it.

    SIGINT and SIGTERM shut the context down (rclpy's signal handlers); the node's ``close()``
    then runs (statistics written, bag closed) and the process exits 0, also when the signal
    came while the node was still being built. A configuration error is printed (naming the
    parameter) and gives exit code 2.
    """
    scheduling = apply_realtime_priority()
    # rclpy's handlers shut the context down on SIGINT and SIGTERM. A KeyboardInterrupt on top
    # would land wherever the main thread is, inside a callback too (seen in the recorder's take,
    # swallowed by the executor): so the Python-level SIGINT handler does nothing.
    signal.signal(signal.SIGINT, _ignore_signal)
    rclpy.init(args=list(args) if args is not None else sys.argv)
    node: Node | None = None
    try:
        node = factory()
        log(node).info(f'process scheduling: {scheduling}')
        # Everything allocated so far (modules, kernels, buffers) lives for the whole run: move it
        # out of the collector's reach, so that a full collection cannot stall a callback for
        # tens of milliseconds (measured: 100 ms pauses about 1 s into a run without this).
        gc.collect()
        gc.freeze()
        executor = EventsExecutor(context=node.context)
        executor.add_node(node)
        # EventsExecutor.spin() does not return on shutdown in this rclpy; spin_once does.
        while node.context.ok():
            try:
                executor.spin_once(timeout_sec=0.1)
            except RCLError:
                # A callback published just as SIGINT/SIGTERM invalidated the context.
                if node.context.ok():
                    raise
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        # SIGINT/SIGTERM while the node was still being built (a slow start: cold compile
        # cache, a loaded host; seen under ros2 launch) invalidated the context under a
        # create_* call: a shutdown, not a failure.
        if node is not None or ok():
            raise
    except (ConfigError, NodeConfigError) as exc:
        print(f'configuration error: {exc}', file=sys.stderr)
        return EXIT_CONFIG
    except ArmDivergedError as exc:  # raised in a callback (the arm_sim node's stepping)
        print(f'node failed: {exc}', file=sys.stderr)
        return EXIT_DIVERGED
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()  # type: ignore[no-untyped-call]
        try_shutdown()
    failed = [t for t in getattr(node, 'threads', ()) if t.failure is not None]
    if failed:
        print(f"node failed: {'; '.join(t.failure for t in failed)}", file=sys.stderr)
        code: int = max(t.exit_code for t in failed)
        return code
    return 0
