"""Error classes of teleop_lmi."""

from __future__ import annotations

from teleop_core.errors import ConfigError, TeleopError

__all__ = ['EquilibriumError', 'LmiError', 'LmiInputError', 'SpectrumError']


class LmiError(TeleopError):
    """Base class of the errors raised by teleop_lmi."""


class LmiInputError(LmiError, ConfigError):
    """An argument (delay, decay rate, condition name, matrix shape) is out of its range."""


class EquilibriumError(LmiError, ConfigError):
    """The configured loop has no equilibrium near the start (the static equations diverge).

    A ConfigError: it is a property of the configuration, and the CLIs exit 2 on it.
    """


class SpectrumError(LmiError):
    """The characteristic roots did not converge within the largest collocation size."""
