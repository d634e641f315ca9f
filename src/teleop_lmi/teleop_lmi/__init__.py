"""Offline delay certificate for the teleoperation loop (docs/stability.md).

``certify(config)`` returns a :class:`Certificate`: the configured delays are certified when a
sound, delay-dependent LMI proves the nominal linear loop decays at least at
``config.min_decay_rate``; the exact decay rate from the characteristic roots is reported next
to it, and the paper's printed condition (eq:lmi) is available for comparison only.
``certify_driver(config, rate_hz, latency_s)`` is the same verdict for ``--arm driver`` runs, on
the loop sampled at the driver's rate with its actuation latency, and ``driver_limits`` the
presets, gain, rate and latency it allows.

The certificate's names load on first use (they import cvxpy, scipy and numba, over a
second), so that ``import teleop_lmi`` and ``teleop-lmi --help`` stay cheap.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from teleop_lmi.errors import EquilibriumError, LmiError, LmiInputError

if TYPE_CHECKING:
    from teleop_lmi.certificate import (
        Certificate,
        MaxDelay,
        SweepRow,
        certify,
        max_delay,
        sweep,
    )
    from teleop_lmi.driver import DriverLimits, certify_driver, driver_limits

__all__ = [
    'Certificate',
    'DriverLimits',
    'EquilibriumError',
    'LmiError',
    'LmiInputError',
    'MaxDelay',
    'SweepRow',
    'certify',
    'certify_driver',
    'driver_limits',
    'max_delay',
    'sweep',
]

_LAZY = dict.fromkeys(('Certificate', 'MaxDelay', 'SweepRow', 'certify', 'max_delay', 'sweep'),
                      'teleop_lmi.certificate')
_LAZY.update(dict.fromkeys(('DriverLimits', 'certify_driver', 'driver_limits'),
                           'teleop_lmi.driver'))


def __getattr__(name: str) -> Any:
    """Load a name of :mod:`teleop_lmi.certificate` or :mod:`teleop_lmi.driver` on first use."""
    if name not in _LAZY:
        msg = f'module {__name__!r} has no attribute {name!r}'
        raise AttributeError(msg)
    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value
    return value
