"""The controller and its adaptive laws: closed-form cases, bounds and the design identities."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from teleop_core.config import ControllerParams, TeleopConfig
from teleop_core.controller import (
    O_E,
    O_FAULT,
    O_R,
    O_SAT,
    O_SIG2,
    O_SIZE,
    O_TAU,
    O_TAU_RAW,
    S_D,
    S_Q,
    S_QDDR,
    S_QDR,
    S_QR,
    S_SIZE,
    S_THETA,
    AdaptiveController,
    controller_vector,
    receive_remote,
    side_control,
)
from teleop_core.rbf import RbfNetwork

RNG = np.random.default_rng(3)


@pytest.fixture(scope='module')
def unbounded(config: TeleopConfig) -> TeleopConfig:
    """The scenario with projection bounds far beyond reach: the adaptive laws as printed."""
    return config.with_overrides(**{'controller.theta_hat_max': 1e9,
                                    'controller.d_hat_max': 1e9})


def _random_state() -> np.ndarray:
    s = np.zeros(S_SIZE)
    s[0:4] = RNG.uniform(-1.5, 1.5, 4)          # q, qd
    s[S_THETA], s[S_D] = RNG.uniform(0, 20, 2)  # estimates
    s[6:12] = RNG.uniform(-1.5, 1.5, 6)         # remote q, qd, qdd
    return s


def _period(config: TeleopConfig, s: np.ndarray, t: float, h: float
            ) -> tuple[np.ndarray, np.ndarray]:
    """One controller period from side state ``s``: (outputs, state after)."""
    out = np.zeros(O_SIZE)
    after = s.copy()
    side_control(controller_vector(config.controller, config.rbf), config.rbf.centers(), after,
                 t, h, out)
    return out, after


def _with_estimates(s: np.ndarray, theta: float, d: float) -> np.ndarray:
    s = s.copy()
    s[S_THETA], s[S_D] = theta, d
    return s


def test_errors_follow_eq_err_and_eq_slide(config: TeleopConfig) -> None:
    """E = q_j(t - T) - q_i, r = e' + Lambda e, with the delayed remote sample held."""
    lam = config.controller.sliding_lambda
    for _ in range(50):
        s = _random_state()
        out, _ = _period(config, s, RNG.uniform(0, 3), 2.5e-4)
        e = s[6:8] - s[0:2]
        np.testing.assert_allclose(out[O_E:O_E + 2], e, rtol=1e-12)
        np.testing.assert_allclose(out[O_R:O_R + 2], (s[8:10] - s[2:4]) + lam * e, rtol=1e-12)


def test_without_estimates_the_torque_is_the_delayed_pd_coupling(config: TeleopConfig) -> None:
    """Theta_hat = d_hat = 0: tau = k (qd_j(t-T) - qd_i) + k Lambda (q_j(t-T) - q_i).

    The closed-form case the nominal linear loop of teleop_lmi is built on.
    """
    c = config.controller
    for _ in range(50):
        s = _with_estimates(_random_state(), 0.0, 0.0)
        out, _ = _period(config, s, RNG.uniform(0, 3), 2.5e-4)
        pd = c.k * (s[8:10] - s[2:4]) + c.k * c.sliding_lambda * (s[6:8] - s[0:2])
        np.testing.assert_allclose(out[O_TAU_RAW:O_TAU_RAW + 2], pd, rtol=1e-12)


def test_torque_acts_along_r_with_a_gain_of_at_least_k(config: TeleopConfig) -> None:
    """Every term of eq:control is a non-negative multiple of r, so r^T tau >= k |r|^2.

    The saturated torque is the raw one clipped per joint, flagged when clipped.
    """
    c = config.controller
    for _ in range(200):
        s = _random_state()
        out, _ = _period(config, s, RNG.uniform(0, 3), 2.5e-4)
        r, raw = out[O_R:O_R + 2], out[O_TAU_RAW:O_TAU_RAW + 2]
        assert raw[0] * r[1] - raw[1] * r[0] == pytest.approx(0.0, abs=1e-9 * np.abs(raw).max())
        assert raw @ r >= c.k * (r @ r) * (1 - 1e-12)
        np.testing.assert_array_equal(out[O_TAU:O_TAU + 2],
                                      np.clip(raw, -c.torque_limit, c.torque_limit))
        assert out[O_SAT] == float(np.any(np.abs(raw) > c.torque_limit))


def test_robust_term_is_a_smoothed_sign_of_r_bounded_by_d_hat(config: TeleopConfig) -> None:
    """D_hat r / (|r| + e^{-a t}): below d_hat in size, d_hat r / |r| once e^{-a t} is gone."""
    c = config.controller
    for t in (0.0, 0.2, 50.0):
        for _ in range(20):
            d = RNG.uniform(1, 20)
            out, _ = _period(config, _with_estimates(_random_state(), 0.0, d), t, 2.5e-4)
            r = out[O_R:O_R + 2]
            robust = out[O_TAU_RAW:O_TAU_RAW + 2] - c.k * r
            size = float(np.linalg.norm(robust))
            assert size <= d * (1 + 1e-12)
            if t == 50.0:
                np.testing.assert_allclose(robust, d * r / np.linalg.norm(r), rtol=1e-9)
            else:
                assert size < d * (1 - 1e-3)


def _growth(config: TeleopConfig, s: np.ndarray, t: float) -> tuple[float, float]:
    """Growth terms (d theta_hat/dt, d d_hat/dt at zero estimates), from a 1e-8 s period."""
    h = 1e-8
    _, after = _period(config, _with_estimates(s, 0.0, 0.0), t, h)
    # From zero the leak costs a relative psi h / 2 = 2.5e-9 of the rise only.
    return after[S_THETA] / h, after[S_D] / h


def test_adaptive_terms_pair_with_their_laws(config: TeleopConfig) -> None:
    """Each estimate's torque term and its law pair as the Lyapunov design needs them.

    r^T tau_theta = theta_hat (d theta_hat/dt)_growth / lambda and
    r^T tau_d = d_hat (d d_hat/dt)_growth / gamma (eq:control, eq:adapt-theta, eq:adapt-d);
    ||sigma||^2 is that of the RBF network on X = [qdd_j, qd_j, q_j](t - T), [qd_i, q_i].
    """
    c = config.controller
    net = RbfNetwork(config.rbf)
    for _ in range(100):
        s, t = _random_state(), RNG.uniform(0, 3)
        theta, d = s[S_THETA], s[S_D]
        grow_theta, grow_d = _growth(config, s, t)
        out_theta, _ = _period(config, _with_estimates(s, theta, 0.0), t, 2.5e-4)
        out_d, _ = _period(config, _with_estimates(s, 0.0, d), t, 2.5e-4)
        r = out_theta[O_R:O_R + 2]
        tau_theta = out_theta[O_TAU_RAW:O_TAU_RAW + 2] - c.k * r
        tau_d = out_d[O_TAU_RAW:O_TAU_RAW + 2] - c.k * r
        assert r @ tau_theta == pytest.approx(theta * grow_theta / c.lam, rel=1e-7, abs=1e-300)
        assert r @ tau_d == pytest.approx(d * grow_d / c.gamma, rel=1e-7)
        x = np.concatenate([s[10:12], s[8:10], s[6:8], s[2:4], s[0:2]])
        assert out_theta[O_SIG2] == pytest.approx(float(net.features(x)[1]), rel=1e-9,
                                                  abs=1e-300)


def test_estimates_settle_where_growth_meets_leakage(unbounded: TeleopConfig) -> None:
    """With r held, the estimates reach the fixed points of eq:adapt-theta and eq:adapt-d.

    Theta_hat -> lambda |r|^2 ||sigma||^2 / (2 a^2 psi), d_hat -> gamma |r| / upsilon (t large:
    e^{-a t} is gone).
    """
    c = unbounded.controller
    s = _random_state()
    for k in range(200):
        out, s = _period(unbounded, s, 50.0 + 0.5 * k, 0.5)
    r = out[O_R:O_R + 2]
    rr = float(r @ r)
    assert s[S_THETA] == pytest.approx(c.lam * rr * out[O_SIG2] / (2 * c.a**2 * c.psi), rel=1e-9)
    assert s[S_D] == pytest.approx(c.gamma * math.sqrt(rr) / c.upsilon, rel=1e-9)


def test_one_period_integrates_the_laws_exactly(unbounded: TeleopConfig) -> None:
    """With the inputs held over the period the update equals the ODE's solution (any h)."""
    c = unbounded.controller
    for _ in range(50):
        s, t = _random_state(), RNG.uniform(0, 3)
        grow_theta, grow_d = _growth(unbounded, s, t)
        for h in (2.5e-4, 0.3):
            _, after = _period(unbounded, s, t, h)

            def law(_t: float, y: np.ndarray, ut: float = grow_theta,
                    ud: float = grow_d) -> list[float]:
                return [ut - c.psi * y[0], ud - c.upsilon * y[1]]
            sol = solve_ivp(law, (0, h), [s[S_THETA], s[S_D]], rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(after[[S_THETA, S_D]], sol.y[:, -1], rtol=1e-7)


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


def test_projection_clips_at_the_bound_and_only_there(config: TeleopConfig,
                                                      unbounded: TeleopConfig) -> None:
    """Below its bound an update is the unprojected law's; above it, the bound (eq:adapt-d).

    One period from just below d_hat_max: a tiny error stays below and is untouched, a large one
    would cross and lands exactly on the bound. The same holds for theta_hat.
    """
    c = config.controller
    s = _with_estimates(np.zeros(S_SIZE), 0.999 * c.theta_hat_max, 0.999 * c.d_hat_max)
    for err, crosses in ((1e-6, False), (1.0, True)):
        s[S_QR], s[S_QR + 1] = err, err
        _, bounded = _period(config, s, 50.0, 0.01)
        _, free = _period(unbounded, s, 50.0, 0.01)
        assert bool(free[S_D] > c.d_hat_max) is crosses
        assert bounded[S_D] == pytest.approx(min(free[S_D], c.d_hat_max), rel=1e-12)
        assert bounded[S_THETA] == pytest.approx(min(free[S_THETA], c.theta_hat_max), rel=1e-12)
        assert bounded[S_THETA] <= c.theta_hat_max


def test_an_absurd_finite_sample_cannot_wind_the_estimates_up(config: TeleopConfig) -> None:
    """A remote position of 1e6 rad held for 1 s: the estimates stay within their bounds."""
    c = config.controller
    ctrl = AdaptiveController(c, config.rbf)
    ctrl.receive(0.0, np.array([1e6, -1e6]), np.array([1e3, 0.0]))
    for k in range(1000):
        tau = ctrl.update(np.zeros(2), np.zeros(2), t=k * 1e-3, h=1e-3)
        assert np.all(np.abs(tau) <= c.torque_limit)
        assert 0.0 <= ctrl.theta_hat <= c.theta_hat_max
        assert 0.0 <= ctrl.d_hat <= c.d_hat_max
    assert ctrl.d_hat == c.d_hat_max  # the bound is what held it


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize('slot', [S_Q, S_QR + 1, S_QDR, S_QDDR])
def test_a_non_finite_input_gives_zero_torque_and_a_fault(config: TeleopConfig, bad: float,
                                                          slot: int) -> None:
    """NaN or inf anywhere in the inputs: zero torque, the fault flag, estimates unchanged."""
    s = _with_estimates(_random_state(), 1.0, 2.0)
    s[slot] = bad
    out, after = _period(config, s, 1.0, 2.5e-4)
    assert out[O_FAULT] == 1.0
    np.testing.assert_array_equal(out[O_TAU:O_TAU + 2], 0.0)
    assert np.all(np.isfinite(out))
    assert (after[S_THETA], after[S_D]) == (1.0, 2.0)


def test_a_finite_period_has_no_fault_and_clears_the_flag(config: TeleopConfig) -> None:
    ctrl = AdaptiveController(config.controller, config.rbf)
    ctrl.receive(0.0, np.array([math.nan, 0.0]), np.zeros(2))
    ctrl.update(np.zeros(2), np.zeros(2), t=0.0, h=1e-3)
    assert ctrl.fault
    ctrl.receive(1e-3, np.array([0.1, 0.0]), np.zeros(2))
    ctrl.update(np.zeros(2), np.zeros(2), t=1e-3, h=1e-3)
    assert not ctrl.fault
    assert ctrl.out[O_TAU] > 0.0


def test_a_non_finite_velocity_does_not_poison_the_acceleration_estimate(
        config: TeleopConfig) -> None:
    """One NaN velocity sample: the filtered acceleration stays finite and tracks again."""
    cp = controller_vector(config.controller, config.rbf)
    s = np.zeros(S_SIZE)
    for i in range(200):
        t = i * 1e-3
        qd = math.nan if i == 100 else 3.0 * t
        receive_remote(cp, s, t, 0.0, 0.0, qd, -3.0 * t)
        assert np.all(np.isfinite(s[S_QDDR:S_QDDR + 2]))
    np.testing.assert_allclose(s[S_QDDR:S_QDDR + 2], [3.0, -3.0], rtol=1e-3)


def test_random_samples_give_finite_bounded_torque_and_estimates(config: TeleopConfig) -> None:
    """Seeded random local and remote samples, finite (up to 1e300) and not: always safe."""
    c = config.controller
    rng = np.random.default_rng(20240611)
    ctrl = AdaptiveController(c, config.rbf)
    specials = np.array([math.nan, math.inf, -math.inf, 1e300, -1e300, 1e6, 0.0])
    for k in range(5000):
        vals = rng.normal(0.0, 10.0 ** rng.integers(-2, 7), 8)
        mask = rng.random(8) < 0.05
        vals[mask] = rng.choice(specials, int(mask.sum()))
        ctrl.receive(k * 1e-3, vals[0:2], vals[2:4])
        tau = ctrl.update(vals[4:6], vals[6:8], t=k * 1e-3, h=1e-3)
        assert np.all(np.isfinite(tau))
        assert np.all(np.abs(tau) <= c.torque_limit)
        assert 0.0 <= ctrl.theta_hat <= c.theta_hat_max
        assert 0.0 <= ctrl.d_hat <= c.d_hat_max
        assert np.all(np.isfinite(ctrl.out))
