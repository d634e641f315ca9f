"""A side stepper advanced under its :class:`~teleop_runtime.side_mode.ModeSupervisor` (sim mode).

While the side tracks and no ramp is under way, the compiled path runs (one call per chunk, as
before); its result is checked and a chunk that produced a non-finite torque or state is rolled
back and stepped again in the fault mode. While holding, ramping or in fault, the side advances
one step at a time here: the controller runs only when tracking (eq:control, then the
supervisor's blend), the arm is integrated under the torque the supervisor allows. The link
watchdog is checked at every stop, and a chunk never crosses its deadline
(:meth:`GuardedStepper.next_event`, the ``at_stop`` of :class:`teleop_core.catch_up.CatchUp`).

An arm whose state stops being finite under a finite, bounded torque has diverged:
:class:`teleop_runtime.errors.ArmDivergedError`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from teleop_core.controller import O_FAULT, O_TAU, S_QD, side_control
from teleop_core.stepper import SideStepper
from teleop_runtime.errors import ArmDivergedError
from teleop_runtime.side_mode import Mode, ModeSupervisor, Watchdog

__all__ = ['GuardedStepper']


class GuardedStepper:
    """``stepper`` under ``supervisor``, its link watched by ``link`` (scenario time, ns).

    :param on_change: called with the new mode and the time (ns) at every change of mode.
    """

    def __init__(self, stepper: SideStepper, supervisor: ModeSupervisor, link: Watchdog,
                 on_change: Callable[[Mode, int], None]):
        self.stepper = stepper
        self.supervisor = supervisor
        self.link = link
        self._on_change = on_change
        self._h = stepper.h_ns * 1e-9

    @property
    def k(self) -> int:
        """Current step."""
        return self.stepper.k

    def next_event(self) -> int | None:
        """Update the mode from the link at the current step; the next step to check again."""
        st, sup = self.stepper, self.supervisor
        t_ns = st.t_ns
        if sup.set_link(t_ns, self.link.fresh(t_ns)):
            self._on_change(sup.mode, t_ns)
        if sup.mode is Mode.TRACK:
            return -(-self.link.deadline_ns // st.h_ns)  # ceil: the first step past the deadline
        return None

    def advance(self, n: int) -> None:
        """Advance ``n`` steps in the current mode."""
        st, sup = self.stepper, self.supervisor
        if sup.mode is Mode.TRACK and not sup.ramping(st.t_ns):
            self._compiled(n)
        else:
            for _ in range(n):
                self._one()

    def _compiled(self, n: int) -> None:
        st = self.stepper
        before = st.state.copy()
        st.advance(n)
        tau = st.out[O_TAU:O_TAU + 2]
        # The kernel commands zero torque and raises O_FAULT on a non-finite intermediate.
        if (np.isfinite(tau).all() and np.isfinite(st.state).all()
                and st.out[O_FAULT] == 0.0):
            self.supervisor.applied((float(tau[0]), float(tau[1])))
            return
        # Roll the chunk back: nothing non-finite may be applied, even inside the kernel.
        st.state[:] = before
        st.k -= n
        if self.supervisor.fault(st.t_ns):
            self._on_change(Mode.FAULT, st.t_ns)
        for _ in range(n):
            self._one()

    def _one(self) -> None:
        """One step: the controller if tracking, the supervisor's torque, one RK4 step."""
        st, sup = self.stepper, self.supervisor
        s, out, t_ns = st.state, st.out, st.t_ns
        t = t_ns * 1e-9
        mode = sup.mode
        ctrl = None
        if sup.runs_controller:
            side_control(st.controller.vector, st.controller.centers, s, t, self._h, out)
            ctrl = ((float(out[O_TAU]), float(out[O_TAU + 1])) if out[O_FAULT] == 0.0
                    else (float('nan'), float('nan')))  # the supervisor's fault entry
        tau = sup.torque(t_ns, (float(s[S_QD]), float(s[S_QD + 1])), ctrl)
        if sup.mode is not mode:
            self._on_change(sup.mode, t_ns)
        out[O_TAU], out[O_TAU + 1] = tau
        st.arm.step(s[0:4], out[O_TAU:O_TAU + 2], t, self._h)
        st.k += 1
        if not np.isfinite(s[0:4]).all():
            raise ArmDivergedError(
                f'{st.side.value} arm state is not finite at t = {st.t:.4f} s under the bounded '
                f'torque [{tau[0]:.3g}, {tau[1]:.3g}] N m: the simulated arm diverged')
