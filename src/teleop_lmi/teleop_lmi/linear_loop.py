r"""The nominal linear loop about the synchronized equilibrium (docs/stability.md, section 2).

Both arms are the folded models of eq:finaldyn_f (impedance, friction, gravity) without operator
force; the controller keeps only its linear part, the delayed PD coupling of eq:err-m, eq:err-s,
eq:slide and the k r term of eq:control:
:math:`\tau_i = k(\dot q_j(t-T_j) - \dot q_i) + k\Lambda(q_j(t-T_j) - q_i)`.
The adaptive and robust terms, the saturation and the disturbance f_i are left out.

With :math:`x = [q_m, \dot q_m, q_s, \dot q_s] - x^*` the loop is
:math:`\dot x = A_0 x + A_1 x(t - T_m) + A_2 x(t - T_s)`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from teleop_core.arm import FoldedArm
from teleop_core.config import SideConfig, TeleopConfig
from teleop_lmi.errors import EquilibriumError, LmiInputError

__all__ = [
    'LinearLoop',
    'SideLinearization',
    'finite_difference_matrices',
    'linear_loop',
    'solve_equilibrium',
]

N_STATE = 8
"""Dimension of the loop state x = [q_m, qd_m, q_s, qd_s]."""


@dataclass(frozen=True)
class SideLinearization:
    """Second-order model of one side about q*: M qdd + D qd + K q = tau (all 2x2)."""

    q_star: np.ndarray
    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    static_torque: np.ndarray
    """Controller torque k Lambda e* that holds the arm at q* (zero if e* = 0)."""


@dataclass(frozen=True)
class LinearLoop:
    """The nominal loop x' = A0 x + A1 x(t - T_m) + A2 x(t - T_s) (docs/stability.md, eq. L)."""

    a0: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    master: SideLinearization
    slave: SideLinearization
    k: float
    sliding_lambda: float

    @property
    def x_star(self) -> np.ndarray:
        """Equilibrium state [q_m*, 0, q_s*, 0]."""
        z = np.zeros(2)
        return np.concatenate([self.master.q_star, z, self.slave.q_star, z])

    @property
    def static_error(self) -> np.ndarray:
        """Standing error e_m* = q_s* - q_m* of the equilibrium (rad)."""
        return np.asarray(self.slave.q_star - self.master.q_star, dtype=float)

    def round_trip(self) -> tuple[np.ndarray, np.ndarray]:
        """Return (A, B) of the equivalent single-delay loop z' = A z + B z(t - T_m - T_s).

        z = [x_m(t), x_s(t - T_s)]; the characteristic equation is the same (stability.md, 3.1).
        """
        return self.a0 + self.a2, self.a1.copy()

    def side_blocks(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """Return the local 4x4 block of ``side`` and its 4x4 coupling from the remote side."""
        i = 0 if side == 'master' else 4
        j = 4 - i
        coupling = self.a2 if side == 'master' else self.a1
        return self.a0[i:i + 4, i:i + 4].copy(), coupling[i:i + 4, j:j + 4].copy()


def _arm(side: SideConfig) -> FoldedArm:
    # No operator force: the equilibrium and the linearization are taken without it.
    return FoldedArm(side)


def _static_residual(z: np.ndarray, arms: tuple[FoldedArm, FoldedArm], gain: float) -> np.ndarray:
    qm, qs = z[:2], z[2:]
    zero = np.zeros(2)
    res_m = arms[0].folded_mass_matrix(qm) @ arms[0].acceleration(qm, zero, gain * (qs - qm), 0.0)
    res_s = arms[1].folded_mass_matrix(qs) @ arms[1].acceleration(qs, zero, gain * (qm - qs), 0.0)
    return np.concatenate([res_m, res_s])


def solve_equilibrium(config: TeleopConfig, *, start: np.ndarray | None = None,
                      coupling_gain: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Solve the coupled static equations of both sides (stability.md, eq. E).

    G_m(q_m) + k_c,m sin q_m = k Lambda (q_s - q_m) and G_s(q_s) + k_c,s sin q_s = k Lambda
    (q_m - q_s), with G_i the folded gravity and spring torque of eq:finaldyn.

    :param start: initial guess [q_m, q_s] (default: the slave's initial position on both sides).
    :param coupling_gain: static coupling k Lambda (default: from the configuration).
    :return: (q_m*, q_s*).
    :raises EquilibriumError: the Newton iteration did not converge.
    """
    c = config.controller
    gain = c.k * c.sliding_lambda if coupling_gain is None else coupling_gain
    arms = (_arm(config.master), _arm(config.slave))
    z0 = np.concatenate([config.slave.q0, config.slave.q0]) if start is None else np.asarray(
        start, dtype=float).reshape(4)
    sol = optimize.root(_static_residual, z0, args=(arms, gain), method='hybr', tol=1e-13)
    resid = float(np.max(np.abs(_static_residual(sol.x, arms, gain))))
    if not sol.success or resid > 1e-9:
        msg = (f'static equations not solved from {z0.tolist()}: {sol.message} '
               f'(residual {resid:.2e})')
        raise EquilibriumError(msg)
    return sol.x[:2].copy(), sol.x[2:].copy()


def _stiffness(arm: FoldedArm, q: np.ndarray) -> np.ndarray:
    """d/dq of G_i(q) + k_c sin q (gravity, spring J^T K (H - x_a), Coulomb-like friction)."""
    p = arm.side
    m1, m2, l1, l2, g = p.arm.m1, p.arm.m2, p.arm.l1, p.arm.l2, p.arm.gravity
    s1, s12 = math.sin(q[0]), math.sin(q[0] + q[1])
    kg = np.array([[-(m1 + m2) * g * l1 * s1 - m2 * g * l2 * s12, -m2 * g * l2 * s12],
                   [-m2 * g * l2 * s12, -m2 * g * l2 * s12]])
    j = arm.jacobian(q)
    d = p.impedance.stiffness * (arm.forward_kinematics(q) - np.asarray(p.anchor))
    # dJ/dq_i is Jdot along the unit velocity e_i.
    dj1, dj2 = (arm.jacobian_dot(q, e) for e in np.eye(2))
    ks = p.impedance.stiffness * (j.T @ j) + np.column_stack([dj1.T @ d, dj2.T @ d])
    kc = np.diag(np.asarray(p.coulomb) * np.cos(q))
    return np.asarray(kg + ks + kc, dtype=float)


def _side_linearization(arm: FoldedArm, q: np.ndarray, tau0: np.ndarray) -> SideLinearization:
    p = arm.side
    j = arm.jacobian(q)
    damping = p.impedance.damping * (j.T @ j) + np.diag(p.viscous)
    return SideLinearization(q_star=q.copy(), mass=arm.folded_mass_matrix(q), damping=damping,
                             stiffness=_stiffness(arm, q), static_torque=tau0)


def linear_loop(config: TeleopConfig, *, equilibrium: tuple[np.ndarray, np.ndarray] | None = None
                ) -> LinearLoop:
    """Build A0, A1, A2 of the nominal loop from the arm model and the configuration.

    :param equilibrium: (q_m*, q_s*); solved with :func:`solve_equilibrium` when omitted.
    :raises EquilibriumError: no equilibrium found.
    :raises LmiInputError: the local mass matrix is singular at the equilibrium.
    """
    c = config.controller
    k, lam = c.k, c.sliding_lambda
    qm, qs = solve_equilibrium(config) if equilibrium is None else equilibrium
    arm_m, arm_s = _arm(config.master), _arm(config.slave)
    lin_m = _side_linearization(arm_m, qm, k * lam * (qs - qm))
    lin_s = _side_linearization(arm_s, qs, k * lam * (qm - qs))
    a0 = np.zeros((N_STATE, N_STATE))
    a1 = np.zeros((N_STATE, N_STATE))
    a2 = np.zeros((N_STATE, N_STATE))
    eye = np.eye(2)
    for lin, i, coupling, j in ((lin_m, 0, a2, 4), (lin_s, 4, a1, 0)):
        if np.linalg.cond(lin.mass) > 1e12:
            msg = f'folded mass matrix singular at q* = {lin.q_star.tolist()}'
            raise LmiInputError(msg)
        minv = np.linalg.inv(lin.mass)
        a0[i:i + 2, i + 2:i + 4] = eye
        a0[i + 2:i + 4, i:i + 2] = -minv @ (lin.stiffness + k * lam * eye)
        a0[i + 2:i + 4, i + 2:i + 4] = -minv @ (lin.damping + k * eye)
        coupling[i + 2:i + 4, j:j + 2] = minv * (k * lam)
        coupling[i + 2:i + 4, j + 2:j + 4] = minv * k
    return LinearLoop(a0=a0, a1=a1, a2=a2, master=lin_m, slave=lin_s, k=k, sliding_lambda=lam)


def finite_difference_matrices(config: TeleopConfig, loop: LinearLoop, *, step: float = 1e-6
                               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A0, A1, A2 by central differences of the nonlinear model (arm.acceleration, eq:finaldyn_f).

    The local state, the delayed remote position and the delayed remote velocity are perturbed
    one at a time about the equilibrium; the torque is the linear part of eq:control. The
    disturbance of eq:finaldyn_f is evaluated at t = 0, where it vanishes with its derivative.
    """
    k, lam = loop.k, loop.sliding_lambda
    arms = (_arm(config.master), _arm(config.slave))
    xs = loop.x_star
    a = [np.zeros((N_STATE, N_STATE)) for _ in range(3)]

    def rhs(x_loc: np.ndarray, x_rem: np.ndarray, arm: FoldedArm) -> np.ndarray:
        tau = k * (x_rem[2:] - x_loc[2:]) + k * lam * (x_rem[:2] - x_loc[:2])
        return np.concatenate([x_loc[2:], arm.acceleration(x_loc[:2], x_loc[2:], tau, 0.0)])

    for side, (i, j, delayed) in enumerate(((0, 4, 2), (4, 0, 1))):
        loc0, rem0 = xs[i:i + 4], xs[j:j + 4]
        for col in range(4):
            dv = np.zeros(4)
            dv[col] = step
            arm = arms[side]
            d_loc = (rhs(loc0 + dv, rem0, arm) - rhs(loc0 - dv, rem0, arm)) / (2 * step)
            d_rem = (rhs(loc0, rem0 + dv, arm) - rhs(loc0, rem0 - dv, arm)) / (2 * step)
            a[0][i:i + 4, i + col] = d_loc
            a[delayed][i:i + 4, j + col] = d_rem
    return a[0], a[1], a[2]
