"""The paper's eqs. 15-17 on inputs whose answer is known."""

import numpy as np
import pytest

from vtcd.estimation.paper import mixture, segment_correlations, weights


def test_segment_correlation_ignores_level_and_scale():
    """Eq. 15 is a Pearson correlation: a response shifted and scaled correlates perfectly,
    which is why the method cannot see the level or the spread of the stiffness."""
    rng = np.random.default_rng(0)
    y = {"a": rng.standard_normal(400)}
    sim = {"a": np.stack([3.0 * y["a"] + 5.0, -y["a"], rng.standard_normal(400)])}
    W, edges = segment_correlations(sim, y, 4)
    assert W.shape == (3, 4) and edges[-1] == 400
    np.testing.assert_allclose(W[0], 1.0)
    np.testing.assert_allclose(W[1], -1.0)
    assert np.all(np.abs(W[2]) < 0.4)


def test_weights_follow_eq16_and_sum_to_one_per_segment():
    W = np.array([[1.0, 0.5], [0.8, 0.5]])
    g = weights(W, Q=0.1)
    np.testing.assert_allclose(g.sum(axis=0), 1.0)
    ratio = np.exp(-(0.8 - 1.0) ** 2 / 0.2) / np.exp(0.0)
    assert g[1, 0] / g[0, 0] == pytest.approx(ratio)
    np.testing.assert_allclose(g[:, 1], 0.5)


def test_mixture_is_a_normalised_density_with_the_weighted_moments():
    rng = np.random.default_rng(1)
    fields = np.stack([rng.normal(4e7, 2e6, 300), rng.normal(5e7, 2e6, 300)])
    gamma = np.array([[1.0, 0.25], [0.0, 0.75]])
    seg = [np.arange(150), np.arange(150, 300)]
    grid = np.linspace(3e7, 6e7, 3001)
    pdf, means, _, wts = mixture(fields, gamma, seg, grid)
    assert np.trapezoid(pdf, grid) == pytest.approx(1.0, abs=1e-3)
    mean = np.trapezoid(grid * pdf, grid)
    assert mean == pytest.approx(np.sum(means * wts), rel=1e-3)
    assert mean == pytest.approx(4e7 * 0.625 + 5e7 * 0.375, rel=0.01)
