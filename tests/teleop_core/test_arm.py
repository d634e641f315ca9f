"""Properties of the 2R arm model, bare and folded (docs/paper.md, arm model)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from teleop_core.arm import FoldedArm, TwoLinkArm
from teleop_core.config import TeleopConfig
from teleop_core.errors import SampleError

RNG = np.random.default_rng(7)
GRID = [np.array([a, b]) for a in np.linspace(-np.pi, np.pi, 13)
        for b in np.linspace(-np.pi, np.pi, 13)]


def _paper_arm() -> TwoLinkArm:
    return TwoLinkArm(m1=1.5, m2=1.0, l1=0.6, l2=0.4)


def _rate(f: Callable[[np.ndarray], np.ndarray], q: np.ndarray, qd: np.ndarray,
          eps: float = 1e-6) -> np.ndarray:
    """Time derivative of f(q) along the velocity qd, by central differences."""
    return (f(q + eps * qd) - f(q - eps * qd)) / (2 * eps)


def _frictionless(config: TeleopConfig, damping: float = 0.0) -> FoldedArm:
    cfg = config.with_overrides(**{
        'master.friction.viscous': [0.0, 0.0], 'master.friction.coulomb': [0.0, 0.0],
        'master.disturbance.gain': 0.0, 'master.impedance.damping': damping})
    return FoldedArm(cfg.master)


def test_mass_matrix_symmetric_positive_definite_over_workspace(config: TeleopConfig) -> None:
    """Property 1: M_q and the folded M_i are SPD on a grid covering every configuration."""
    bare, folded = _paper_arm(), FoldedArm(config.master)
    for q in GRID:
        for m in (bare.mass_matrix(q), folded.folded_mass_matrix(q)):
            np.testing.assert_allclose(m, m.T, atol=0)
            assert np.linalg.eigvalsh(m).min() > 0.0


def test_folded_mass_is_the_kinetic_energy_of_masses_and_impedance(config: TeleopConfig) -> None:
    """1/2 qd^T M_i qd = 1/2 m1 |p1'|^2 + 1/2 m2 |H'|^2 + 1/2 M_k |H'|^2.

    The point masses sit at the link ends p1 = l1 [c1, s1] and H(q); the impedance mass moves
    with the end effector (eq:finaldyn). Velocities come from differentiated positions.
    """
    arm = FoldedArm(config.master)
    a, mk = config.master.arm, config.master.impedance.mass

    def elbow(q: np.ndarray) -> np.ndarray:
        return a.l1 * np.array([np.cos(q[0]), np.sin(q[0])])

    for _ in range(20):
        q, qd = RNG.uniform(-np.pi, np.pi, 2), RNG.uniform(-3, 3, 2)
        v1, v2 = _rate(elbow, q, qd), _rate(arm.forward_kinematics, q, qd)
        bare = 0.5 * a.m1 * v1 @ v1 + 0.5 * a.m2 * v2 @ v2
        assert 0.5 * qd @ arm.mass_matrix(q) @ qd == pytest.approx(bare, rel=1e-8)
        assert 0.5 * qd @ arm.folded_mass_matrix(q) @ qd == pytest.approx(
            bare + 0.5 * mk * v2 @ v2, rel=1e-8)


def test_bare_mdot_minus_2c_is_skew_symmetric() -> None:
    """Property 2 for the bare arm: Mdot - 2 C is skew-symmetric."""
    arm = _paper_arm()
    for _ in range(50):
        q, qd = RNG.uniform(-np.pi, np.pi, 2), RNG.uniform(-5, 5, 2)
        n = _rate(arm.mass_matrix, q, qd) - 2 * arm.coriolis_matrix(q, qd)
        np.testing.assert_allclose(n + n.T, 0.0, atol=1e-7)


def test_folded_skew_property_with_impedance_damping(config: TeleopConfig) -> None:
    """Property 2 with the impedance folded in: xi^T (Mdot_i - 2 C_i) xi = -2 xi^T J^T B_k J xi.

    The paper writes -2 xi^T B_i xi; in joint space the damping is J^T B_k J.
    """
    arm = FoldedArm(config.master)
    b = config.master.impedance.damping
    for _ in range(50):
        q, qd, xi = RNG.uniform(-np.pi, np.pi, 2), RNG.uniform(-5, 5, 2), RNG.normal(size=2)
        n = _rate(arm.folded_mass_matrix, q, qd) - 2 * arm.folded_coriolis_matrix(q, qd)
        j = arm.jacobian(q)
        skew = n + 2 * b * j.T @ j
        np.testing.assert_allclose(skew + skew.T, 0.0, atol=1e-6)
        assert xi @ n @ xi == pytest.approx(-2 * b * xi @ j.T @ j @ xi, abs=1e-6)


def test_gravity_is_gradient_of_potential() -> None:
    arm = _paper_arm()
    for q in GRID[::7]:
        eps = 1e-6
        grad = [(arm.potential_energy(q + eps * e) - arm.potential_energy(q - eps * e)) / (2 * eps)
                for e in np.eye(2)]
        np.testing.assert_allclose(arm.gravity(q), grad, atol=1e-6)


def test_jacobian_and_its_derivative_match_finite_differences() -> None:
    arm = _paper_arm()
    eps = 1e-6
    for _ in range(20):
        q, qd = RNG.uniform(-np.pi, np.pi, 2), RNG.uniform(-3, 3, 2)
        jac = np.column_stack([(arm.forward_kinematics(q + eps * e)
                                - arm.forward_kinematics(q - eps * e)) / (2 * eps)
                               for e in np.eye(2)])
        np.testing.assert_allclose(arm.jacobian(q), jac, atol=1e-8)
        jd = (arm.jacobian(q + eps * qd) - arm.jacobian(q - eps * qd)) / (2 * eps)
        np.testing.assert_allclose(arm.jacobian_dot(q, qd), jd, atol=1e-7)


def test_folded_gravity_is_the_gradient_of_gravity_and_spring_potentials(
        config: TeleopConfig) -> None:
    """G_i = dU/dq with U = gravity potential + K_k |H(q) - x_anchor|^2 / 2 (eq:finaldyn)."""
    arm = FoldedArm(config.master)
    stiffness, anchor = config.master.impedance.stiffness, np.asarray(config.master.anchor)
    assert stiffness > 0  # the spring really contributes

    def u(qq: np.ndarray) -> float:
        dx = arm.forward_kinematics(qq) - anchor
        return arm.potential_energy(qq) + 0.5 * stiffness * float(dx @ dx)

    eps = 1e-6
    for q in GRID[::7]:
        grad = [(u(q + eps * e) - u(q - eps * e)) / (2 * eps) for e in np.eye(2)]
        np.testing.assert_allclose(arm.folded_gravity(q), grad, atol=1e-5)
        assert not np.allclose(arm.folded_gravity(q), arm.gravity(q), atol=1e-3)


def test_acceleration_solves_eq_finaldyn_f(config: TeleopConfig) -> None:
    """M_i qdd + C_i qd + G_i + f + f_c = tau + J^T f_ext, composed from the public matrices."""
    arm = FoldedArm(config.master, operator_times=[1.0], operator_forces=[0.0, 5.0])
    sc = config.master
    for t in (0.5, 2.0):
        q, qd, tau = RNG.uniform(-2, 2, 2), RNG.uniform(-3, 3, 2), RNG.uniform(-50, 50, 2)
        qdd = arm.acceleration(q, qd, tau, t)
        fh = 5.0 if t >= 1.0 else 0.0
        lhs = (arm.folded_mass_matrix(q) @ qdd + arm.folded_coriolis_matrix(q, qd) @ qd
               + arm.folded_gravity(q)
               + sc.disturbance_gain * q * qd * np.sin(t)
               + np.asarray(sc.viscous) * qd + np.asarray(sc.coulomb) * np.sin(q))
        rhs = tau + arm.jacobian(q).T @ np.array([fh, 0.0])
        np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-9)


def _energy(arm: FoldedArm, x: np.ndarray) -> float:
    q, qd = x[:2], x[2:]
    return float(0.5 * qd @ arm.folded_mass_matrix(q) @ qd + arm.potential_energy(q)
                 + arm.spring_energy(q))


def test_free_arm_conserves_energy_under_rk4(config: TeleopConfig) -> None:
    """No friction, no damping, zero torque: RK4 drift of the total energy stays tiny."""
    arm = _frictionless(config)
    x = np.array([1.0, 0.4, 0.0, 0.0])
    e0 = _energy(arm, x)
    h, worst = 2.5e-4, 0.0
    for k in range(8000):
        arm.step(x, [0.0, 0.0], k * h, h)
        worst = max(worst, abs(_energy(arm, x) - e0))
    assert worst < 1e-6 * max(1.0, abs(e0))
    assert np.abs(x[2:]).max() > 0.1  # it really moved


def test_damped_energy_balance(config: TeleopConfig) -> None:
    """With impedance damping: E(T) - E(0) = -int qd^T J^T B J qd dt."""
    b = 10.0
    arm = _frictionless(config, damping=b)
    x = np.array([1.0, 0.4, 0.0, 0.0])
    e0 = _energy(arm, x)
    h, lost = 1e-4, 0.0

    def power(xx: np.ndarray) -> float:
        v = arm.jacobian(xx[:2]) @ xx[2:]
        return float(b * v @ v)
    p_prev = power(x)
    for k in range(10000):
        arm.step(x, [0.0, 0.0], k * h, h)
        p = power(x)
        lost += 0.5 * h * (p_prev + p)
        p_prev = p
    assert lost > 1.0
    assert _energy(arm, x) - e0 == pytest.approx(-lost, rel=1e-4)


def test_rk4_converges_at_fourth_order(config: TeleopConfig) -> None:
    """Smooth case (folded model, constant torque, no force steps): error ratio ~16 per halving."""
    arm = FoldedArm(config.slave)

    def run(h: float, horizon: float = 0.4) -> np.ndarray:
        x = np.array([0.9, 0.5, 0.3, -0.2])
        n = round(horizon / h)
        for k in range(n):
            arm.step(x, [1.0, -0.5], k * h, h)
        return x
    ref = run(0.4 / 6400)
    errs = [np.abs(run(h) - ref).max() for h in (0.4 / 100, 0.4 / 200, 0.4 / 400)]
    orders = [np.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(3.7 < p < 4.3 for p in orders), orders


def test_bad_inputs_are_refused() -> None:
    arm = _paper_arm()
    with pytest.raises(SampleError, match='shape'):
        arm.mass_matrix([1.0, 2.0, 3.0])
    with pytest.raises(SampleError, match='finite'):
        arm.gravity([np.nan, 0.0])
    with pytest.raises(ValueError, match='m1'):
        TwoLinkArm(m1=-1.0, m2=1.0, l1=0.6, l2=0.4)


def test_advance_equals_repeated_steps(config: TeleopConfig) -> None:
    """The compiled multi-step advance is exactly the single steps in sequence."""
    arm = FoldedArm(config.master)
    h = 2.5e-4
    a = np.array([0.9, 0.5, 0.3, -0.2])
    b = a.copy()
    arm.advance(a, [3.0, -1.0], 17, 40, h)
    for k in range(17, 57):
        arm.step(b, [3.0, -1.0], k * h, h)
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match='n must be'):
        arm.advance(a, [0.0, 0.0], 0, -1, h)
