"""Errors of the ROS layer: a refused node parameter, and the launcher's (start-up, DDS profile)."""

from __future__ import annotations

__all__ = ['DdsProfileError', 'LaunchError', 'NodeConfigError']


class NodeConfigError(ValueError):
    """A node parameter is missing, of the wrong type or out of range."""


class LaunchError(RuntimeError):
    """The launcher could not start, run or stop the system."""


class DdsProfileError(ValueError):
    """The Fast DDS profile file is missing or not a Fast DDS XML profile."""
