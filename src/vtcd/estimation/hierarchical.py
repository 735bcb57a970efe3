"""From a per-pad map with its noise covariance to theta = (family, mean, CV, correlation length).

Model: the map m (N/m, one value per pad) is the field k plus the map's estimation error,
m = k + e, e ~ N(0, C) with C the map's likelihood covariance (no prior). The field has mean mu,
standard deviation sigma and the triangular correlation rho(d) = max(0, 1 - d / L_c) of
``vtcd.fields.Triangular``.

* Moments and correlation length: the Gaussian hierarchical model m ~ N(mu 1, sigma^2 R(L_c) + C).
  With a flat prior on mu it integrates out exactly; the posterior over (sigma / mu, L_c) is
  evaluated on a grid (flat in ln CV and in L_c). The map's noise is thereby deconvolved from the
  spread: the naive spread of m would overstate the CV by the noise variance.
  90 % intervals are equal-tailed quantiles of the posterior (the mean's posterior is a mixture
  of the per-cell normals). These are intervals for the parameters of the process that drew the
  field (a finite line's own mean and CV lie inside them too).
* Family: the composite likelihood of the pads under each eq.-18 family convolved with each pad's
  noise, maximised over (mean, CV); Akaike weights exp(-AIC / 2), the log-likelihoods scaled by
  the effective number of independent pads (n / max(1, L_c / spacing)) because neighbours of a
  correlated field do not count as independent evidence.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy import linalg, optimize, stats

from vtcd.errors import VtcdError
from vtcd.fields import make_marginal

FAMILIES = ("normal", "lognormal", "uniform")
LC_GRID = (0.0, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 7.5, 10.0)  # m; below one pad spacing = 0


@dataclass
class Theta:
    family: str
    family_probabilities: dict
    mean: float                      # N/m, of the estimated distribution
    cv: float                        # 1, of the estimated distribution (std / mean)
    cv_eq18: float                   # the family's eq.-18 CV parameter (normal-quantile CV)
    mean_eq18: float                 # the family's eq.-18 mean parameter (N/m)
    correlation_length: float        # m
    mean_interval_90: tuple
    cv_interval_90: tuple
    correlation_length_interval_90: tuple
    pdf_x: np.ndarray
    pdf: np.ndarray
    naive_cv: float                  # spread of the map alone (no noise deconvolution)
    mean_eq18_interval_90: tuple = (np.nan, np.nan)   # the chosen family's eq.-18 parameters
    cv_eq18_interval_90: tuple = (np.nan, np.nan)
    notes: tuple = ()                # what the data could not tell

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["pdf_x"], d["pdf"] = self.pdf_x.tolist(), self.pdf.tolist()
        return d


def triangular(x: np.ndarray, length: float) -> np.ndarray:
    if length <= 0:
        return np.eye(x.size)
    d = np.abs(x[:, None] - x[None, :])
    return np.maximum(0.0, 1.0 - d / length)


def _lc_cells(m, C, R, sigmas):
    """ln p(m | sigma, R) with mu integrated out (flat prior), and mu's posterior mean and
    variance, for every sigma at once: with C v = lambda R v (V' R V = I),
    V' (sigma^2 R + C) V = sigma^2 I + Lambda, so each sigma costs O(n)."""
    if not np.any(R - np.diag(np.diag(R))) and np.all(np.diag(R) == 1.0):   # R = I
        if not np.any(C - np.diag(np.diag(C))):
            lam, V = np.diag(C).copy(), np.eye(m.size)
        else:
            lam, V = np.linalg.eigh(C)
        logdet_R = 0.0
    else:
        lam, V = linalg.eigh(C, R)
        logdet_R = 2 * np.sum(np.log(np.diag(linalg.cholesky(R, lower=True))))
    lam = np.maximum(lam, 0.0)
    a, b = V.T @ np.ones(m.size), V.T @ m
    d = sigmas[:, None] ** 2 + lam[None, :]          # (n_sigma, n)
    info = np.sum(a**2 / d, axis=1)
    ab = np.sum(a * b / d, axis=1)
    q = np.sum(b**2 / d, axis=1) - ab**2 / info
    logdet = np.sum(np.log(d), axis=1) + logdet_R
    return -0.5 * (logdet + q + np.log(info)), ab / info, 1.0 / info


def information_cells(H, b, R, sigmas):
    """``_lc_cells`` in information form: the map's likelihood exp(-k'Hk/2 + k'b), H allowed to
    be singular (directions the data do not see carry no information, where (J'WJ)^-1 would
    be unbounded), the field k ~ N(mu 1, sigma^2 R), mu flat. With R = L L' and
    L'HL = U diag(lam) U', beta = U'L'b, alpha = U'L'H1 and D = 1 + sigma^2 lam:

        ln p = -1/2 sum ln D + sigma^2/2 sum beta^2 / D + l^2 / (2 P) - 1/2 ln P + const,
        P = 1'H1 - sigma^2 sum alpha^2 / D,   l = 1'b - sigma^2 sum alpha beta / D,

    P = 1'(H^-1 + sigma^2 R)^-1 1 being mu's posterior precision and l / P its mean (the
    Gaussian integrals over z = L^-1 (k - mu 1) and then mu). Equal to ``_lc_cells`` with
    C = H^-1 and m = H^-1 b up to one constant for all sigma."""
    n = b.size
    if not np.any(R - np.diag(np.diag(R))) and np.all(np.diag(R) == 1.0):
        L = np.eye(n)
    else:
        L = linalg.cholesky(R + 1e-10 * np.eye(n), lower=True)
    lam, U = np.linalg.eigh(L.T @ H @ L)
    lam = np.maximum(lam, 0.0)
    h1 = H @ np.ones(n)
    beta, alpha = U.T @ (L.T @ b), U.T @ (L.T @ h1)
    s2 = sigmas[:, None] ** 2
    D = 1.0 + s2 * lam[None, :]
    P = np.sum(h1) - s2[:, 0] * np.sum(alpha**2 / D, axis=1)
    ell = np.sum(b) - s2[:, 0] * np.sum(alpha * beta / D, axis=1)
    P = np.maximum(P, 1e-300)
    logp = (-0.5 * np.sum(np.log(D), axis=1) + 0.5 * s2[:, 0] * np.sum(beta**2 / D, axis=1)
            + 0.5 * ell**2 / P - 0.5 * np.log(P))
    return logp, ell / P, 1.0 / P


def moment_posterior(m, C, x, cv_grid=None, lc_grid=LC_GRID):
    """Grid posterior over (CV, L_c) (flat in ln CV and L_c); weights and per-cell mean
    posteriors (sigma = cv * mean(map) on the grid)."""
    m = np.asarray(m, float)
    scale = float(np.mean(m))
    mn, Cn = m / scale, C / scale**2           # work in units of the map's mean
    cv_grid = np.geomspace(0.002, 0.6, 600) if cv_grid is None else np.asarray(cv_grid)
    shape = (cv_grid.size, len(lc_grid))
    logp, mus, vs = np.empty(shape), np.empty(shape), np.empty(shape)
    for j, lc in enumerate(lc_grid):
        logp[:, j], mus[:, j], vs[:, j] = _lc_cells(mn, Cn, triangular(x, lc), cv_grid)
    w = np.exp(logp - np.max(logp))
    w /= w.sum()
    return cv_grid, np.asarray(lc_grid, float), w, mus * scale, vs * scale**2


def _weighted_quantiles(values, weights, qs):
    order = np.argsort(values)
    v, c = values[order], np.cumsum(weights[order])
    c /= c[-1]
    return [float(np.interp(q, c, v)) for q in qs]


def _family_loglik(kind, mean, cv, m, sd):
    """Sum over pads of ln of the family's density convolved with N(0, sd_j^2)."""
    try:
        marg = make_marginal(kind, mean, cv)
    except VtcdError:
        return -np.inf
    lo, hi = marg.ppf(1e-6), marg.ppf(1 - 1e-6)
    grid = np.linspace(lo - 6 * sd.max(), hi + 6 * sd.max(), 1500)
    f = marg.pdf(grid)
    dk = grid[1] - grid[0]
    # a noise narrower than the grid would alias; two grid steps of smoothing at least
    sd = np.maximum(sd, 2.0 * dk)
    dens = stats.norm.pdf((m[:, None] - grid[None, :]) / sd[:, None]) / sd[:, None]
    p = dens @ f * dk
    return float(np.sum(np.log(np.maximum(p, 1e-300))))


def family_weights(m, sd, mean, cv, n_eff_scale: float, families=FAMILIES):
    """Composite log-likelihood per family at the estimated actual mean, maximised over the
    family's eq.-18 CV near the moment estimate; Akaike weights (one fitted parameter each)."""
    out = {}
    for kind in families:
        c0 = cv_eq18_from_cv(kind, cv)

        def neg(c, kind=kind):
            mean18 = mean / _mean_ratio(kind, c)
            return -_family_loglik(kind, mean18, c, m, sd)

        res = optimize.minimize_scalar(neg, bounds=(0.5 * c0, min(1.5 * c0, 0.42)),
                                       method="bounded", options={"xatol": 1e-3 * c0})
        out[kind] = (-res.fun * n_eff_scale, mean / _mean_ratio(kind, res.x), float(res.x))
    ll = np.array([out[k][0] for k in families])
    w = np.exp(ll - ll.max())
    w /= w.sum()
    return {k: float(p) for k, p in zip(families, w)}, out


def _mean_ratio(kind: str, cv18: float) -> float:
    """Actual mean / eq.-18 mean parameter of a family (1 for normal and uniform)."""
    return float(make_marginal(kind, 1.0, cv18).mean())


def cv_eq18_from_cv(kind: str, cv: float) -> float:
    """The eq.-18 CV parameter whose family has this actual std / mean."""
    if kind == "normal" or cv <= 0:
        return float(cv)

    def actual(c):
        mg = make_marginal(kind, 1.0, c)
        return mg.std() / mg.mean()

    hi, lo = (0.4 if kind == "uniform" else 0.42), 1e-4
    if actual(hi) < cv:
        return hi
    if actual(lo) >= cv:          # a spread below 1e-4: every family is the same point
        return float(cv)
    return float(optimize.brentq(lambda c: actual(c) - cv, lo, hi))


def _moments_given_lc(m, C, R, kurt_factor):
    """Method-of-moments sigma^2 with the map's noise removed, and the sampling law of s^2.

    E[s^2] = a sigma^2 + b with a = (tr R - 1'R1/n)/(n-1), b = (tr C - 1'C1/n)/(n-1);
    Var(s^2) = 2 tr((P S)^2)/(n-1)^2 for a Gaussian field (P the centring projector, S the
    covariance), scaled by (kurtosis - 1)/2 for another marginal; s^2 is taken as a scaled
    chi-square with nu = 2 E^2 / Var (Satterthwaite)."""
    n = m.size
    s2 = float(np.var(m, ddof=1))
    a = (np.trace(R) - R.sum() / n) / (n - 1)
    b = (np.trace(C) - C.sum() / n) / (n - 1)
    sigma2 = max((s2 - b) / a, 1e-12 * s2)
    S = sigma2 * R + C
    PS = S - S.mean(axis=0, keepdims=True)
    PS = PS - PS.mean(axis=1, keepdims=True)
    var_s2 = 2.0 * np.sum(PS * PS.T) / (n - 1) ** 2 * kurt_factor
    nu = 2.0 * (a * sigma2 + b) ** 2 / var_s2
    var_mu = S.sum() / n**2
    return s2, a, b, sigma2, nu, var_mu


def moment_draws(m, C, x, lc_grid, lc_weights, rng, n_draws):
    """Draws of (mu, sigma, L_c): L_c from its grid posterior, sigma^2 by inverting the
    scaled-chi-square pivot of s^2, mu normal around the map's mean with its variance
    1'S1/n^2 (the field's correlation and the map's noise both widen it)."""
    centred = m - m.mean()
    kurt = float(np.mean(centred**4) / np.mean(centred**2) ** 2)
    kurt_factor = float(np.clip((kurt - 1.0) / 2.0, 0.3, 3.0))
    picks = rng.choice(len(lc_grid), size=n_draws, p=lc_weights)
    mu = np.empty(n_draws)
    sigma = np.empty(n_draws)
    point = 0.0
    for j in np.unique(picks):
        idx = np.flatnonzero(picks == j)
        s2, a, b, sigma2, nu, var_mu = _moments_given_lc(m, C, triangular(x, lc_grid[j]),
                                                         kurt_factor)
        chi = rng.chisquare(nu, idx.size) / nu
        sigma[idx] = np.sqrt(np.maximum((s2 / chi - b) / a, 1e-12 * s2))
        mu[idx] = m.mean() + np.sqrt(var_mu) * rng.standard_normal(idx.size)
        point += lc_weights[j] * sigma2
    wsum = float(np.sum(lc_weights[np.unique(picks)]))
    return mu, sigma, np.asarray(lc_grid)[picks], float(np.sqrt(point / wsum))


def estimate_theta(k_map, cov_log, x, spacing: float, rng=None, n_draws: int = 4000,
                   families=FAMILIES) -> Theta:
    """theta from the map (N/m) and the covariance of ln k (delta method to N/m).

    The correlation length comes from the Gaussian hierarchical grid posterior; the mean and
    the spread from moments with the map's noise removed (the Gaussian likelihood's sigma
    leans on R^-1, which for a triangular correlation is nearly singular at some wavelengths
    and overstated the CV by about 10 % on correlated test fields; moments do not)."""
    k_map = np.asarray(k_map, float)
    x = np.asarray(x, float)
    if k_map.size < 8:
        raise VtcdError(f"{k_map.size} pads in the map; a distribution needs at least 8 "
                        "(measure a longer line)")
    # delta method with the map's mean square, not each pad's own value: weights that follow
    # each pad's noisy estimate would bias the mean low
    C = cov_log * np.mean(k_map**2)
    _, lc_g, w, _, _ = moment_posterior(k_map, C, x)
    rng = np.random.default_rng(0) if rng is None else rng
    lc_marg = w.sum(axis=0)
    lc_marg = lc_marg / lc_marg.sum()
    mu_draw, sigma_draw, lc_draw, sigma_hat = moment_draws(k_map, C, x, lc_g, lc_marg, rng,
                                                           n_draws)
    mean = float(np.mean(k_map))
    return _theta(k_map, np.sqrt(np.diag(C)), mean, sigma_hat / mean, lc_g, lc_marg, mu_draw,
                  sigma_draw / mu_draw, spacing, families)


def _theta(k_map, sd, mean, cv, lc_grid, lc_marg, mu_draw, cv_draw, spacing, families):
    """Theta from point estimates and posterior draws: the family by ``family_weights`` on
    the map with its per-pad sd, the PDF of that family with (mean, cv), 90 % intervals of
    the draws (the eq.-18 ones mapped through the family), L_c at its posterior mode."""
    lc = float(np.asarray(lc_grid)[np.argmax(lc_marg)])
    probs, _ = family_weights(k_map, sd, mean, cv, 1.0 / max(1.0, lc / spacing), families)
    family = max(probs, key=probs.get)
    cv18 = cv_eq18_from_cv(family, cv)
    marg = make_marginal(family, mean / _mean_ratio(family, cv18), cv18)
    pdf_x = np.linspace(marg.ppf(1e-4), marg.ppf(1 - 1e-4), 401)
    ones = np.ones(mu_draw.size)
    mean18_draw, cv18_draw = eq18_parameters(family, mu_draw, cv_draw)
    q90 = (0.05, 0.95)
    return Theta(family, probs, mean, cv, cv18, mean / _mean_ratio(family, cv18), lc,
                 tuple(_weighted_quantiles(mu_draw, ones, q90)),
                 tuple(_weighted_quantiles(cv_draw, ones, q90)),
                 cell_quantiles(lc_grid, lc_marg, q90, spacing),
                 pdf_x, marg.pdf(pdf_x), float(np.std(k_map) / np.mean(k_map)),
                 tuple(_weighted_quantiles(mean18_draw, ones, q90)),
                 tuple(_weighted_quantiles(cv18_draw, ones, q90)))


def estimate_theta_information(k_map, H, b, x, spacing: float, sd, rng=None,
                               n_draws: int = 4000, families=FAMILIES) -> Theta:
    """theta from the map's likelihood in information form (N/m: exp(-k'Hk/2 + k'b), see
    ``information_cells``), for maps the data do not resolve pad by pad (the CA mortar seen
    through the slab). The moments of ``estimate_theta`` subtract the trace of (J'WJ)^-1,
    which such maps make unbounded; here every direction counts by its own information.

    Mean, CV and correlation length: the grid posterior (flat in ln CV and L_c), mu's normal
    posterior per cell; the estimate is the posterior median of each. Family: as in
    ``estimate_theta``, from the map and the per-pad sd ``sd``, unless the median sd exceeds
    the field's estimated spread: then the values are not resolved one by one, the families
    are given even odds and ``notes`` says so."""
    k_map = np.asarray(k_map, float)
    x = np.asarray(x, float)
    if k_map.size < 8:
        raise VtcdError(f"{k_map.size} pads in the map; a distribution needs at least 8 "
                        "(measure a longer line)")
    scale = float(np.mean(k_map))
    Hn, bn = H * scale**2, b * scale
    cv_grid = np.geomspace(0.002, 0.6, 600)
    shape = (cv_grid.size, len(LC_GRID))
    logp, mus, vs = np.empty(shape), np.empty(shape), np.empty(shape)
    for j, lc in enumerate(LC_GRID):
        logp[:, j], mus[:, j], vs[:, j] = information_cells(Hn, bn, triangular(x, lc), cv_grid)
    w = np.exp(logp - logp.max())
    w /= w.sum()
    rng = np.random.default_rng(0) if rng is None else rng
    cell = rng.choice(w.size, size=n_draws, p=w.ravel())
    ci, lj = np.unravel_index(cell, shape)
    mu_draw = scale * (mus[ci, lj] + np.sqrt(vs[ci, lj]) * rng.standard_normal(n_draws))
    cv_draw = scale * cv_grid[ci] / mu_draw
    mean, cv = float(np.median(mu_draw)), float(np.median(cv_draw))
    th = _theta(k_map, sd, mean, cv, LC_GRID, w.sum(axis=0), mu_draw, cv_draw, spacing,
                families)
    ratio = float(np.median(sd)) / (cv * mean)
    if ratio > 1.0:
        # each value's own noise exceeds the field's spread: the map holds the spread (above),
        # not the shape of the values' distribution, so the families stay at even odds
        th.family_probabilities = {k: 1.0 / len(families) for k in families}
        th.notes = (f"family not identified: the map's per-value noise is {ratio:.2g} x the "
                    f"field's spread (families at even odds; the PDF drawn as {th.family})",)
    return th


def field_posterior(H, b, x, theta: Theta):
    """Per-pad posterior (mean, sd; N/m) of the field given the map's likelihood in
    information form and the estimated theta as its Gaussian prior, k ~ N(mean 1, sigma^2 R):
    precision H + (sigma^2 R)^-1, mean by the same system with b + (sigma^2 R)^-1 mean 1.
    Where the data resolve a pad it keeps the map's value; where they do not (through the
    slab) it shrinks towards the mean by the estimated spread instead of by the map's weak
    start prior, and its sd is that of the field there."""
    sigma = theta.cv * theta.mean
    R = triangular(np.asarray(x, float), theta.correlation_length) + 1e-8 * np.eye(b.size)
    P = np.linalg.inv(sigma**2 * R)
    A = H + P
    mean = np.linalg.solve(A, b + P @ np.full(b.size, theta.mean))
    return mean, np.sqrt(np.diag(np.linalg.inv(A)))


def cell_quantiles(grid, weights, qs, spacing: float) -> tuple:
    """Quantiles of a grid posterior read as a histogram: each grid point's mass spread
    evenly over its cell (half-way to its neighbours; the first cell, L_c = 0, reaches one pad
    spacing, below which a triangular correlation leaves the pads independent). A posterior
    on one grid point then gives that point's cell, the grid's resolution, not a point."""
    g = np.asarray(grid, float)
    edges = np.r_[g[0], 0.5 * (g[1:] + g[:-1]), g[-1] + 0.5 * (g[-1] - g[-2])]
    if g[0] == 0.0:
        edges[1] = min(spacing, g[1])
    cdf = np.r_[0.0, np.cumsum(weights)] / np.sum(weights)
    return tuple(float(np.interp(q, cdf, edges)) for q in qs)


def eq18_parameters(kind: str, mean, cv):
    """The family's eq.-18 (mean, CV) parameters of distributions with actual moments
    (mean, cv), elementwise: the CV through a table of the family's actual CV (monotone in
    the parameter), the mean divided by the family's actual-to-parameter mean ratio."""
    mean, cv = np.asarray(mean, float), np.asarray(cv, float)
    if kind == "normal":
        return mean, cv
    table, actual, ratio = _eq18_table(kind)
    cv18 = np.interp(cv, actual, table)
    return mean / np.interp(cv18, table, ratio), cv18


@functools.lru_cache(maxsize=None)
def _eq18_table(kind: str):
    """eq.-18 CV parameters, the family's actual CV and actual-mean / parameter ratio."""
    table = np.linspace(1e-4, 0.4 if kind == "uniform" else 0.42, 160)
    margs = [make_marginal(kind, 1.0, c) for c in table]
    actual = np.array([m.std() / m.mean() for m in margs])
    ratio = np.array([m.mean() for m in margs])
    return table, actual, ratio
