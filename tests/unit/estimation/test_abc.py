"""ABC with regression adjustment against the exact posterior of a linear-Gaussian model."""

import numpy as np
import pytest

from vtcd.errors import VtcdError
from vtcd.estimation.abc import (choose_summaries, from_unbounded, outside_bank, pilot_nearest,
                                 rejection_regression, to_unbounded, weighted_quantiles)

M0 = np.array([1.0, -0.5])
S0 = np.array([[1.0, 0.3], [0.3, 0.5]])
A = np.array([[1.0, 0.0], [0.5, 1.0], [0.0, 2.0], [1.0, -1.0], [0.3, 0.3], [2.0, 0.1]])
R = np.diag([0.5, 0.8, 1.0, 0.6, 0.4, 1.5])


def exact_posterior(x):
    """theta | x for theta ~ N(M0, S0), x = A theta + e, e ~ N(0, R) (conjugate update)."""
    P = np.linalg.inv(np.linalg.inv(S0) + A.T @ np.linalg.inv(R) @ A)
    m = P @ (np.linalg.inv(S0) @ M0 + A.T @ np.linalg.inv(R) @ x)
    return m, P


def simulate(theta, rng):
    return theta @ A.T + rng.multivariate_normal(np.zeros(6), R, size=theta.shape[0])


@pytest.fixture(scope="module")
def bank():
    rng = np.random.default_rng(1)
    theta = rng.multivariate_normal(M0, S0, size=20000)
    x = simulate(theta, rng)
    smap, kept, r2 = choose_summaries(x, theta)
    return theta, x, smap, smap(x)


def _posterior(bank, x_obs, n_accept=3000):
    theta, _, smap, s_bank = bank
    post = rejection_regression(theta, s_bank, smap(x_obs[None])[0], n_accept)
    return post.draws, post.weights


def test_adjusted_draws_match_the_exact_posterior(bank):
    rng = np.random.default_rng(7)
    x_obs = simulate(np.array([[1.6, 0.2]]), rng)[0]
    m, P = exact_posterior(x_obs)
    d, w = _posterior(bank, x_obs)
    mean = w @ d
    cov = ((d - mean).T * w) @ (d - mean)
    sd = np.sqrt(np.diag(P))
    assert np.all(np.abs(mean - m) < 0.1 * sd)
    assert np.sqrt(np.diag(cov)) == pytest.approx(sd, rel=0.1)
    assert cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1]) == pytest.approx(
        P[0, 1] / np.sqrt(P[0, 0] * P[1, 1]), abs=0.1)


def test_without_adjustment_the_rejection_sample_is_wider(bank):
    """The plain rejection sample keeps the spread of its kernel window; the adjustment removes
    it (the reason for the regression step)."""
    theta, _, smap, s_bank = bank
    x_obs = simulate(np.array([[0.4, -1.0]]), np.random.default_rng(3))[0]
    _, P = exact_posterior(x_obs)
    plain = rejection_regression(theta, s_bank, smap(x_obs[None])[0], 3000, adjust=False)
    sd_plain = np.sqrt(plain.weights @ (plain.draws - plain.weights @ plain.draws) ** 2)
    assert np.all(sd_plain > 1.15 * np.sqrt(np.diag(P)))


def test_90_percent_intervals_cover_over_repeated_cases(bank):
    """Truths from the prior, one shared bank: each 90 % interval must contain its truth in
    90 % of 300 cases, within three binomial standard errors (0.052)."""
    rng = np.random.default_rng(11)
    truths = rng.multivariate_normal(M0, S0, size=300)
    xs = simulate(truths, rng)
    hits = np.zeros(2)
    for t, x in zip(truths, xs):
        d, w = _posterior(bank, x, n_accept=2000)
        for j in range(2):
            lo, hi = weighted_quantiles(d[:, j], w, (0.05, 0.95))
            hits[j] += lo <= t[j] <= hi
    cover = hits / truths.shape[0]
    assert np.all(np.abs(cover - 0.9) < 3 * np.sqrt(0.09 / truths.shape[0])), cover


def test_summary_choice_drops_a_parameter_the_data_do_not_inform():
    rng = np.random.default_rng(2)
    theta = rng.standard_normal((2000, 2))
    x = np.column_stack([theta[:, 0] + 0.1 * rng.standard_normal(2000),
                         rng.standard_normal(2000)])
    _, kept, r2 = choose_summaries(x, theta)
    assert kept.tolist() == [0]
    assert r2[0] > 0.95 and r2[1] < 0.05


def test_logit_and_log_scales_round_trip_and_stay_inside():
    bounds = ("log", (0.0, 5.0), None)
    v = np.array([[3e7, 0.0, -2.0], [4e7, 4.999, 3.0]])
    u = to_unbounded(v, bounds)
    back = from_unbounded(u, bounds)
    assert back[:, 0] == pytest.approx(v[:, 0])
    assert back[1, 1] == pytest.approx(4.999)
    assert np.all((from_unbounded(u + 50.0, bounds)[:, 1] <= 5.0))


def test_bad_accept_count_is_one_line():
    with pytest.raises(VtcdError, match="n_accept"):
        rejection_regression(np.zeros((5, 1)), np.zeros((5, 1)), np.zeros(1), 9)


def test_weighted_quantiles_of_equal_weights_are_the_sample_quantiles():
    v = np.random.default_rng(0).standard_normal(20001)
    q = weighted_quantiles(v, np.ones_like(v), (0.05, 0.5, 0.95))
    assert q == pytest.approx(np.quantile(v, (0.05, 0.5, 0.95)), abs=2e-3)


def test_an_observation_beyond_the_bank_is_flagged(bank):
    """Features inside the bank's cloud pass; a feature beyond every member's is named (there
    the summaries extrapolate)."""
    _, x, _, _ = bank
    names = [f"x{j}" for j in range(x.shape[1])]
    inside = simulate(np.array([[1.0, -0.5]]), np.random.default_rng(9))[0]
    assert outside_bank(x, inside, names) == []
    beyond = inside.copy()
    beyond[2] = x[:, 2].min() - 0.1
    assert outside_bank(x, beyond, names) == ["x2"]


# A model whose response bends sharply at one end of the prior: theta ~ U(0, 1), features
# 1 / (theta + 0.05) and sin(3 theta), each with Gaussian noise; the exact posterior on a grid.
BEND_SD = np.array([0.3, 0.3])


def _bend(t):
    return np.column_stack([1.0 / (t + 0.05), np.sin(3.0 * t)])


def _bend_exact(x_obs):
    grid = np.linspace(0.0, 1.0, 20001)
    ll = -0.5 * np.sum(((_bend(grid) - x_obs) / BEND_SD) ** 2, axis=1)
    c = np.cumsum(np.exp(ll - ll.max()))
    return [float(np.interp(q, c / c[-1], grid)) for q in (0.05, 0.5, 0.95)]


@pytest.fixture(scope="module")
def bend_bank():
    rng = np.random.default_rng(5)
    theta = rng.uniform(0.0, 1.0, 2000)
    return theta, _bend(theta) + BEND_SD * rng.standard_normal((theta.size, 2))


def _bend_posterior(bank, x_obs, pilot):
    theta, x = bank
    sel = np.sort(pilot_nearest(x, x_obs, 500)) if pilot else np.arange(theta.size)
    smap, _, _ = choose_summaries(x[sel], theta[sel, None])
    post = rejection_regression(theta[sel, None], smap(x[sel]), smap(x_obs[None])[0],
                                int(0.3 * sel.size))
    return weighted_quantiles(post.draws[:, 0], post.weights, (0.05, 0.5, 0.95))


def test_the_pilot_step_fixes_the_summaries_at_a_bend_of_the_prior(bend_bank):
    """Near theta = 0 the global regression of theta on the features is wrong and the ABC
    posterior with it (median 0.05 for an exact 0.02); fitted on the pilot's members nearest
    to the record, the summaries are right there."""
    for t0 in (0.02, 0.05):
        x_obs = _bend(np.array([t0]))[0]
        lo, med, hi = _bend_exact(x_obs)
        got = _bend_posterior(bend_bank, x_obs, pilot=True)
        assert abs(got[1] - med) < 0.5 * (hi - lo), (t0, got, med)
        if t0 == 0.02:
            assert abs(_bend_posterior(bend_bank, x_obs, pilot=False)[1] - med) > 4 * (hi - lo)


def test_with_the_pilot_step_the_intervals_still_cover(bend_bank):
    """Truths from the prior: the pilot's 90 % intervals contain the truth in 90 % of 200 cases
    within three binomial standard errors (0.064)."""
    rng = np.random.default_rng(8)
    truths = rng.uniform(0.0, 1.0, 200)
    hits = 0
    for t in truths:
        x_obs = _bend(np.array([t]))[0] + BEND_SD * rng.standard_normal(2)
        lo, _, hi = _bend_posterior(bend_bank, x_obs, pilot=True)
        hits += lo <= t <= hi
    assert abs(hits / truths.size - 0.9) < 3 * np.sqrt(0.09 / truths.size), hits


def test_the_pilot_keeps_the_nearest_members_and_checks_its_size():
    f = np.array([[0.0, 0.0], [3.0, 0.0], [1.0, 1.0], [0.1, 0.2]])
    assert pilot_nearest(f, np.zeros(2), 2).tolist() == [0, 3]
    with pytest.raises(VtcdError, match="pilot size"):
        pilot_nearest(f, np.zeros(2), 5)
