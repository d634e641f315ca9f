"""The sound decay-rate LMI: Legendre algebra, soundness against the exact rate, verification."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import legendre

from teleop_core.config import TeleopConfig
from teleop_lmi.certificate import exact_decay_rate, lmi_decay_rate
from teleop_lmi.decay_lmi import DecayLmi, lmi_blocks, realize
from teleop_lmi.errors import LmiInputError
from teleop_lmi.legendre import gamma_rows
from teleop_lmi.linear_loop import linear_loop
from teleop_lmi.spectrum import rightmost_roots


def _ell(k: int, theta: np.ndarray, h: float) -> np.ndarray:
    """Legendre polynomial l_k shifted to [-h, 0]: l_k(0) = 1, l_k(-h) = (-1)^k."""
    return legendre.legval(2.0 * theta / h + 1.0, np.eye(k + 1)[k])


@pytest.mark.parametrize('order', [1, 2, 3])
def test_gamma_rows_reproduce_the_legendre_moments(order: int) -> None:
    """Y_k = int l_k(theta) y'(t + theta) dtheta equals Gamma_k [y(t), y(t-h), Omega_j]."""
    h = 0.7
    theta = np.linspace(-h, 0.0, 20001)
    y = np.sin(3 * theta) + theta**4
    dy = 3 * np.cos(3 * theta) + 4 * theta**3
    omega = [np.trapezoid(_ell(j, theta, h) * y, theta) / h for j in range(order)]
    xi = np.array([y[-1], y[0], *omega])
    for k, g in enumerate(gamma_rows(order)):
        lhs = np.trapezoid(_ell(k, theta, h) * dy, theta)
        assert g[:2 + order] @ xi == pytest.approx(lhs, abs=1e-7)


def test_scalar_system_rate_below_exact() -> None:
    """X' = -x + 0.5 x(t - 1): the LMI proves a rate, and none above the exact one."""
    a, b = np.array([[-1.0]]), np.array([[0.5]])
    exact = rightmost_roots(a, [(b, 1.0)]).decay_rate
    lmi = DecayLmi()
    assert lmi.solve(a, b, 1.0, 0.8 * exact).feasible
    assert not lmi.solve(a, b, 1.0, 1.01 * exact).feasible


@pytest.mark.parametrize('delay', [0.02, 0.1, 0.2])
def test_lmi_alpha_never_exceeds_exact(preset_config: TeleopConfig, delay: float) -> None:
    """For every preset and delay, the proved rate is at most the exact one (soundness)."""
    loop = linear_loop(preset_config)
    exact, _ = exact_decay_rate(loop, delay, delay)
    _, best = lmi_decay_rate(loop, 2 * delay, alpha_min=preset_config.min_decay_rate,
                             alpha_exact=exact)
    if delay <= 0.02:
        assert best is not None  # short delays: a rate is always proved
    if best is not None:
        assert 0.0 <= best.alpha <= exact
    a, b = loop.round_trip()
    assert not DecayLmi().solve(a, b, 2 * delay, 1.02 * exact).feasible


def test_certificate_reverified_in_numpy(baseline: TeleopConfig) -> None:
    """A feasible result's matrices, rebuilt in numpy, are definite; a tampered P is refused."""
    loop = linear_loop(baseline)
    a, b = loop.round_trip()
    lmi = DecayLmi()
    res = lmi.solve(a, b, 0.2, 0.1)
    assert res.feasible
    assert res.status == 'optimal'
    assert res.verified_max_eig is not None
    assert res.verified_max_eig < 0.0
    from teleop_lmi.decay_lmi import _delay_problem

    real = realize(0.2 * a, 0.2 * b)
    _, _, var = _delay_problem(8, real.c.shape[0], lmi.order)
    p, s, r = (np.asarray(var[k].value) for k in ('p', 's', 'r'))
    big, pos = lmi_blocks(real.a, real.e, real.c, 1.0, 0.2 * 0.1, order=lmi.order, p=p, s=s,
                          r_mat=r)
    assert np.linalg.eigvalsh(big)[-1] < 0.0
    assert np.linalg.eigvalsh(pos)[0] > 0.0
    big_bad, _ = lmi_blocks(real.a, real.e, real.c, 1.0, 0.02, order=lmi.order,
                            p=np.zeros_like(p), s=s, r_mat=r)
    assert np.linalg.eigvalsh(big_bad)[-1] > 0.0


def test_realization_is_a_similarity(baseline: TeleopConfig) -> None:
    """The balanced, rotated (A, E [I 0]) has the spectrum of (A, B) at any delay."""
    loop = linear_loop(baseline)
    a, b = loop.round_trip()
    real = realize(a, b)
    ref = rightmost_roots(a, [(b, 0.2)]).roots[:3]
    got = rightmost_roots(real.a, [(real.e @ real.c, 0.2)]).roots[:3]
    np.testing.assert_allclose(got, ref, rtol=1e-8)


def test_bad_arguments_are_refused() -> None:
    """Negative delay or rate, or mismatched shapes, raise LmiInputError."""
    lmi = DecayLmi()
    eye = np.eye(2)
    with pytest.raises(LmiInputError, match='delay'):
        lmi.solve(-eye, eye, -1.0, 0.1)
    with pytest.raises(LmiInputError, match='decay rate'):
        lmi.solve(-eye, eye, 0.1, -0.1)
    with pytest.raises(LmiInputError, match='square'):
        lmi.solve(-eye, np.eye(3), 0.1, 0.1)


@pytest.mark.parametrize(('order', 'published'), [(0, 4.472), (1, 6.059), (2, 6.165)])
def test_textbook_example_reaches_the_published_bounds(order: int, published: float) -> None:
    """A = [-2 0; 0 -0.9], A_d = [-1 0; -1 -1]: Jensen 4.472, Wirtinger 6.059, N = 2 6.165.

    Published by Seuret and Gouaisbaut (Automatica 2013; Syst. Control Lett. 2015) for these
    functionals; the analytic limit is 6.1725. The LMI holds just below and fails above.
    """
    a = np.array([[-2.0, 0.0], [0.0, -0.9]])
    ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    lmi = DecayLmi(order)
    assert lmi.solve(a, ad, published - 0.02, 0.0).feasible
    assert not lmi.solve(a, ad, published + 0.02, 0.0).feasible
    assert not lmi.solve(a, ad, 6.18, 0.0).feasible
