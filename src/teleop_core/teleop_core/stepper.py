"""One side's arm and controller advanced together by a fixed step, free of any I/O.

Each step at time t_k: the remote state is reconstructed at t_k - T from the samples received
(:func:`teleop_core.controller.remote_view`, ``timing.reconstruction``), the controller runs on the
local state and that view (:func:`teleop_core.controller.side_control`), then the arm is integrated
over [t_k, t_k + h] with that torque held (classical RK4, :func:`teleop_core.arm.rk4_step`).
Remote samples arrive through :meth:`SideStepper.receive`. Time is kept as an integer
step count so that long runs do not drift.

The offline simulator and the ROS side node run this same stepper (the node calls
:meth:`SideStepper.advance` to catch up with the wall clock).
"""

from __future__ import annotations

import numpy as np

from teleop_core._jit import njit
from teleop_core.arm import FoldedArm, diverged, rk4_step, state_finite
from teleop_core.config import Side, TeleopConfig
from teleop_core.controller import (
    O_TAU,
    S_D,
    S_Q,
    S_QD,
    S_THETA,
    AdaptiveController,
    remote_view,
    side_control,
)
from teleop_core.errors import SampleError
from teleop_core.impedance import COMMAND_SIZE, advance_impedance, command_from_controller
from teleop_core.validate import vec2

__all__ = ['ArmStepper', 'SideStepper', 'side_advance', 'side_step', 'warm_kernels']


@njit
def side_step(p: np.ndarray, cp: np.ndarray, centers: np.ndarray, op_times: np.ndarray,
              op_forces: np.ndarray, s: np.ndarray, k: int, h_ns: int, out: np.ndarray) -> None:
    """Step ``k``: controller at t_k, then RK4 of the arm (state ``s[0:4]``) to t_{k+1}."""
    h = h_ns * 1e-9
    t = k * h_ns * 1e-9
    remote_view(cp, s, t, h)
    side_control(cp, centers, s, t, h, out)
    rk4_step(p, s[0:4], out[O_TAU:O_TAU + 2], t, h, op_times, op_forces)


@njit
def side_advance(p: np.ndarray, cp: np.ndarray, centers: np.ndarray, op_times: np.ndarray,
                 op_forces: np.ndarray, s: np.ndarray, k0: int, n: int, h_ns: int,
                 out: np.ndarray) -> int:
    """``n`` consecutive steps from step index ``k0`` (no remote sample arrives meanwhile).

    Returns -1, or the index of the step after which the arm state stopped being finite (the
    steps stop there).
    """
    for k in range(k0, k0 + n):
        side_step(p, cp, centers, op_times, op_forces, s, k, h_ns, out)
        if not state_finite(s[0:4]):
            return k
    return -1


class SideStepper:
    """Arm plus controller of one side, stepping at ``config.dt``.

    :param config: the validated scenario.
    :param side: which side this is; selects the arm, the impedance and the operator input.
    :param builtin_operator: apply the configured operator profile inside the arm model (the
        offline simulator); ``False`` leaves the operator force to :meth:`set_external_force`
        (a node that receives it as a message).
    """

    def __init__(self, config: TeleopConfig, side: Side | str, *, builtin_operator: bool = True):
        self.side = Side(side)
        self.config = config
        sc = config.side(self.side)
        op = config.operator
        builtin = builtin_operator and self.side is Side.MASTER
        times, forces = (op.switch_times, op.forces) if builtin else ((), ())
        self.arm = FoldedArm(sc, operator_times=times, operator_forces=forces)
        self.controller = AdaptiveController(
            config.controller, config.rbf, reconstruction=config.reconstruction,
            reconstruction_tau=config.reconstruction_tau,
            remote_delay=config.line_delay_to(self.side))
        self.h_ns = round(config.dt * 1e9)
        self.k = 0
        s = self.controller.state
        s[S_Q:S_Q + 2] = sc.q0
        s[S_QD:S_QD + 2] = sc.qd0
        # History before t = 0: the remote side's initial state, at rest.
        self.controller.start_remote(np.asarray(config.side(self.side.remote).q0, dtype=float))
        self.out = self.controller.out  # one output vector, written by advance() and control()

    def set_external_force(self, fx: float, fy: float) -> None:
        """Task-space force on the end effector on top of the configured constant one.

        Held until the next call (the operator force received as a message).

        :raises SampleError: a non-finite component.
        """
        self.arm.set_external_force(fx, fy)

    @property
    def state(self) -> np.ndarray:
        """The flat side state (arm, estimates, held remote sample); see controller.S_*."""
        return self.controller.state

    @property
    def t(self) -> float:
        """Current time, s."""
        return self.k * self.h_ns * 1e-9

    @property
    def t_ns(self) -> int:
        """Current time, ns."""
        return self.k * self.h_ns

    @property
    def q(self) -> np.ndarray:
        """Joint positions."""
        return self.state[S_Q:S_Q + 2].copy()

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities."""
        return self.state[S_QD:S_QD + 2].copy()

    @property
    def estimates(self) -> tuple[float, float]:
        """(theta_hat, d_hat)."""
        return float(self.state[S_THETA]), float(self.state[S_D])

    @property
    def torque(self) -> np.ndarray:
        """Saturated torque applied over the last step."""
        return self.out[O_TAU:O_TAU + 2].copy()

    def set_remote_delay(self, seconds: float) -> None:
        """The delay T in force changed at run time: see the remote signal ``seconds`` late.

        The channel then delivers T less the reconstruction's lead, and the reconstruction,
        which reads one period late itself, is read at that line delay.

        :raises ValueError: not finite, or shorter than the lead.
        """
        self.controller.remote_delay = seconds - self.config.reconstruction_lead

    def receive(self, stamp_ns: int, q: object, qd: object) -> None:
        """Take a remote sample that has already been delayed by the channel.

        :raises SampleError: malformed or non-finite sample.
        """
        self.controller.receive(stamp_ns * 1e-9, vec2(q, 'remote q'), vec2(qd, 'remote qd'))

    def step(self) -> None:
        """Advance one step."""
        self.advance(1)

    def control(self, q: object, qd: object, n: int = 1) -> np.ndarray:
        """Driver mode: run the controller once on a measured arm state, without the arm model.

        The measured ``q``, ``qd`` replace the local state; the controller runs at the current
        time with a period of ``n`` steps (the estimates advance over ``n * dt``), then the time
        advances by ``n`` steps. Returns the saturated torque to send to the arm.

        :raises SampleError: malformed or non-finite measurement.
        :raises ValueError: ``n < 1``.
        """
        if n < 1:
            raise ValueError(f'n must be >= 1, got {n}')
        tau = self.controller.update(vec2(q, 'measured q'), vec2(qd, 'measured qd'), self.t,
                                     n * self.h_ns * 1e-9)
        self.k += n
        return tau

    def advance(self, n: int) -> None:
        """Advance ``n`` steps on the remote samples received so far.

        :raises ArmDivergedError: the arm state stopped being finite; the stepper is left at
            that step and must not be advanced again.
        """
        if n < 0:
            raise ValueError(f'n must be >= 0, got {n}')
        a = self.arm
        bad = side_advance(a.params, self.controller.vector, self.controller.centers, a.op_times,
                           a.op_forces, self.state, self.k, n, self.h_ns, self.out)
        if bad >= 0:
            self.k = bad + 1
            raise diverged(self.side.value, self.t, self.state[0:4])
        self.k += n


class ArmStepper:
    """One side's arm model alone (no controller), stepping at ``config.dt`` with a held torque.

    This is the simulated hardware behind a ros2_control-like topic interface: a torque command is
    held until the next one, and the operator (master) or environment force comes from
    :meth:`set_external_force`. An impedance command (:meth:`command_impedance`) is held the same
    way, its law evaluated at every step (:mod:`teleop_core.impedance`).

    :param config: the validated scenario.
    :param side: which arm (geometry, impedance, friction, initial state).
    """

    def __init__(self, config: TeleopConfig, side: Side | str):
        self.side = Side(side)
        sc = config.side(self.side)
        self.arm = FoldedArm(sc)
        self.h_ns = round(config.dt * 1e9)
        self.k = 0
        self.x = np.array([sc.q0[0], sc.q0[1], sc.qd0[0], sc.qd0[1]], dtype=np.float64)
        self.tau = np.zeros(2)
        self.limit = config.controller.torque_limit
        self.impedance: np.ndarray | None = None
        """The impedance command held (None: the torque command is)."""
        self.impedance_faults = 0
        """Steps whose impedance law was not finite (zero torque there)."""

    @property
    def t_ns(self) -> int:
        """Current time, ns."""
        return self.k * self.h_ns

    def command(self, tau: object) -> None:
        """Hold a new torque command (it replaces a held impedance command).

        :raises SampleError: malformed or non-finite command.
        """
        self.tau = vec2(tau, 'torque command')
        self.impedance = None

    def command_impedance(self, cmd: object) -> None:
        """Hold an impedance command, checked by the caller (:func:`impedance.check_command`).

        :raises SampleError: not :data:`impedance.COMMAND_SIZE` numbers.
        """
        arr = np.array(cmd, dtype=np.float64).reshape(-1)
        if arr.shape != (COMMAND_SIZE,):
            raise SampleError(f'impedance command must have {COMMAND_SIZE} elements, '
                              f'got {arr.shape[0]}')
        self.impedance = arr
        self.tau = self.tau.copy()  # written in place by the law from now on

    def set_external_force(self, fx: float, fy: float) -> None:
        """Task-space force on the end effector on top of the configured constant one.

        :raises SampleError: a non-finite component.
        """
        self.arm.set_external_force(fx, fy)

    def advance(self, n: int) -> None:
        """Integrate ``n`` RK4 steps with the held torque.

        :raises ArmDivergedError: the arm state stopped being finite.
        """
        h = self.h_ns * 1e-9
        if self.impedance is None:
            self.arm.advance(self.x, self.tau, self.k, n, h)
        else:
            self.impedance_faults += advance_impedance(self.arm, self.x, self.impedance,
                                                       self.limit, self.k, n, h, self.tau)
        self.k += n


def warm_kernels(config: TeleopConfig, side: Side = Side.MASTER) -> None:
    """Load the compiled kernels of both steppers (from the on-disk cache, or compile them).

    Every path a node runs (receive, advance, driver-mode control, the stand-alone arm) is
    exercised once on scratch steppers, so that the first real call does not stall a loop.
    """
    scratch = SideStepper(config, side, builtin_operator=False)
    scratch.receive(0, config.side(side.remote).q0, (0.0, 0.0))
    scratch.advance(2)
    scratch.control(config.side(side).q0, (0.0, 0.0), 1)
    arm = ArmStepper(config, side)
    arm.advance(1)
    arm.command_impedance(command_from_controller(scratch.controller.vector, scratch.state,
                                                  scratch.out, scratch.t))
    arm.advance(1)
