"""Error classes of teleop_core.

Every error raised where data enters the core (configuration files, command-line values, samples
handed to the controller or the delay line) is one of these, with a message that names the offending
item and says what to do about it.
"""

from __future__ import annotations

__all__ = ['ArmDivergedError', 'ConfigError', 'SampleError', 'TeleopError']


class TeleopError(Exception):
    """Base class of every error raised by teleop_core."""


class ConfigError(TeleopError, ValueError):
    """A configuration value is missing, of the wrong type, or out of its declared range."""


class SampleError(TeleopError, ValueError):
    """A state sample (position, velocity, time stamp) has the wrong shape or is not finite."""


class ArmDivergedError(TeleopError):
    """A simulated arm's state stopped being finite (an absurd force or torque drove it away).

    The run cannot continue: a node ends with a non-zero exit, ``teleop-sim`` refuses the run.
    """
