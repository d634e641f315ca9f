"""The certificate a run-time delay update must pass: the one the launcher applies at start.

``teleop_lmi.certify(config, condition='sound')`` with the running gains and the new delays;
loaded on first use (cvxpy and scipy take over a second to import).
"""

from __future__ import annotations

from dataclasses import dataclass

from teleop_core.config import TeleopConfig

__all__ = ['DelayVerdict', 'certify_delays']


@dataclass(frozen=True)
class DelayVerdict:
    """Whether the delays of a configuration are certified, and the certificate's message."""

    certified: bool
    message: str


def certify_delays(config: TeleopConfig) -> DelayVerdict:
    """The sound certificate of ``config``'s delays (its gains, its decay rate)."""
    from teleop_lmi import certify  # heavy, and needed only for an update

    cert = certify(config, condition='sound')
    return DelayVerdict(bool(cert.certified), str(cert.message))
