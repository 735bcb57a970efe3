"""Theta from a noisy map: a linear-Gaussian toy whose posterior is known in closed form."""

import numpy as np
import pytest
from scipy import integrate, stats

from vtcd.estimation.hierarchical import _lc_cells, estimate_theta, triangular
from vtcd.fields import RandomField, make_marginal


def test_grid_likelihood_is_the_exact_marginal_of_the_gaussian_model():
    """ln p(m | sigma) with mu integrated out equals the brute-force integral of the
    multivariate normal density over mu (up to one constant for all sigma)."""
    rng = np.random.default_rng(3)
    n = 12
    x = np.arange(n) * 0.65
    R = triangular(x, 2.0)
    A = rng.standard_normal((n, n)) * 0.02
    C = A @ A.T + 0.01 * np.eye(n)           # a full (non-diagonal) noise covariance
    m = 1.0 + rng.multivariate_normal(np.zeros(n), 0.1**2 * R + C)
    sigmas = np.array([0.05, 0.1, 0.2])
    logp, mu, _ = _lc_cells(m, C, R, sigmas)
    brute = []
    for s in sigmas:
        S = s**2 * R + C
        dist = stats.multivariate_normal(np.zeros(n), S)
        brute.append(np.log(integrate.quad(lambda u, d=dist: d.pdf(m - u), -2, 4, points=[1.0],
                                           limit=200)[0]))
        Si = np.linalg.inv(S)
        assert mu[list(sigmas).index(s)] == pytest.approx(np.sum(Si @ m) / np.sum(Si), rel=1e-10)
    d = np.asarray(brute) - logp
    np.testing.assert_allclose(d - d[0], 0.0, atol=1e-8)


def _case(rng, n, cv, noise, family="normal", lc=0.0):
    field = RandomField(make_marginal(family, 4e7, cv), correlation_length=lc, spacing=0.65)
    k = field.sample(n, rng=rng)[0]
    m = np.exp(np.log(k) + noise * rng.standard_normal(n))
    return k, m, np.eye(n) * noise**2, np.arange(n) * 0.65


def test_noise_is_deconvolved_from_the_spread():
    rng = np.random.default_rng(7)
    k, m, C, x = _case(rng, 400, 0.06, 0.06)
    th = estimate_theta(m, C, x, 0.65, families=("normal",))
    naive = m.std() / m.mean()
    assert naive > 1.2 * 0.06                 # sqrt(0.06^2 + 0.06^2) = 0.085: biased high
    # against this field's own spread: the sd of the estimate is then about 7 % (a 400-pad
    # sample variance with the noise variance equal to the field's); 20 % is a 3-sd band
    own = k.std() / k.mean()
    assert th.cv == pytest.approx(own, rel=0.2)
    assert abs(th.cv - own) < abs(naive - own) / 3


def test_family_and_correlation_length_are_identified_when_the_noise_is_small():
    rng = np.random.default_rng(11)
    _, m, C, x = _case(rng, 400, 0.2, 0.01, family="lognormal", lc=3.0)
    th = estimate_theta(m, C, x, 0.65)
    assert th.family == "lognormal" and th.family_probabilities["lognormal"] > 0.6
    assert th.correlation_length_interval_90[0] <= 3.0 <= th.correlation_length_interval_90[1]
    true = make_marginal("lognormal", 4e7, 0.2)
    assert th.mean == pytest.approx(true.mean(), rel=0.03)   # the eq.-18 log-normal's own mean
    assert th.cv == pytest.approx(true.std() / true.mean(), rel=0.1)


@pytest.mark.parametrize("n_cases", [20, pytest.param(200, marks=pytest.mark.slow)])
def test_90_percent_intervals_cover_within_sampling_error(n_cases):
    """Over repeated synthetic cases the 90 % intervals of the mean and the CV contain the
    generator's values in 90 % of cases, within a binomial 3-sigma band (+-0.20 for 20 cases,
    +-0.064 for 200)."""
    rng = np.random.default_rng(2024)
    hits = np.zeros(2)
    for _ in range(n_cases):
        _, m, C, x = _case(rng, 120, 0.12, 0.05)
        th = estimate_theta(m, C, x, 0.65, rng=rng, n_draws=2000, families=("normal",))
        hits += [th.mean_interval_90[0] < 4e7 < th.mean_interval_90[1],
                 th.cv_interval_90[0] < 0.12 < th.cv_interval_90[1]]
    cover = hits / n_cases
    band = 3 * np.sqrt(0.09 / n_cases)
    assert np.all(np.abs(cover - 0.9) < band), cover
