"""The link-loss hold, pure: damp the arm to rest instead of tracking a lost remote.

While a side holds, it stops tracking the remote sample and applies the damping law
``tau = -hold_damping * qdot``, clipped to +-torque_limit per joint (:func:`hold_torque`). The
switch is never a step: :class:`HoldMode` moves the command toward its target (the hold law while
holding, the controller's torque otherwise) at most ``2 * torque_limit / ramp_time`` per second
per joint, so any ramp, in or out, from any command within the limits, ends within ``ramp_time``
when the target stands still. Once the command has caught up with the controller it passes the
controller's torque through unchanged (the nominal loop is untouched).

Driver mode without a fresh local joint state: the joint velocity is unknown, so the damping law
cannot be evaluated; the command is zero effort at once, and ramps back from zero when fresh states
return. See docs/safety.md.
"""

from __future__ import annotations

import math

import numpy as np

from teleop_core.config import SafetyParams

__all__ = ['HoldMode', 'hold_torque']


def hold_torque(qd: object, damping: float, torque_limit: float) -> np.ndarray:
    """The hold law ``-damping * qd``, clipped per joint to +-torque_limit.

    A joint whose velocity is not finite (unknown) gets 0.
    """
    v = np.asarray(qd, dtype=float).reshape(2)
    return np.where(np.isfinite(v), np.clip(-damping * v, -torque_limit, torque_limit), 0.0)


class HoldMode:
    """The command of one side across link loss and return, ramped (module docstring).

    :param safety: ``hold_damping`` and ``ramp_time``.
    :param torque_limit: the actuator limit per joint (``controller.torque_limit``).
    """

    def __init__(self, safety: SafetyParams, torque_limit: float):
        if not (math.isfinite(torque_limit) and torque_limit > 0.0):
            raise ValueError(f'torque_limit must be a finite number > 0, got {torque_limit!r}')
        self.damping = safety.hold_damping
        self.limit = torque_limit
        self.ramp_time = safety.ramp_time
        self.tau = np.zeros(2)
        """The last command."""
        self.holding = False
        self._tracking = True  # caught up with the controller: pass-through

    @property
    def rate(self) -> float:
        """Largest change of the command during a ramp, N m/s per joint (inf: no ramp)."""
        return math.inf if self.ramp_time == 0.0 else 2.0 * self.limit / self.ramp_time

    @property
    def ramping(self) -> bool:
        """The command is still on its way to its target."""
        return not self._tracking and not self.holding

    def command(self, controller_tau: object, qd: object | None, dt: float, *,
                hold: bool) -> np.ndarray:
        """The torque to apply over the next period of ``dt`` seconds.

        :param controller_tau: the controller's torque of this period (ignored while holding).
        :param qd: the local joint velocity, or None when there is no fresh local state (driver
            mode): then the command is zero at once.
        :param hold: the link is lost (no fresh remote sample): hold instead of tracking.
        :returns: a finite torque within +-torque_limit per joint.
        """
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f'dt must be a finite number >= 0, got {dt!r}')
        self.holding = hold
        if qd is None:
            self._tracking = False
            self.tau = np.zeros(2)
            return self.tau.copy()
        if hold:
            self._tracking = False
            target = hold_torque(qd, self.damping, self.limit)
        else:
            target = np.clip(np.asarray(controller_tau, dtype=float).reshape(2),
                             -self.limit, self.limit)
            target = np.where(np.isfinite(target), target, 0.0)
            if self._tracking:
                self.tau = target
                return self.tau.copy()
        step = math.inf if self.ramp_time == 0.0 else self.rate * dt
        delta = target - self.tau
        self.tau = self.tau + np.clip(delta, -step, step)
        if not hold and bool(np.all(np.abs(delta) <= step)):
            self._tracking = True  # caught up: from now on the controller's torque as is
        return self.tau.copy()
