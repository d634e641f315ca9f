r"""The adaptive RBF sliding-mode controller of one side (eq:err-m .. eq:adapt-d).

For side i with counterpart j and the remote sample held from the channel
(:math:`q_j, \dot q_j, \ddot q_j` at :math:`t - T`):

* :math:`e_i = q_j(t-T) - q_i(t)`, :math:`r_i = \dot e_i + \Lambda_i e_i` (eq:err-m, eq:slide);
* :math:`\tau_i = k_i r_i + \frac{r_i}{2a_i^2}\hat\theta_i\lVert\sigma_i\rVert^2
  + \frac{r_i}{\lVert r_i\rVert + e^{-a_i t}}\hat d_i` (eq:control), then saturated per joint;
* :math:`\dot{\hat\theta}_i = \frac{\lambda_i}{2a_i^2}r_i^Tr_i\lVert\sigma_i\rVert^2
  - \psi_i\hat\theta_i` (eq:adapt-theta),
  :math:`\dot{\hat d}_i = \frac{\gamma_i r_i^Tr_i}{\lVert r_i\rVert + e^{-a_i t}}
  - \upsilon_i\hat d_i` (eq:adapt-d). The adaptive laws use r as is (not the saturated torque).

The controller is sampled: it runs once per step h and holds its torque over the step. The
estimates are advanced by the exact solution of their laws with the inputs held over the step
(:math:`\hat\theta^+ = e^{-\psi h}\hat\theta + u(1-e^{-\psi h})/\psi`), which keeps them
non-negative for any h.

Fail-safe (docs/safety.md): the estimates are projected onto [0, theta_hat_max] and [0, d_hat_max]
after each update (the projection modification of the adaptive law, Ioannou and Sun, *Robust
Adaptive Control*, 1996; with the exact-leak update it is a clip), so that no input, however absurd,
winds them up beyond a known bound. A period in which any intermediate result is not finite is a
fault: the command is zero torque, every other output is 0, ``O_FAULT`` is 1 and the estimates keep
their previous values. The torque is therefore always finite and within +-torque_limit.

The remote acceleration is not in a JointState; :func:`receive_remote` estimates it at the
receiver from consecutive delayed velocity samples, low-pass filtered (docs/paper.md).

Between two remote samples the controller sees the reconstruction of
:mod:`teleop_core.reconstruction` (docs/sampled_link.md): :func:`receive_remote` holds the newest
sample in the view and pushes it into the reconstruction's state, and :func:`remote_view`, run
before each period, replaces the view with the reconstructed remote state at ``t - T``: it reads
the reconstruction at ``t`` less the line's delay, and interpolation adds its one period. With
``zoh`` the view is the held newest sample, what :class:`AdaptiveController` alone uses.
"""

from __future__ import annotations

import math

import numpy as np

from teleop_core._jit import njit
from teleop_core.config import ControllerParams, RbfParams
from teleop_core.rbf import rbf_sqnorm
from teleop_core.reconstruction import (
    R_COUNT,
    R_S1,
    R_SIZE,
    R_X1,
    ZOH,
    recon_init,
    recon_params,
    recon_push,
    recon_step,
)

__all__ = [
    'AdaptiveController',
    'controller_vector',
    'receive_remote',
    'remote_view',
    'side_control',
    'sliding_gain',
    'sliding_torque',
]

# Side state vector: arm, estimates, the remote state the controller sees (S_QR .. S_QDR + 1, in
# the reconstruction's channel order q0, q1, qd0, qd1), the acceleration estimate, then the
# reconstruction's own state (R_SIZE values: the newest samples, their stamps, their count).
S_Q, S_QD, S_THETA, S_D = 0, 2, 4, 5
S_QR, S_QDR, S_QDDR = 6, 8, 10
S_RECON = 12
S_SIZE = S_RECON + R_SIZE
# Controller outputs of the last step.
# O_FAULT is 1 when the period was not finite (then the torque is 0), else 0.
O_TAU, O_R, O_E, O_SIG2, O_SAT, O_TAU_RAW, O_FAULT = 0, 2, 4, 6, 7, 8, 10
O_SIZE = 11
# Controller parameter vector.
# C_RMODE, C_RTAU: the reconstruction's parameter vector (its mode and filter constant);
# C_RDELAY: the delay of the line the samples come through (T less the reconstruction's lead:
# interpolation reads one period late itself), s; the reconstruction is read at t - C_RDELAY.
(C_K, C_A, C_LAMBDA, C_LAM, C_GAMMA, C_PSI, C_UPS, C_TMAX, C_ATAU, C_INVW2,
 C_THMAX, C_DMAX, C_RMODE, C_RTAU, C_RDELAY) = range(15)
C_SIZE = 15


def controller_vector(c: ControllerParams, rbf: RbfParams, *, reconstruction: str = 'zoh',
                      reconstruction_tau: float = 0.0, remote_delay: float = 0.0) -> np.ndarray:
    """Pack controller gains, the RBF width and the remote reconstruction for the kernels.

    :raises ValueError: unknown reconstruction mode, or a filter mode without a time constant.
    """
    v = np.empty(C_SIZE)
    v[[C_K, C_A, C_LAMBDA, C_LAM, C_GAMMA, C_PSI, C_UPS, C_TMAX, C_ATAU, C_THMAX, C_DMAX]] = (
        c.k, c.a, c.sliding_lambda, c.lam, c.gamma, c.psi, c.upsilon, c.torque_limit,
        c.accel_filter_tau, c.theta_hat_max, c.d_hat_max)
    v[C_INVW2] = 1.0 / (rbf.width * rbf.width)
    v[C_RMODE:C_RTAU + 1] = recon_params(reconstruction, reconstruction_tau)
    v[C_RDELAY] = remote_delay
    return v


@njit
def _exact_leak(x: float, u: float, leak: float, h: float) -> float:
    # Exact solution of x' = u - leak x over h with u held.
    decay = math.exp(-leak * h)
    return x * decay - u * math.expm1(-leak * h) / leak


@njit
def sliding_gain(cp: np.ndarray, theta: float, sig2: float) -> float:
    """The smooth part of eq:control's gain on r: k + theta_hat ||sigma||^2 / (2 a^2)."""
    a = cp[C_A]
    return float(cp[C_K] + theta * sig2 / (2.0 * a * a))


@njit
def sliding_torque(gain: float, d: float, eps: float, r0: float, r1: float
                   ) -> tuple[float, float]:
    """eq:control before saturation: (gain + d / (||r|| + eps)) r, with eps = e^{-a t}.

    The side's controller and a driver that runs the law at its own rate
    (:mod:`teleop_core.impedance`) both evaluate it here.
    """
    g = gain + d / (math.sqrt(r0 * r0 + r1 * r1) + eps)
    return g * r0, g * r1


@njit
def side_control(cp: np.ndarray, centers: np.ndarray, s: np.ndarray, t: float, h: float,
                 out: np.ndarray) -> None:
    """One controller period at time ``t``: torque into ``out``, estimates advanced in ``s``.

    Implements eq:err-m/eq:err-s, eq:slide, eq:control (saturated), eq:adapt-theta, eq:adapt-d
    with the estimates projected onto their bounds. A non-finite period is a fault (module
    docstring): zero torque, ``out[O_FAULT] = 1``, estimates unchanged.
    """
    lam = cp[C_LAMBDA]
    e0 = s[S_QR] - s[S_Q]
    e1 = s[S_QR + 1] - s[S_Q + 1]
    r0 = (s[S_QDR] - s[S_QD]) + lam * e0
    r1 = (s[S_QDR + 1] - s[S_QD + 1]) + lam * e1
    # X_i = [qdd_j, qd_j, q_j](t - T), [qd_i, q_i](t)
    x = np.empty(10)
    x[0], x[1] = s[S_QDDR], s[S_QDDR + 1]
    x[2], x[3] = s[S_QDR], s[S_QDR + 1]
    x[4], x[5] = s[S_QR], s[S_QR + 1]
    x[6], x[7] = s[S_QD], s[S_QD + 1]
    x[8], x[9] = s[S_Q], s[S_Q + 1]
    sig2 = rbf_sqnorm(x, centers, cp[C_INVW2])
    a = cp[C_A]
    rr = r0 * r0 + r1 * r1
    rn = math.sqrt(rr)
    ea = math.exp(-a * t)
    theta, d = s[S_THETA], s[S_D]
    t0, t1 = sliding_torque(sliding_gain(cp, theta, sig2), d, ea, r0, r1)
    theta_new = _exact_leak(theta, cp[C_LAM] / (2.0 * a * a) * rr * sig2, cp[C_PSI], h)
    d_new = _exact_leak(d, cp[C_GAMMA] * rr / (rn + ea), cp[C_UPS], h)
    if not (math.isfinite(t0) and math.isfinite(t1) and math.isfinite(theta_new)
            and math.isfinite(d_new)):
        # NaN fails every comparison, so it would pass the saturation: refuse it here.
        out[:] = 0.0
        out[O_FAULT] = 1.0
        return
    tmax = cp[C_TMAX]
    out[O_TAU_RAW], out[O_TAU_RAW + 1] = t0, t1
    sat = 0.0
    if t0 > tmax or t0 < -tmax:
        t0 = tmax if t0 > 0 else -tmax
        sat = 1.0
    if t1 > tmax or t1 < -tmax:
        t1 = tmax if t1 > 0 else -tmax
        sat = 1.0
    out[O_TAU], out[O_TAU + 1] = t0, t1
    out[O_R], out[O_R + 1] = r0, r1
    out[O_E], out[O_E + 1] = e0, e1
    out[O_SIG2] = sig2
    out[O_SAT] = sat
    out[O_FAULT] = 0.0
    # Projection onto [0, max] (Ioannou and Sun 1996): after the exact-leak update, a clip.
    s[S_THETA] = min(max(theta_new, 0.0), cp[C_THMAX])
    s[S_D] = min(max(d_new, 0.0), cp[C_DMAX])


@njit
def receive_remote(cp: np.ndarray, s: np.ndarray, stamp: float, q0: float, q1: float,
                   qd0: float, qd1: float) -> None:
    """Take a newly arrived (already delayed) remote sample; update the acceleration estimate.

    The sample is held in the view (S_QR ..) and pushed into the reconstruction. The estimate is
    the difference of consecutive delayed velocities over their stamp interval, through a
    first-order filter of time constant ``accel_filter_tau`` (0: unfiltered); the previous
    velocity is the reconstruction's newest sample, not the view, which :func:`remote_view` may
    have moved. A difference that is not finite leaves the estimate as it was.
    """
    rs = s[S_RECON:S_RECON + R_SIZE]
    if rs[R_COUNT] > 0.0:
        dts = stamp - rs[R_S1]
        raw0 = (qd0 - rs[R_X1 + 2]) / dts if dts > 0.0 else 0.0
        raw1 = (qd1 - rs[R_X1 + 3]) / dts if dts > 0.0 else 0.0
        # A non-finite difference would stay in the filter state for ever: skip it instead.
        if dts > 0.0 and math.isfinite(raw0) and math.isfinite(raw1):
            tau_f = cp[C_ATAU]
            alpha = 1.0 if tau_f <= 0.0 else -math.expm1(-dts / tau_f)
            s[S_QDDR] += alpha * (raw0 - s[S_QDDR])
            s[S_QDDR + 1] += alpha * (raw1 - s[S_QDDR + 1])
    recon_push(rs, stamp, q0, q1, qd0, qd1)
    s[S_QR], s[S_QR + 1] = q0, q1
    s[S_QDR], s[S_QDR + 1] = qd0, qd1


@njit
def remote_view(cp: np.ndarray, s: np.ndarray, t: float, h: float) -> None:
    """Set the remote state the controller sees at ``t`` to the reconstruction (see the module).

    Run once per controller period of length ``h``, before :func:`side_control`. With ``zoh``
    the view stays the held newest sample.
    """
    if cp[C_RMODE] == ZOH:
        return
    recon_step(cp[C_RMODE:C_RTAU + 1], s[S_RECON:S_RECON + R_SIZE], t - cp[C_RDELAY], h,
               s[S_QR:S_QDR + 2])


class AdaptiveController:
    """Typed view of one side's controller state, for users and tests.

    The state lives in a flat vector shared with the compiled stepper; this class only reads and
    writes it. Use :class:`teleop_core.stepper.SideStepper` to run a side.
    """

    def __init__(self, params: ControllerParams, rbf: RbfParams, *, reconstruction: str = 'zoh',
                 reconstruction_tau: float = 0.0, remote_delay: float = 0.0):
        self.params = params
        self.rbf = rbf
        self.vector = controller_vector(params, rbf, reconstruction=reconstruction,
                                        reconstruction_tau=reconstruction_tau,
                                        remote_delay=remote_delay)
        self.centers = rbf.centers()
        self.state = np.zeros(S_SIZE)
        self.state[S_THETA] = params.theta_hat0
        self.state[S_D] = params.d_hat0
        self.out = np.zeros(O_SIZE)

    def start_remote(self, q: np.ndarray) -> None:
        """The remote history before the first sample: position ``q`` at rest (docs/paper.md)."""
        self.state[S_QR:S_QR + 2] = q
        self.state[S_QDR:S_QDR + 2] = 0.0
        recon_init(self.state[S_RECON:S_RECON + R_SIZE], float(q[0]), float(q[1]), 0.0, 0.0)

    @property
    def remote_delay(self) -> float:
        """The delay of the line the remote samples come through, s (``C_RDELAY``)."""
        return float(self.vector[C_RDELAY])

    @remote_delay.setter
    def remote_delay(self, seconds: float) -> None:
        if not (math.isfinite(seconds) and seconds >= 0.0):
            raise ValueError(f'remote delay must be finite and >= 0 s, got {seconds!r}')
        self.vector[C_RDELAY] = seconds

    @property
    def theta_hat(self) -> float:
        """Current weight-norm estimate."""
        return float(self.state[S_THETA])

    @property
    def d_hat(self) -> float:
        """Current uncertainty-bound estimate."""
        return float(self.state[S_D])

    @property
    def fault(self) -> bool:
        """The last period was not finite (its torque was replaced by zero)."""
        return bool(self.out[O_FAULT] != 0.0)

    def update(self, q: np.ndarray, qd: np.ndarray, t: float, h: float) -> np.ndarray:
        """Run one controller period for local state (q, qd); return the saturated torque.

        The remote view is reconstructed at ``t - T`` first (:func:`remote_view`). The torque is
        finite and within +-torque_limit; zero on a fault (:attr:`fault`).
        """
        self.state[S_Q:S_Q + 2] = q
        self.state[S_QD:S_QD + 2] = qd
        remote_view(self.vector, self.state, float(t), float(h))
        side_control(self.vector, self.centers, self.state, float(t), float(h), self.out)
        return self.out[O_TAU:O_TAU + 2].copy()

    def receive(self, stamp: float, q: np.ndarray, qd: np.ndarray) -> None:
        """Hold a delayed remote sample."""
        receive_remote(self.vector, self.state, float(stamp), float(q[0]), float(q[1]),
                       float(qd[0]), float(qd[1]))
