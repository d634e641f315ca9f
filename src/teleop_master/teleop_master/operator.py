"""Entry point ``ros2 run teleop_master operator``: the operator force profile."""

from __future__ import annotations

from collections.abc import Sequence

from teleop_channel import operator_node

__all__ = ['main']


def main(args: Sequence[str] | None = None) -> int:
    """Run the operator node until SIGINT/SIGTERM."""
    return operator_node.main(args)


if __name__ == '__main__':
    raise SystemExit(main())
