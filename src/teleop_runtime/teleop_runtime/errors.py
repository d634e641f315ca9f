"""Errors of the ROS layer: a refused node parameter, a diverged arm, the launcher's."""

from __future__ import annotations

__all__ = ['ArmDivergedError', 'DdsProfileError', 'LaunchError', 'NodeConfigError']


class NodeConfigError(ValueError):
    """A node parameter is missing, of the wrong type or out of range."""


class LaunchError(RuntimeError):
    """The launcher could not start, run or stop the system."""


class DdsProfileError(ValueError):
    """The Fast DDS profile file is missing or not a Fast DDS XML profile."""


class ArmDivergedError(ArithmeticError):
    """A simulated arm's state stopped being finite: the node ends (exit code 4, EXIT_DIVERGED).

    The node-side stand-in for the steppers' ``teleop_core`` error of the same name, which
    replaces it when the branches meet.
    """
