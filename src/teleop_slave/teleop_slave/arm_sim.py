"""Entry point ``ros2 run teleop_slave arm_sim``: the simulated slave arm over topics."""

from __future__ import annotations

from collections.abc import Sequence

from teleop_core.config import Side
from teleop_runtime import arm_sim_node

__all__ = ['main']


def main(args: Sequence[str] | None = None) -> int:
    """Run the simulated slave arm until SIGINT/SIGTERM."""
    return arm_sim_node.main(args, side=Side.SLAVE)


if __name__ == '__main__':
    raise SystemExit(main())
