"""Offline delay certificate for the teleoperation loop (issue 3).

``certify(config)`` returns a :class:`Certificate`: the configured delays are certified when a
sound, delay-dependent LMI proves the nominal linear loop decays at least at
``config.min_decay_rate``; the exact decay rate from the characteristic roots is reported next
to it, and the paper's printed condition (eq:lmi) is available for comparison only.
See docs/stability.md.
"""

from __future__ import annotations

from teleop_lmi.certify import Certificate, MaxDelay, SweepRow, certify, max_delay, sweep
from teleop_lmi.errors import EquilibriumError, LmiError, LmiInputError

__all__ = [
    'Certificate',
    'EquilibriumError',
    'LmiError',
    'LmiInputError',
    'MaxDelay',
    'SweepRow',
    'certify',
    'max_delay',
    'sweep',
]
