"""Entry point ``ros2 run teleop_master arm_sim``: the simulated master arm over topics."""

from __future__ import annotations

from collections.abc import Sequence

from teleop_core.config import Side
from teleop_runtime import arm_sim_node

__all__ = ['main']


def main(args: Sequence[str] | None = None) -> int:
    """Run the simulated master arm until SIGINT/SIGTERM."""
    return arm_sim_node.main(args, side=Side.MASTER)


if __name__ == '__main__':
    raise SystemExit(main())
