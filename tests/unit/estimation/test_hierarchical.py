"""Theta from a noisy map: a linear-Gaussian toy whose posterior is known in closed form."""

import numpy as np
import pytest
from scipy import integrate, stats

from vtcd.estimation.hierarchical import _lc_cells, eq18_parameters, estimate_theta, triangular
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


@pytest.mark.parametrize("n_cases", [3, pytest.param(40, marks=pytest.mark.slow)])
def test_mean_interval_includes_the_sampling_error_of_a_correlated_line(n_cases):
    """A 150-pad line with a 4 m correlation holds about 150 / (4 / 0.65) = 24 independent
    values, so its mean scatters about 2.5 times more than that of 150 independent pads. The
    90 % interval of the generator's mean must carry that scatter: its half-width is about
    1.645 sd of the mean of 24 values, and over 40 lines it contains the generator's mean in
    90 % of them within a binomial 3-sigma band (an interval built on 150 independent pads
    would cover about 50 %)."""
    rng = np.random.default_rng(41)
    marg = make_marginal("lognormal", 4e7, 0.2)
    hits, half_widths = 0, []
    for _ in range(n_cases):
        k = RandomField(marg, correlation_length=4.0, spacing=0.65).sample(150, rng=rng)[0]
        m = np.exp(np.log(k) + 0.01 * rng.standard_normal(k.size))
        th = estimate_theta(m, np.eye(k.size) * 0.01**2, np.arange(k.size) * 0.65, 0.65,
                            rng=rng, n_draws=2000)
        lo, hi = th.mean_interval_90
        hits += lo < marg.mean() < hi
        half_widths.append(0.5 * (hi - lo) / th.mean)
    # the width is that of the correlated line: 1.645 sd of the mean of 24 values (the
    # actual CV 0.185 of this log-normal), not of 150 (a factor 2.5 between them)
    independent = 1.645 * 0.185 / np.sqrt(150)
    assert 1.8 * independent < np.median(half_widths) < 3.5 * independent
    if n_cases >= 40:
        assert abs(hits / n_cases - 0.9) < 3 * np.sqrt(0.09 / n_cases), hits


def test_eq18_parameters_of_actual_moments_in_closed_form():
    """uniform (eq. 18, tail 1 %): half-width z sigma / 0.98, so actual CV = CV18 z / (0.98
    sqrt 3) and the same mean; log-normal: ln X between ln(1 -+ z CV18) at the 1/99 % points,
    so s = ln((1 + z c)/(1 - z c)) / 2z, median sqrt((1 - z c)(1 + z c)), mean = median
    exp(s^2 / 2), actual CV = sqrt(exp(s^2) - 1)."""
    z = stats.norm.ppf(0.99)
    m, c = eq18_parameters("uniform", np.array([3e7]), np.array([0.25]))
    assert m[0] == pytest.approx(3e7) and c[0] == pytest.approx(0.25 * 0.98 * np.sqrt(3) / z,
                                                                    rel=1e-4)
    c18 = 0.27
    s = np.log((1 + z * c18) / (1 - z * c18)) / (2 * z)
    mean = 4e7 * np.sqrt((1 - z * c18) * (1 + z * c18)) * np.exp(s**2 / 2)
    m, c = eq18_parameters("lognormal", np.array([mean]), np.array([np.sqrt(np.exp(s**2) - 1)]))
    assert m[0] == pytest.approx(4e7, rel=1e-4) and c[0] == pytest.approx(c18, rel=1e-4)
    m, c = eq18_parameters("normal", np.array([4e7]), np.array([0.1]))
    assert (m[0], c[0]) == (4e7, 0.1)


def test_eq18_intervals_are_the_actual_ones_mapped_through_the_family():
    rng = np.random.default_rng(12)
    _, m, C, x = _case(rng, 300, 0.2, 0.01, family="uniform")
    th = estimate_theta(m, C, x, 0.65, families=("uniform",))
    z = stats.norm.ppf(0.99)
    factor = z / (0.98 * np.sqrt(3))      # actual CV / eq.-18 CV of the uniform
    np.testing.assert_allclose(np.array(th.cv_eq18_interval_90) * factor, th.cv_interval_90,
                               rtol=1e-3)
    assert th.cv_eq18_interval_90[0] < 0.2 < th.cv_eq18_interval_90[1]
    np.testing.assert_allclose(th.mean_eq18_interval_90, th.mean_interval_90, rtol=1e-9)


def test_correlation_length_interval_spans_the_grid_cell_of_a_sharp_posterior():
    """All mass on L_c = 3 m (cells half-way to 2 and 4 m): the 90 % interval is the middle
    90 % of [2.5, 3.5] m, not the point 3; all on 0: the middle of [0, one pad spacing]."""
    from vtcd.estimation.hierarchical import LC_GRID, cell_quantiles

    w = np.zeros(len(LC_GRID))
    w[LC_GRID.index(3.0)] = 1.0
    assert cell_quantiles(LC_GRID, w, (0.05, 0.95), 0.65) == pytest.approx((2.55, 3.45))
    w[:] = 0.0
    w[0] = 1.0
    assert cell_quantiles(LC_GRID, w, (0.05, 0.95), 0.65) == pytest.approx((0.0325, 0.6175))


def test_information_form_is_the_covariance_form_when_the_map_is_resolved():
    """With an invertible H the information-form likelihood equals ``_lc_cells`` with
    C = H^-1 and m = H^-1 b, up to one constant for all sigma; mu's posterior too."""
    from vtcd.estimation.hierarchical import information_cells

    rng = np.random.default_rng(5)
    n = 15
    x = np.arange(n) * 0.65
    A = rng.standard_normal((n, n)) * 0.05
    C = A @ A.T + 0.02 * np.eye(n)
    H = np.linalg.inv(C)
    m = 1.0 + rng.multivariate_normal(np.zeros(n), 0.1**2 * np.eye(n) + C)
    sigmas = np.array([0.03, 0.1, 0.3])
    for R in (np.eye(n), triangular(x, 2.0)):
        ref, mu_ref, v_ref = _lc_cells(m, C, R, sigmas)
        got, mu, v = information_cells(H, H @ m, R, sigmas)
        d = got - ref
        np.testing.assert_allclose(d - d[0], 0.0, atol=1e-7)
        np.testing.assert_allclose(mu, mu_ref, rtol=1e-9)
        np.testing.assert_allclose(v, v_ref, rtol=1e-7)


def _smoothed_case(rng, n, cv, noise):
    """A field seen only through a [1, 2, 1] / 4 moving average (the alternating pattern is
    not seen at all, as a slab averages the CA mortar under it) plus white noise: the
    likelihood's H = A'A / noise^2 is singular."""
    k = 4e7 * (1 + cv * rng.standard_normal(n))
    A = np.zeros((n - 2, n))
    for i in range(n - 2):
        A[i, i:i + 3] = (0.25, 0.5, 0.25)
    y = A @ k + noise * 4e7 * rng.standard_normal(n - 2)
    H = A.T @ A / (noise * 4e7) ** 2
    b = A.T @ y / (noise * 4e7) ** 2
    # the map a damped fit would give: the least-squares solution with a small ridge
    k_map = np.linalg.solve(H + np.eye(n) / (4e7) ** 2, b + np.ones(n) / 4e7)
    return k, k_map, H, b, np.arange(n) * 0.65


@pytest.mark.parametrize("n_cases", [20, pytest.param(200, marks=pytest.mark.slow)])
def test_information_form_covers_a_field_the_data_do_not_resolve(n_cases):
    """Over repeated smoothed-and-noisy cases (the map's own pad values far off) the 90 %
    intervals of the generator's mean and CV from the information form contain them in 90 %
    of cases within a binomial 3-sigma band."""
    from vtcd.estimation.hierarchical import estimate_theta_information

    rng = np.random.default_rng(77)
    hits = np.zeros(2)
    for _ in range(n_cases):
        _, k_map, H, b, x = _smoothed_case(rng, 120, 0.15, 0.04)
        th = estimate_theta_information(k_map, H, b, x, 0.65, np.full(120, 0.04 * 4e7),
                                        rng=rng, n_draws=2000, families=("normal",))
        hits += [th.mean_interval_90[0] < 4e7 < th.mean_interval_90[1],
                 th.cv_interval_90[0] < 0.15 < th.cv_interval_90[1]]
    cover = hits / n_cases
    assert np.all(np.abs(cover - 0.9) < 3 * np.sqrt(0.09 / n_cases)), cover


def test_moments_lose_the_spread_of_an_unresolved_field_and_the_information_form_keeps_it():
    """The same smoothed case, 600 pads: the moments subtract the trace of a nearly
    unbounded (J'WJ)^-1 and return a CV far below the truth; the information form returns it
    within 15 % (its 90 % half-width here is about 10 %)."""
    from vtcd.estimation.hierarchical import estimate_theta_information

    rng = np.random.default_rng(8)
    k, k_map, H, b, x = _smoothed_case(rng, 600, 0.15, 0.04)
    own = k.std() / k.mean()
    info = estimate_theta_information(k_map, H, b, x, 0.65, np.full(600, 0.04 * 4e7),
                                      families=("normal",))
    assert info.cv == pytest.approx(own, rel=0.15)
    # estimate_theta takes the covariance of ln k: (J'WJ)^-1 / k^2 (a tiny ridge to invert)
    cov_log = np.linalg.inv(H + np.eye(600) * 1e-6 * np.trace(H) / 600) / np.mean(k_map**2)
    moments = estimate_theta(k_map, cov_log, x, 0.65, families=("normal",))
    assert moments.cv < 0.7 * own


def test_field_posterior_of_an_unresolved_field_is_closer_and_calibrated():
    """The smoothed case: the per-pad posterior under the estimated theta is closer to the
    true pads than the ridge map (the unseen alternating part shrinks by the field's spread),
    and its sd is calibrated: standardised errors RMS within 15 % of 1 over 600 pads."""
    from vtcd.estimation.hierarchical import estimate_theta_information, field_posterior

    rng = np.random.default_rng(9)
    k, k_map, H, b, x = _smoothed_case(rng, 600, 0.15, 0.04)
    th = estimate_theta_information(k_map, H, b, x, 0.65, np.full(600, 0.04 * 4e7),
                                    families=("normal",))
    mean, sd = field_posterior(H, b, x, th)
    rmse = lambda v: np.sqrt(np.mean((v / k - 1) ** 2))   # noqa: E731
    assert rmse(mean) < 0.8 * rmse(k_map)
    assert np.sqrt(np.mean(((mean - k) / sd) ** 2)) == pytest.approx(1.0, abs=0.15)


def test_families_stay_at_even_odds_when_no_value_is_resolved():
    """Per-value noise above the field's spread: the spread is still estimated, the family
    is not, and a note says so."""
    from vtcd.estimation.hierarchical import estimate_theta_information

    rng = np.random.default_rng(10)
    _, k_map, H, b, x = _smoothed_case(rng, 200, 0.15, 0.04)
    th = estimate_theta_information(k_map, H, b, x, 0.65, np.full(200, 0.5 * 4e7))
    assert set(th.family_probabilities.values()) == {1 / 3}
    assert th.notes and "family not identified" in th.notes[0]
    resolved = estimate_theta_information(k_map, H, b, x, 0.65, np.full(200, 0.01 * 4e7))
    assert not resolved.notes and max(resolved.family_probabilities.values()) > 1 / 3
