r"""The 2R point-mass arm, bare and with the operator/environment impedance folded in.

Model (docs/paper.md, arm model): masses at the link ends, angles from the horizontal, gravity
along -y. The printed C, G, J of the paper have typos; this module implements the standard model.

* bare arm: :math:`M_q(q)\ddot q + C_q(q,\dot q)\dot q + G_q(q) = \tau`;
* folded (eq:finaldyn, eq:finaldyn_f):
  :math:`M_i = M_q + J^T M_k J`, :math:`C_i = C_q + J^T M_k \dot J + J^T B_k J`,
  :math:`G_i = G_q + J^T K_k (H(q) - x_a)`, plus friction :math:`f_c = f_d\dot q + k\sin q`,
  disturbance :math:`f = g_d [q_1\dot q_1 \sin t, q_2 \dot q_2 \sin t]` and the task-space
  force :math:`\tau_{ext} = J^T (f_{const} + [f_h^*(t), 0])`.

The kernels work on a flat parameter vector (indices ``P_*``) so that the compiled inner loop can
use them; :class:`TwoLinkArm` and :class:`FoldedArm` are the typed public face.
"""

from __future__ import annotations

import math

import numpy as np

from teleop_core._jit import njit
from teleop_core.config import SideConfig
from teleop_core.errors import ArmDivergedError, SampleError
from teleop_core.validate import vec2

__all__ = ['FoldedArm', 'TwoLinkArm', 'diverged', 'rk4_advance', 'rk4_step', 'state_finite']

# Layout of the side parameter vector.
P_M1, P_M2, P_L1, P_L2, P_G = 0, 1, 2, 3, 4
P_MK, P_BK, P_KK, P_AX, P_AY = 5, 6, 7, 8, 9
P_FD1, P_FD2, P_KC1, P_KC2, P_DIST = 10, 11, 12, 13, 14
P_FX, P_FY = 15, 16
P_SIZE = 17


@njit
def mass_matrix_bare(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """M_q(q) of eq:M_qi_Results."""
    m1, m2, l1, l2 = p[P_M1], p[P_M2], p[P_L1], p[P_L2]
    c2 = math.cos(q[1])
    m = np.empty((2, 2))
    m[0, 0] = (m1 + m2) * l1 * l1 + m2 * l2 * l2 + 2.0 * m2 * l1 * l2 * c2
    m[0, 1] = m2 * l2 * l2 + m2 * l1 * l2 * c2
    m[1, 0] = m[0, 1]
    m[1, 1] = m2 * l2 * l2
    return m


@njit
def coriolis_bare(p: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Christoffel C_q(q, qd) = m2 l1 l2 sin q2 [[-qd2, -(qd1+qd2)], [qd1, 0]]."""
    h = p[P_M2] * p[P_L1] * p[P_L2] * math.sin(q[1])
    c = np.empty((2, 2))
    c[0, 0] = -h * qd[1]
    c[0, 1] = -h * (qd[0] + qd[1])
    c[1, 0] = h * qd[0]
    c[1, 1] = 0.0
    return c


@njit
def gravity_bare(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """G_q(q) = [(m1+m2) g l1 c1 + m2 g l2 c12, m2 g l2 c12]."""
    g = p[P_G]
    c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
    out = np.empty(2)
    out[1] = p[P_M2] * g * p[P_L2] * c12
    out[0] = (p[P_M1] + p[P_M2]) * g * p[P_L1] * c1 + out[1]
    return out


@njit
def jacobian_k(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Task-space Jacobian J(q) of H(q)."""
    l1, l2 = p[P_L1], p[P_L2]
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    j = np.empty((2, 2))
    j[0, 0] = -l1 * s1 - l2 * s12
    j[0, 1] = -l2 * s12
    j[1, 0] = l1 * c1 + l2 * c12
    j[1, 1] = l2 * c12
    return j


@njit
def jacobian_dot_k(p: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Time derivative of J along (q, qd)."""
    l1, l2 = p[P_L1], p[P_L2]
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    w1, w12 = qd[0], qd[0] + qd[1]
    jd = np.empty((2, 2))
    jd[0, 0] = -l1 * c1 * w1 - l2 * c12 * w12
    jd[0, 1] = -l2 * c12 * w12
    jd[1, 0] = -l1 * s1 * w1 - l2 * s12 * w12
    jd[1, 1] = -l2 * s12 * w12
    return jd


@njit
def forward_kinematics_k(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """End-effector position H(q) = [l1 c1 + l2 c12, l1 s1 + l2 s12]."""
    out = np.empty(2)
    out[0] = p[P_L1] * math.cos(q[0]) + p[P_L2] * math.cos(q[0] + q[1])
    out[1] = p[P_L1] * math.sin(q[0]) + p[P_L2] * math.sin(q[0] + q[1])
    return out


@njit
def folded_terms(p: np.ndarray, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                        np.ndarray]:
    """(M_i, C_i, G_i) of eq:finaldyn with the impedance folded in."""
    j = jacobian_k(p, q)
    jd = jacobian_dot_k(p, q, qd)
    mk, bk, kk = p[P_MK], p[P_BK], p[P_KK]
    x = forward_kinematics_k(p, q)
    dx = np.empty(2)
    dx[0] = x[0] - p[P_AX]
    dx[1] = x[1] - p[P_AY]
    m = mass_matrix_bare(p, q) + mk * (j.T @ j)
    c = coriolis_bare(p, q, qd) + mk * (j.T @ jd) + bk * (j.T @ j)
    g = gravity_bare(p, q) + kk * (j.T @ dx)
    return m, c, g


@njit
def _step_force(times: np.ndarray, forces: np.ndarray, t: float) -> float:
    # Right-continuous piecewise constant profile; forces has len(times) + 1 entries.
    if forces.shape[0] == 0:
        return 0.0
    return float(forces[np.searchsorted(times, t, side='right')])


@njit
def acceleration(p: np.ndarray, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, t: float,
                 op_times: np.ndarray, op_forces: np.ndarray) -> np.ndarray:
    """Qdd of eq:finaldyn_f: M_i qdd = tau + tau_ext - C_i qd - G_i - f_i - f_ci.

    Written out for 2x2 (closed-form solve, no temporaries) because it runs four times per step.
    """
    l1, l2 = p[P_L1], p[P_L2]
    m1, m2, g = p[P_M1], p[P_M2], p[P_G]
    mk, bk, kk = p[P_MK], p[P_BK], p[P_KK]
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    s2, c2 = math.sin(q[1]), math.cos(q[1])
    w1, w12 = qd[0], qd[0] + qd[1]
    # J and Jdot
    j00, j01 = -l1 * s1 - l2 * s12, -l2 * s12
    j10, j11 = l1 * c1 + l2 * c12, l2 * c12
    jd00, jd01 = -l1 * c1 * w1 - l2 * c12 * w12, -l2 * c12 * w12
    jd10, jd11 = -l1 * s1 * w1 - l2 * s12 * w12, -l2 * s12 * w12
    # Folded inertia M_q + mk J^T J
    a = m2 * l1 * l2 * c2
    b22 = m2 * l2 * l2
    m00 = (m1 + m2) * l1 * l1 + b22 + 2.0 * a + mk * (j00 * j00 + j10 * j10)
    m01 = b22 + a + mk * (j00 * j01 + j10 * j11)
    m11 = b22 + mk * (j01 * j01 + j11 * j11)
    # Task-space velocity, the impedance force terms and J^T of them.
    xd0 = j00 * qd[0] + j01 * qd[1]
    xd1 = j10 * qd[0] + j11 * qd[1]
    jdq0 = jd00 * qd[0] + jd01 * qd[1]
    jdq1 = jd10 * qd[0] + jd11 * qd[1]
    x0 = l1 * c1 + l2 * c12 - p[P_AX]
    x1 = l1 * s1 + l2 * s12 - p[P_AY]
    fh = _step_force(op_times, op_forces, t)
    # Task-space force acting on the arm: -(mk Jdot qd + bk xd + kk (x - xa)) + external.
    f0 = -(mk * jdq0 + bk * xd0 + kk * x0) + p[P_FX] + fh
    f1 = -(mk * jdq1 + bk * xd1 + kk * x1) + p[P_FY]
    h = m2 * l1 * l2 * s2
    st = math.sin(t)
    g2 = m2 * g * l2 * c12
    r0 = (tau[0] + j00 * f0 + j10 * f1
          - (-h * qd[1] * qd[0] - h * w12 * qd[1])
          - ((m1 + m2) * g * l1 * c1 + g2)
          - p[P_DIST] * q[0] * qd[0] * st
          - (p[P_FD1] * qd[0] + p[P_KC1] * s1))
    r1 = (tau[1] + j01 * f0 + j11 * f1
          - h * qd[0] * qd[0]
          - g2
          - p[P_DIST] * q[1] * qd[1] * st
          - (p[P_FD2] * qd[1] + p[P_KC2] * s2))
    det = m00 * m11 - m01 * m01
    out = np.empty(2)
    out[0] = (m11 * r0 - m01 * r1) / det
    out[1] = (m00 * r1 - m01 * r0) / det
    return out


@njit
def rk4_step(p: np.ndarray, x: np.ndarray, tau: np.ndarray, t: float, h: float,
             op_times: np.ndarray, op_forces: np.ndarray) -> None:
    """Advance the arm state ``x = [q1, q2, qd1, qd2]`` in place by one classical RK4 step.

    The torque is held over the step (the controller is sampled at the step rate).
    """
    q = x[0:2].copy()
    v = x[2:4].copy()
    a1 = acceleration(p, q, v, tau, t, op_times, op_forces)
    q2 = q + 0.5 * h * v
    v2 = v + 0.5 * h * a1
    a2 = acceleration(p, q2, v2, tau, t + 0.5 * h, op_times, op_forces)
    q3 = q + 0.5 * h * v2
    v3 = v + 0.5 * h * a2
    a3 = acceleration(p, q3, v3, tau, t + 0.5 * h, op_times, op_forces)
    q4 = q + h * v3
    v4 = v + h * a3
    a4 = acceleration(p, q4, v4, tau, t + h, op_times, op_forces)
    x[0:2] = q + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
    x[2:4] = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)


@njit
def state_finite(x: np.ndarray) -> bool:
    """All four entries of the arm state ``[q1, q2, qd1, qd2]`` are finite."""
    return (math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2])
            and math.isfinite(x[3]))


@njit
def rk4_advance(p: np.ndarray, x: np.ndarray, tau: np.ndarray, k0: int, n: int, h: float,
                op_times: np.ndarray, op_forces: np.ndarray) -> int:
    """``n`` RK4 steps of ``x`` in place from step index ``k0`` (t = k h), torque held.

    Returns -1, or the index of the step after which ``x`` stopped being finite (and stops there).
    """
    for k in range(k0, k0 + n):
        rk4_step(p, x, tau, k * h, h, op_times, op_forces)
        if not state_finite(x):
            return k
    return -1


def diverged(side: str, t: float, x: np.ndarray) -> ArmDivergedError:
    """The error for ``side``'s arm whose state ``x`` is no longer finite at time ``t`` (s)."""
    return ArmDivergedError(
        f'the simulated {side} arm diverged at t = {t:.4f} s: its state is no longer finite '
        f'(q = [{x[0]:.3g}, {x[1]:.3g}] rad, qd = [{x[2]:.3g}, {x[3]:.3g}] rad/s): an absurd '
        'force or torque, or a step too long for its dynamics; the run stops')


class TwoLinkArm:
    """The bare 2R arm of the paper (no impedance, friction or disturbance).

    >>> arm = TwoLinkArm(m1=1.5, m2=1.0, l1=0.6, l2=0.4)
    >>> arm.forward_kinematics([0.0, 0.0]).tolist()
    [1.0, 0.0]
    """

    def __init__(self, *, m1: float, m2: float, l1: float, l2: float, gravity: float = 9.81):
        for name, val in (('m1', m1), ('m2', m2), ('l1', l1), ('l2', l2)):
            if not (math.isfinite(val) and val > 0):
                raise ValueError(f'{name} must be a finite positive number, got {val!r}')
        self.params = np.zeros(P_SIZE)
        self.params[[P_M1, P_M2, P_L1, P_L2, P_G]] = (m1, m2, l1, l2, gravity)

    def mass_matrix(self, q: object) -> np.ndarray:
        """Inertia M_q(q), symmetric positive definite (Property 1)."""
        return mass_matrix_bare(self.params, vec2(q, 'q'))

    def coriolis_matrix(self, q: object, qd: object) -> np.ndarray:
        """Coriolis/centripetal matrix C_q(q, qd), with Mdot - 2 C skew-symmetric."""
        return coriolis_bare(self.params, vec2(q, 'q'), vec2(qd, 'qd'))

    def gravity(self, q: object) -> np.ndarray:
        """Gravity torque G_q(q)."""
        return gravity_bare(self.params, vec2(q, 'q'))

    def jacobian(self, q: object) -> np.ndarray:
        """Task-space Jacobian J(q) = dH/dq."""
        return jacobian_k(self.params, vec2(q, 'q'))

    def jacobian_dot(self, q: object, qd: object) -> np.ndarray:
        """Time derivative of J(q) along qd."""
        return jacobian_dot_k(self.params, vec2(q, 'q'), vec2(qd, 'qd'))

    def forward_kinematics(self, q: object) -> np.ndarray:
        """End-effector position H(q)."""
        return forward_kinematics_k(self.params, vec2(q, 'q'))

    def potential_energy(self, q: object) -> float:
        """Gravity potential of the two point masses (zero at y = 0)."""
        qq = vec2(q, 'q')
        p = self.params
        y1 = p[P_L1] * math.sin(qq[0])
        y2 = y1 + p[P_L2] * math.sin(qq[0] + qq[1])
        return float(p[P_G] * (p[P_M1] * y1 + p[P_M2] * y2))


class FoldedArm(TwoLinkArm):
    """One side's arm with impedance, friction and disturbance folded in (eq:finaldyn_f)."""

    def __init__(self, side: SideConfig, *, operator_times: object = (),
                 operator_forces: object = ()):
        a, imp = side.arm, side.impedance
        super().__init__(m1=a.m1, m2=a.m2, l1=a.l1, l2=a.l2, gravity=a.gravity)
        p = self.params
        p[[P_MK, P_BK, P_KK]] = (imp.mass, imp.damping, imp.stiffness)
        p[[P_AX, P_AY]] = side.anchor
        p[[P_FD1, P_FD2]] = side.viscous
        p[[P_KC1, P_KC2]] = side.coulomb
        p[P_DIST] = side.disturbance_gain
        p[[P_FX, P_FY]] = side.external_force
        self.side = side
        self.op_times = np.asarray(operator_times, dtype=float).reshape(-1)
        self.op_forces = np.asarray(operator_forces, dtype=float).reshape(-1)
        if self.op_forces.size and self.op_forces.size != self.op_times.size + 1:
            raise ValueError('operator_forces must have one element more than operator_times')

    def set_external_force(self, fx: float, fy: float) -> None:
        """Task-space force on the end effector, added to the configured constant one.

        :raises SampleError: a non-finite component.
        """
        f = vec2((fx, fy), 'external force')
        self.params[P_FX] = self.side.external_force[0] + f[0]
        self.params[P_FY] = self.side.external_force[1] + f[1]

    def folded_mass_matrix(self, q: object) -> np.ndarray:
        """M_i(q) = M_q + J^T M_k J."""
        return folded_terms(self.params, vec2(q, 'q'), np.zeros(2))[0]

    def folded_coriolis_matrix(self, q: object, qd: object) -> np.ndarray:
        """C_i(q, qd) = C_q + J^T M_k Jdot + J^T B_k J."""
        return folded_terms(self.params, vec2(q, 'q'), vec2(qd, 'qd'))[1]

    def folded_gravity(self, q: object) -> np.ndarray:
        """G_i(q) = G_q + J^T K_k (H(q) - x_anchor)."""
        return folded_terms(self.params, vec2(q, 'q'), np.zeros(2))[2]

    def spring_energy(self, q: object) -> float:
        """Potential of the impedance spring, K_k |H(q) - x_anchor|^2 / 2."""
        dx = self.forward_kinematics(q) - self.params[[P_AX, P_AY]]
        return float(0.5 * self.params[P_KK] * dx @ dx)

    def acceleration(self, q: object, qd: object, tau: object, t: float) -> np.ndarray:
        """Joint acceleration of eq:finaldyn_f under torque ``tau`` at time ``t``."""
        return acceleration(self.params, vec2(q, 'q'), vec2(qd, 'qd'), vec2(tau, 'tau'),
                            float(t), self.op_times, self.op_forces)

    def step(self, x: np.ndarray, tau: object, t: float, h: float) -> None:
        """One RK4 step of ``x = [q, qd]`` in place with the torque held."""
        _check_state(x)
        rk4_step(self.params, x, vec2(tau, 'tau'), float(t), float(h), self.op_times,
                 self.op_forces)

    def advance(self, x: np.ndarray, tau: object, k0: int, n: int, h: float) -> None:
        """``n`` RK4 steps of ``x`` in place from step ``k0`` (t = k h), torque held.

        One compiled call, for catch-up and prediction loops.

        :raises ArmDivergedError: the state stopped being finite (``x`` holds it at that step).
        """
        _check_state(x)
        if n < 0:
            raise ValueError(f'n must be >= 0, got {n}')
        bad = rk4_advance(self.params, x, vec2(tau, 'tau'), int(k0), int(n), float(h),
                          self.op_times, self.op_forces)
        if bad >= 0:
            raise diverged(self.side.side.value, (bad + 1) * h, x)


def _check_state(x: np.ndarray) -> None:
    if x.shape != (4,) or x.dtype != np.float64:
        raise SampleError(f'arm state must be a float64 array of shape (4,), got '
                          f'{x.dtype} {x.shape}')
