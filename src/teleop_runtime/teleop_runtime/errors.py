"""Errors of the ROS layer: a refused node parameter, a diverged arm, the launcher's."""

from __future__ import annotations

# A simulated arm whose state stopped being finite (raised by the steppers): the node ends
# with exit code 4 (runner.EXIT_DIVERGED).
from teleop_core.errors import ArmDivergedError

__all__ = ['ArmDivergedError', 'DdsProfileError', 'LaunchError', 'NodeConfigError']


class NodeConfigError(ValueError):
    """A node parameter is missing, of the wrong type or out of range."""


class LaunchError(RuntimeError):
    """The launcher could not start, run or stop the system."""


class DdsProfileError(ValueError):
    """The Fast DDS profile file is missing or not a Fast DDS XML profile."""

