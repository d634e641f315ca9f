"""The controller and the adaptive laws against the paper's equations on random inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from teleop_core.config import ControllerParams, TeleopConfig
from teleop_core.controller import (
    O_E,
    O_R,
    O_SAT,
    O_SIG2,
    O_SIZE,
    O_TAU,
    O_TAU_RAW,
    S_D,
    S_QDDR,
    S_SIZE,
    S_THETA,
    AdaptiveController,
    adaptive_rates,
    control_law,
    controller_vector,
    receive_remote,
    side_control,
)
from teleop_core.rbf import RbfNetwork

RNG = np.random.default_rng(3)


def _random_state() -> np.ndarray:
    s = np.zeros(S_SIZE)
    s[0:4] = RNG.uniform(-1.5, 1.5, 4)          # q, qd
    s[S_THETA], s[S_D] = RNG.uniform(0, 20, 2)  # estimates
    s[6:12] = RNG.uniform(-1.5, 1.5, 6)         # remote q, qd, qdd
    return s


def test_control_and_adaptation_equal_the_paper(config: TeleopConfig) -> None:
    """eq:err-m, eq:slide, eq:control (+ saturation), eq:adapt-theta, eq:adapt-d."""
    c = config.controller
    cp = controller_vector(c, config.rbf)
    net = RbfNetwork(config.rbf)
    h = 2.5e-4
    for _ in range(200):
        s = _random_state()
        t = RNG.uniform(0, 3)
        q, qd, qr, qdr, qddr = s[0:2], s[2:4], s[6:8], s[8:10], s[10:12]
        theta, d = s[S_THETA], s[S_D]
        e = qr - q
        r = (qdr - qd) + c.sliding_lambda * e
        x = np.concatenate([qddr, qdr, qr, qd, q])
        sig2 = float(net.features(x)[1])
        a = c.a
        tau = (c.k * r + r / (2 * a**2) * theta * sig2
               + r / (np.linalg.norm(r) + math.exp(-a * t)) * d)
        dtheta = c.lam / (2 * a**2) * (r @ r) * sig2 - c.psi * theta
        dd = c.gamma * (r @ r) / (np.linalg.norm(r) + math.exp(-a * t)) - c.upsilon * d

        out = np.zeros(O_SIZE)
        s_after = s.copy()
        side_control(cp, net.centers, s_after, t, h, out)
        np.testing.assert_allclose(out[O_E:O_E + 2], e, rtol=1e-12)
        np.testing.assert_allclose(out[O_R:O_R + 2], r, rtol=1e-12)
        assert out[O_SIG2] == pytest.approx(sig2, rel=1e-9, abs=1e-300)
        np.testing.assert_allclose(out[O_TAU_RAW:O_TAU_RAW + 2], tau, rtol=1e-10)
        np.testing.assert_allclose(out[O_TAU:O_TAU + 2],
                                   np.clip(tau, -c.torque_limit, c.torque_limit), rtol=1e-10)
        assert out[O_SAT] == float(np.any(np.abs(tau) > c.torque_limit))
        # The reference helpers say the same.
        np.testing.assert_allclose(control_law(c, r, sig2, theta, d, t), tau, rtol=1e-12)
        assert adaptive_rates(c, r, sig2, theta, d, t) == pytest.approx((dtheta, dd))
        # One period of the laws with the inputs held equals integrating the ODE exactly.
        u_theta, u_d = dtheta + c.psi * theta, dd + c.upsilon * d
        def law(_t: float, y: np.ndarray, ut: float = u_theta, ud: float = u_d) -> list[float]:
            return [ut - c.psi * y[0], ud - c.upsilon * y[1]]
        sol = solve_ivp(law, (0, h), [theta, d], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(s_after[[S_THETA, S_D]], sol.y[:, -1], rtol=1e-9)


def test_saturation_both_sides_of_the_limit(config: TeleopConfig) -> None:
    c = config.controller
    ctrl = AdaptiveController(c, config.rbf)
    # r = Lambda e on joint 1 only, tuned to land just below and just above the limit.
    for scale, saturated in ((0.99, False), (1.01, True)):
        ctrl.state[:] = 0.0
        e1 = scale * c.torque_limit / (c.k * c.sliding_lambda)
        ctrl.state[6] = e1  # remote q1
        tau = ctrl.update(np.zeros(2), np.zeros(2), t=50.0, h=1e-4)
        assert bool(ctrl.out[O_SAT] == 1.0) is saturated
        assert abs(tau[0]) <= c.torque_limit
        assert abs(tau[0]) == pytest.approx(min(scale, 1.0) * c.torque_limit, rel=1e-6)


def test_sigma_modification_keeps_estimates_bounded(config: TeleopConfig) -> None:
    """Sigma-modification bounds the estimates (eq:adapt-theta, eq:adapt-d).

    With |r| <= R and sigma^2 <= l: theta_hat <= lam R^2 l / (2 a^2 psi) and
    d_hat <= gamma R / upsilon for all time; with r = 0 they decay at rates psi and upsilon.
    """
    c = config.controller
    ctrl = AdaptiveController(c, config.rbf)
    h, big_r = 1e-3, 2.0
    theta_max = c.lam * big_r**2 * config.rbf.nodes / (2 * c.a**2 * c.psi)
    d_max = c.gamma * big_r / c.upsilon
    for k in range(20000):
        r_dir = RNG.normal(size=2)
        ctrl.state[6:8] = r_dir / np.linalg.norm(r_dir) * big_r / c.sliding_lambda
        ctrl.update(np.zeros(2), np.zeros(2), t=k * h, h=h)
        assert 0.0 <= ctrl.theta_hat <= theta_max
        assert 0.0 <= ctrl.d_hat <= d_max
    assert ctrl.d_hat > 0.5 * d_max  # the bound is approached, not trivially met
    theta0, d0 = ctrl.theta_hat, ctrl.d_hat
    ctrl.state[6:8] = 0.0
    for k in range(1000):
        ctrl.update(np.zeros(2), np.zeros(2), t=100.0 + k * h, h=h)
    assert ctrl.theta_hat == pytest.approx(theta0 * math.exp(-c.psi * 1.0), rel=1e-6)
    assert ctrl.d_hat == pytest.approx(d0 * math.exp(-c.upsilon * 1.0), rel=1e-6)


def test_remote_acceleration_from_delayed_velocity(config: TeleopConfig) -> None:
    """A velocity ramp of slope 3 rad/s^2 sampled at 1 kHz: the filtered estimate converges to 3."""
    cp = controller_vector(config.controller, config.rbf)
    s = np.zeros(S_SIZE)
    for i in range(200):
        t = i * 1e-3
        receive_remote(cp, s, t, 0.0, 0.0, 3.0 * t, -3.0 * t)
    np.testing.assert_allclose(s[S_QDDR:S_QDDR + 2], [3.0, -3.0], rtol=1e-6)


def test_first_remote_sample_does_not_fake_an_acceleration(config: TeleopConfig) -> None:
    cp = controller_vector(config.controller, config.rbf)
    s = np.zeros(S_SIZE)
    receive_remote(cp, s, 0.5, 0.1, 0.2, 4.0, 4.0)
    np.testing.assert_allclose(s[S_QDDR:S_QDDR + 2], 0.0)


def test_zero_error_gives_zero_torque(config: TeleopConfig) -> None:
    c: ControllerParams = config.controller
    ctrl = AdaptiveController(c, config.rbf)
    ctrl.state[6:10] = [0.3, 0.2, 0.0, 0.0]
    tau = ctrl.update(np.array([0.3, 0.2]), np.zeros(2), t=1.0, h=1e-3)
    np.testing.assert_allclose(tau, 0.0)
