"""The mode of a side node (track / hold / fault) and the torque each mode allows.

* ``TRACK``: the controller's torque (eq:control), as computed.
* ``HOLD``: the link is lost (the newest remote sample is more than ``safety.remote_timeout``
  older than the configured delay) or, in driver mode, the local state is. The side stops
  tracking: the controller and its adaptive laws do not run; the torque is the hold law's (damp
  to rest). Entering and leaving, the torque is ramped over ``safety.ramp_time`` between the
  torque applied before and the new one, so there is no step.
* ``FAULT``: the controller produced a non-finite torque. Latched: the controller state cannot be
  trusted any more; the hold law alone runs for the rest of the run.

Every torque that leaves :meth:`ModeSupervisor.torque` is finite and within the torque limit (a
convex combination of two such torques). The hold law is ``teleop_core.hold.hold_torque``. This
module does not import rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from enum import IntEnum

from teleop_core.config import SafetyParams
from teleop_core.hold import hold_torque

__all__ = ['HoldLaw', 'Mode', 'ModeSupervisor', 'Watchdog', 'damping_hold']

HoldLaw = Callable[[Sequence[float]], tuple[float, float]]
"""Torque of the hold mode for the joint velocities ``qd``."""


class Mode(IntEnum):
    """Mode of a side (its value is the ``mode`` field of ``controller_state``)."""

    TRACK = 0
    HOLD = 1
    FAULT = 2


def damping_hold(damping: float, limit: float) -> HoldLaw:
    """The hold law of ``teleop_core.hold`` (``-damping qd`` clipped; 0 for a non-finite qd)."""
    def law(qd: Sequence[float]) -> tuple[float, float]:
        tau = hold_torque(qd[:2], damping, limit)
        return float(tau[0]), float(tau[1])
    return law


def _finite_clip(tau: Sequence[float], limit: float) -> tuple[float, float] | None:
    if len(tau) < 2 or not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
        return None
    return min(limit, max(-limit, tau[0])), min(limit, max(-limit, tau[1]))


class ModeSupervisor:
    """The mode of one side over its (scenario) time in ns, and the torque to apply.

    :param safety: ``safety.*`` (ramp time, hold damping).
    :param torque_limit: ``controller.torque_limit``, N m per joint.
    :param hold_law: the hold torque; default :func:`damping_hold`.
    """

    def __init__(self, safety: SafetyParams, torque_limit: float,
                 hold_law: HoldLaw | None = None):
        self.mode = Mode.TRACK
        self.limit = torque_limit
        self._ramp_ns = max(1, round(safety.ramp_time * 1e9))
        self._hold = hold_law or damping_hold(safety.hold_damping, torque_limit)
        self._since_ns = -self._ramp_ns
        """When the current mode began (a ramp starts there; none at the start)."""
        self._from = (0.0, 0.0)
        """The torque applied when the current mode began (ramp into hold from it)."""
        self._last = (0.0, 0.0)
        self.transitions: list[tuple[int, str]] = []
        """[time ns, mode name] of every change."""

    def weight(self, t_ns: int) -> float:
        """Progress of the ramp of the current mode at ``t_ns``, 0 to 1."""
        return min(1.0, max(0.0, (t_ns - self._since_ns) / self._ramp_ns))

    def ramping(self, t_ns: int) -> bool:
        """Whether the torque at ``t_ns`` is still a blend (a ramp is under way)."""
        return self.mode is not Mode.FAULT and self.weight(t_ns) < 1.0

    @property
    def runs_controller(self) -> bool:
        """Whether the controller (and its adaptive laws) runs in this mode."""
        return self.mode is Mode.TRACK

    def set_link(self, t_ns: int, ok: bool) -> bool:
        """Track when ``ok`` (the link or local state is fresh), hold otherwise; True on change."""
        if self.mode is Mode.FAULT:
            return False
        wanted = Mode.TRACK if ok else Mode.HOLD
        if wanted is self.mode:
            return False
        self._switch(t_ns, wanted)
        return True

    def fault(self, t_ns: int) -> bool:
        """Enter the latched fault mode; True if it was not in it already."""
        if self.mode is Mode.FAULT:
            return False
        self._switch(t_ns, Mode.FAULT)
        return True

    def applied(self, tau: Sequence[float]) -> None:
        """Note the torque applied by a path that did not ask :meth:`torque` (the compiled one)."""
        self._last = (float(tau[0]), float(tau[1]))

    def _switch(self, t_ns: int, mode: Mode) -> None:
        self.mode = mode
        self._since_ns = t_ns
        self._from = self._last
        self.transitions.append((t_ns, mode.name.lower()))

    def torque(self, t_ns: int, qd: Sequence[float], controller: Sequence[float] | None
               ) -> tuple[float, float]:
        """Torque to apply at ``t_ns``: finite and within the limit whatever the inputs.

        ``controller`` is the controller's torque (None when it did not run). A non-finite one
        enters the fault mode here.
        """
        hold = self._hold(qd)
        ctrl = None if controller is None else _finite_clip(controller, self.limit)
        if controller is not None and ctrl is None:
            self.fault(t_ns)
        w = self.weight(t_ns)
        if self.mode is Mode.FAULT:
            tau = hold
        elif self.mode is Mode.HOLD:
            # From the torque applied at the switch to the hold law's.
            tau = _blend(self._from, hold, w)
        else:
            # Back from the hold law to the controller's (from the start: no hold, w = 1).
            tau = _blend(hold, ctrl if ctrl is not None else hold, w)
        self._last = tau
        return tau


def _blend(a: Sequence[float], b: Sequence[float], w: float) -> tuple[float, float]:
    return (1.0 - w) * a[0] + w * b[0], (1.0 - w) * a[1] + w * b[1]


class Watchdog:
    """Freshness of a stream: fresh while the newest sample is at most ``limit_ns`` old.

    The times are the caller's (scenario time of the stamps for the remote state, ROS time of
    the arrivals for the driver's measurements).

    :param limit_ns: the age beyond which the stream is lost.
    :param newest_ns: the time of the newest sample before any arrives (the start).
    """

    def __init__(self, limit_ns: int, newest_ns: int = 0):
        self.limit_ns = limit_ns
        self.newest_ns = newest_ns
        self.max_age_ns = 0
        """Largest age seen by :meth:`fresh`."""

    def feed(self, t_ns: int) -> None:
        """A sample of time ``t_ns`` arrived."""
        self.newest_ns = max(self.newest_ns, t_ns)

    def age_ns(self, now_ns: int) -> int:
        """Age of the newest sample at ``now_ns``."""
        return now_ns - self.newest_ns

    def fresh(self, now_ns: int) -> bool:
        """Whether the newest sample is at most the limit old at ``now_ns``."""
        age = self.age_ns(now_ns)
        self.max_age_ns = max(self.max_age_ns, age)
        return age <= self.limit_ns

    @property
    def deadline_ns(self) -> int:
        """First time at which the stream is lost unless a newer sample arrives."""
        return self.newest_ns + self.limit_ns + 1
