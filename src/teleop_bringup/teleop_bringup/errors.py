"""Errors of teleop_bringup: why a run was refused or gave no result (each has its exit code)."""

from __future__ import annotations

__all__ = ['NoMetricsError', 'NotCertifiedError', 'OutputExistsError']


class NotCertifiedError(RuntimeError):
    """The LMI gate did not certify the configured delays, and the run was not forced."""


class OutputExistsError(ValueError):
    """The directory of the new bag exists already (a run never overwrites one)."""


class NoMetricsError(RuntimeError):
    """The bag of the run holds no common master/slave samples to compute the metrics on."""
