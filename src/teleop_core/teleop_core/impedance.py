r"""The controller's feedback law run where the state is measured: the impedance command.

In driver mode the side runs its controller once per measurement, at the driver's rate (1 kHz),
and its torque acts after a DDS round trip. Held that long, the stiff part of the law,
:math:`k r` with :math:`r = \dot e + \Lambda e`, is a sampled damping of gain k, which needs
:math:`(h + L) k / M` well below 1 and chatters between the torque limits beyond (docs/driver.md).
The impedance command moves that part to the driver, the way a ros2_control controller closes
its loop in the hardware's update at the hardware's rate: the side sends, per measurement, what
the law needs besides the arm's own state, and the driver evaluates eq:control (saturated) on
its own measurement at every step:

    [q_ref1, q_ref2, qd_ref1, qd_ref2, lambda, gain, d_hat, eps]

with :math:`r = (\dot q_{ref} - \dot q) + \lambda (q_{ref} - q)` and
:math:`\tau = \mathrm{sat}((gain + \hat d / (\lVert r\rVert + eps))\, r)`. The reference is the
side's held remote sample, ``gain`` the smooth part of the controller's gain
(:func:`teleop_core.controller.sliding_gain`), ``eps`` = :math:`e^{-a t}`. The adaptive laws, the
RBF network and the remote-signal handling stay in the side's controller; only the law's
evaluation moves, and it is the controller's own (:func:`teleop_core.controller.sliding_torque`).

Fail-safe: a command is checked at entry (:func:`check_command`); the torque is finite and
within the limit whatever the command (a period that is not finite gives zero torque).
"""

from __future__ import annotations

import math

import numpy as np

from teleop_core._jit import njit
from teleop_core.arm import FoldedArm, diverged, rk4_step, state_finite
from teleop_core.config import SafetyParams
from teleop_core.controller import (
    C_A,
    C_LAMBDA,
    O_SIG2,
    S_D,
    S_QDR,
    S_QR,
    S_THETA,
    sliding_gain,
    sliding_torque,
)
from teleop_core.plausibility import Reason, check_state

__all__ = [
    'COMMAND_FIELDS',
    'COMMAND_SIZE',
    'advance_impedance',
    'check_command',
    'command_from_controller',
    'impedance_torque',
]

COMMAND_FIELDS = ('q_ref1', 'q_ref2', 'qd_ref1', 'qd_ref2', 'lambda', 'gain', 'd_hat', 'eps')
"""Layout of an impedance command (std_msgs/Float64MultiArray, labelled with these names)."""
COMMAND_SIZE = len(COMMAND_FIELDS)
I_QREF, I_QDREF, I_LAMBDA, I_GAIN, I_D, I_EPS = 0, 2, 4, 5, 6, 7


def command_from_controller(cp: np.ndarray, s: np.ndarray, out: np.ndarray, t: float
                            ) -> list[float]:
    """The impedance command of the controller state ``s`` at time ``t``.

    ``cp`` is the controller's parameter vector, ``out`` its outputs of the last period (the RBF
    activation ``||sigma||^2`` is taken from there). The estimates are those in ``s``: after a
    period has run, the ones for the next.
    """
    return [float(s[S_QR]), float(s[S_QR + 1]), float(s[S_QDR]), float(s[S_QDR + 1]),
            float(cp[C_LAMBDA]), float(sliding_gain(cp, s[S_THETA], out[O_SIG2])),
            float(s[S_D]), math.exp(-cp[C_A] * t)]


def check_command(safety: SafetyParams, cmd: object) -> Reason | None:
    """The reason to refuse an impedance command, or None.

    Eight finite numbers (:data:`COMMAND_FIELDS`); the reference must pass the joint-state check
    (``safety.*`` position window and velocity limit); lambda, gain, d_hat and eps must be >= 0.
    """
    try:
        values = [float(v) for v in cmd]  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        return Reason.SHAPE
    if len(values) != COMMAND_SIZE:
        return Reason.SHAPE
    if not all(math.isfinite(v) for v in values):
        return Reason.NON_FINITE
    reason = check_state(safety, values[I_QREF:I_QREF + 2], values[I_QDREF:I_QDREF + 2])
    if reason is not None:
        return reason
    if min(values[I_LAMBDA:]) < 0.0:
        return Reason.GAIN
    return None


@njit
def impedance_torque(cmd: np.ndarray, x: np.ndarray, limit: float, tau: np.ndarray) -> bool:
    """The law of command ``cmd`` at arm state ``x`` into ``tau``; False (zero) if not finite."""
    lam = cmd[I_LAMBDA]
    r0 = (cmd[I_QDREF] - x[2]) + lam * (cmd[I_QREF] - x[0])
    r1 = (cmd[I_QDREF + 1] - x[3]) + lam * (cmd[I_QREF + 1] - x[1])
    t0, t1 = sliding_torque(cmd[I_GAIN], cmd[I_D], cmd[I_EPS], r0, r1)
    if not (math.isfinite(t0) and math.isfinite(t1)):
        tau[0] = 0.0
        tau[1] = 0.0
        return False
    tau[0] = min(max(t0, -limit), limit)
    tau[1] = min(max(t1, -limit), limit)
    return True


@njit
def _advance(p: np.ndarray, x: np.ndarray, cmd: np.ndarray, limit: float, k0: int, n: int,
             h: float, op_times: np.ndarray, op_forces: np.ndarray, tau: np.ndarray
             ) -> tuple[int, int]:
    """(step where x stopped being finite or -1, periods whose law was not finite)."""
    faults = 0
    for k in range(k0, k0 + n):
        if not impedance_torque(cmd, x, limit, tau):
            faults += 1
        rk4_step(p, x, tau, k * h, h, op_times, op_forces)
        if not state_finite(x):
            return k, faults
    return -1, faults


def advance_impedance(arm: FoldedArm, x: np.ndarray, cmd: np.ndarray, limit: float, k0: int,
                      n: int, h: float, tau: np.ndarray) -> int:
    """``n`` steps of ``arm`` from step ``k0``, the law of ``cmd`` evaluated at every step.

    ``x`` (the arm state) and ``tau`` (the torque of the last step) are updated in place.
    Returns the number of steps whose law was not finite (zero torque there).

    :raises ArmDivergedError: the arm state stopped being finite.
    """
    if n < 0:
        raise ValueError(f'n must be >= 0, got {n}')
    bad, faults = _advance(arm.params, x, cmd, float(limit), int(k0), int(n), float(h),
                           arm.op_times, arm.op_forces, tau)
    if bad >= 0:
        raise diverged(arm.side.side.value, (bad + 1) * h, x)
    return int(faults)
