"""Errors of the ROS layer (all built on the built-in errors)."""

from __future__ import annotations

__all__ = ['LaunchError', 'NodeConfigError']


class NodeConfigError(ValueError):
    """A node parameter is missing, of the wrong type or out of range."""


class LaunchError(RuntimeError):
    """The launcher could not start, run or stop the system."""
