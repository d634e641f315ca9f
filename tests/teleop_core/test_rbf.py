"""The Gaussian RBF feature map (subsec:rbfnn)."""

from __future__ import annotations

import numpy as np
import pytest

from teleop_core.config import RbfParams
from teleop_core.errors import SampleError
from teleop_core.rbf import RbfNetwork

PARAMS = RbfParams(nodes=50, center_min=-2.0, center_max=2.0, width=2.0)


def test_features_match_the_definition_node_by_node() -> None:
    net = RbfNetwork(PARAMS)
    x = np.random.default_rng(1).normal(size=10)
    sigma, sq = net.features(x)
    expected = [np.exp(-np.sum((x - c) ** 2) / 2.0 ** 2) for c in np.linspace(-2, 2, 50)]
    np.testing.assert_allclose(sigma, expected, rtol=1e-12)
    assert sq == pytest.approx(np.sum(np.square(expected)), rel=1e-12)


def test_batch_matches_single_and_compiled_kernel() -> None:
    net = RbfNetwork(PARAMS)
    xs = np.random.default_rng(2).normal(scale=1.5, size=(7, 10))
    sigma, sq = net.features(xs)
    assert sigma.shape == (7, 50)
    assert sq.shape == (7,)
    for i, x in enumerate(xs):
        np.testing.assert_allclose(net.features(x)[0], sigma[i], rtol=1e-12)
        assert net.sqnorm(x) == pytest.approx(sq[i], rel=1e-9, abs=1e-15)


def test_features_are_bounded_and_peak_at_a_centre() -> None:
    net = RbfNetwork(PARAMS)
    c = net.centers[10]
    sigma, _ = net.features(np.full(10, c))
    assert sigma[10] == pytest.approx(1.0)
    assert np.all((sigma > 0) & (sigma <= 1))


def test_bad_input_shapes_are_refused() -> None:
    net = RbfNetwork(PARAMS)
    with pytest.raises(SampleError, match=r'\(10,\)'):
        net.features(np.zeros(9))
    with pytest.raises(SampleError, match='finite'):
        net.features(np.full(10, np.inf))
