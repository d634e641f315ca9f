"""Entry point ``ros2 run teleop_master master``: the master side node.

The implementation is :mod:`teleop_runtime.side_node`, shared with the slave.
"""

from __future__ import annotations

from collections.abc import Sequence

from teleop_core.config import Side
from teleop_runtime import side_node

__all__ = ['main']


def main(args: Sequence[str] | None = None) -> int:
    """Run the master side node until SIGINT/SIGTERM."""
    return side_node.main(args, side=Side.MASTER)


if __name__ == '__main__':
    raise SystemExit(main())
