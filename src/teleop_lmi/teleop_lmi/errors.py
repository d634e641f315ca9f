"""Error classes of teleop_lmi."""

from __future__ import annotations

from teleop_core.errors import ConfigError, TeleopError

__all__ = ['EquilibriumError', 'LmiError', 'LmiInputError']


class LmiError(TeleopError):
    """Base class of the errors raised by teleop_lmi."""


class LmiInputError(LmiError, ConfigError):
    """An argument (delay, decay rate, condition name, matrix shape) is out of its range."""


class EquilibriumError(LmiError):
    """The static equations of the loop have no solution near the start (no convergence)."""
