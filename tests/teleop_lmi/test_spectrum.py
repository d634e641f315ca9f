"""The exact spectrum: scalar delay equations with known roots, and the loop-gain sweep."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.special import lambertw

from teleop_core.config import TeleopConfig
from teleop_lmi.errors import LmiInputError
from teleop_lmi.linear_loop import linear_loop
from teleop_lmi.spectrum import chebyshev, loop_gain, newton_root, rightmost_roots


def _scalar(a: float, t: float) -> float:
    """Spectral abscissa of x' = -a x(t - T)."""
    return rightmost_roots(np.zeros((1, 1)), [(np.array([[-a]]), t)]).abscissa


@pytest.mark.parametrize('a', [0.5, 2.0, 10.0])
def test_scalar_crossing_at_pi_over_2a(a: float) -> None:
    """X' = -a x(t - T) is stable below T = pi / (2a) and unstable above it."""
    t_c = math.pi / (2 * a)
    assert _scalar(a, 0.98 * t_c) < 0.0
    assert _scalar(a, 1.02 * t_c) > 0.0
    spec = rightmost_roots(np.zeros((1, 1)), [(np.array([[-a]]), t_c)])
    assert abs(spec.roots[0] - 1j * a) < 1e-8 * a


@pytest.mark.parametrize(('a', 't'), [(1.0, 0.2), (1.0, 1.0), (3.0, 0.9)])
def test_scalar_rightmost_root_is_lambert_w0(a: float, t: float) -> None:
    """The rightmost root of x' = -a x(t - T) is W_0(-a T) / T (principal Lambert branch)."""
    expected = complex(lambertw(-a * t, 0)) / t
    root = rightmost_roots(np.zeros((1, 1)), [(np.array([[-a]]), t)]).roots[0]
    assert abs(root - complex(expected.real, abs(expected.imag))) < 1e-9 * max(1.0, abs(expected))


def test_delay_free_case_is_eig() -> None:
    """With all delays zero the roots are the eigenvalues of A0 + sum A_k."""
    a0 = np.array([[0.0, 1.0], [-4.0, -1.0]])
    a1 = np.array([[0.0, 0.0], [1.0, 0.0]])
    spec = rightmost_roots(a0, [(a1, 0.0)])
    ev = np.linalg.eigvals(a0 + a1)
    assert abs(spec.abscissa - ev.real.max()) < 1e-12


def test_newton_polishes_to_a_root() -> None:
    """Newton on det(Delta) lands on s with |s + a e^{-sT}| ~ 0 from a rough guess."""
    a, t = 1.0, 1.0
    s, ok = newton_root(np.zeros((1, 1)), [(np.array([[-a]]), t)], -0.3 + 1.3j)
    assert ok
    assert abs(s + a * np.exp(-s * t)) < 1e-12


def test_chebyshev_differentiates_polynomials() -> None:
    """The collocation differentiation matrix is exact on polynomials of degree <= M."""
    x, d = chebyshev(12)
    np.testing.assert_allclose(d @ x**5, 5 * x**4, atol=1e-11)


def test_bad_input_is_refused() -> None:
    """Negative delays and mismatched shapes raise LmiInputError (a ConfigError)."""
    with pytest.raises(LmiInputError, match='delays must be finite'):
        rightmost_roots(np.zeros((1, 1)), [(np.ones((1, 1)), -0.1)])
    with pytest.raises(LmiInputError, match='shape'):
        rightmost_roots(np.zeros((2, 2)), [(np.ones((1, 1)), 0.1)])


def test_presets_are_delay_independent(preset_config: TeleopConfig) -> None:
    """Local loops Hurwitz and round-trip loop gain below 1 at every frequency (stability.md)."""
    loop = linear_loop(preset_config)
    lg = loop_gain(loop.side_blocks('master'), loop.side_blocks('slave'))
    assert lg.delay_independent
    assert 0.5 < lg.peak < 1.0


def test_decay_rate_falls_with_the_delay(baseline: TeleopConfig) -> None:
    """On a grid of delays the exact decay rate is positive and decreasing (max-delay premise)."""
    loop = linear_loop(baseline)
    rates = [rightmost_roots(loop.a0, [(loop.a1, t), (loop.a2, t)]).decay_rate
             for t in (0.0, 0.02, 0.05, 0.1, 0.2, 0.4)]
    assert all(r > 0 for r in rates)
    assert all(b < a for a, b in itertools.pairwise(rates))
