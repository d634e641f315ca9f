"""The standard ``main()`` of every teleop node: init, spin, clean shutdown on SIGINT/SIGTERM."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Protocol

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from teleop_core.errors import ConfigError

from teleop_channel.errors import NodeConfigError

__all__ = ['ClosableNode', 'run_node']


class ClosableNode(Protocol):
    """A node with a ``close()`` that flushes its output (statistics, bag) before destruction."""

    def close(self) -> None:
        """Flush and release what the node holds."""


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Create the node, spin it on an events executor until shutdown, then close it.

    SIGINT and SIGTERM shut the context down (rclpy's signal handlers); the node's ``close()``
    then runs (statistics written, bag closed) and the process exits 0. A configuration error
    is printed (naming the parameter) and gives exit code 2.
    """
    rclpy.init(args=list(args) if args is not None else sys.argv)
    node: Node | None = None
    try:
        node = factory()
        executor = EventsExecutor(context=node.context)
        executor.add_node(node)
        # EventsExecutor.spin() does not return on shutdown in this rclpy; spin_once does.
        while node.context.ok():
            try:
                executor.spin_once(timeout_sec=0.1)
            except _rclpy.RCLError:
                # A callback published just as SIGINT/SIGTERM invalidated the context.
                if node.context.ok():
                    raise
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ConfigError, NodeConfigError) as exc:
        print(f'configuration error: {exc}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
