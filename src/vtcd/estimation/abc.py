"""Approximate Bayesian computation on a bank of simulations drawn from the prior.

Three pieces, independent of the simulator:

* Semi-automatic summaries (Fearnhead and Prangle 2012, J. R. Stat. Soc. B 74, 419-474): a
  ridge regression of the parameters on the simulations' features (and their squares), fitted
  on the bank; its predictions E[theta | features] are the summaries, one per parameter.
* A pilot rejection step (the pilot run of Fearnhead and Prangle's semi-automatic ABC, which
  restricts the prior to where the data could have come from before the summaries are
  fitted): the bank members nearest to the observation in the raw features, each scaled by
  its bank standard deviation. The summaries' regression is then fitted on these members only,
  so it need be right only near the observation, not across the whole prior (a global
  quadratic regression is worst at the prior's corners, where a long, precise record of a
  truth there lies).
* Rejection with local-linear regression adjustment (Beaumont, Zhang and Balding 2002,
  Genetics 162, 2025-2035): the bank members nearest to the observed summaries are kept with
  Epanechnikov weights, and each kept parameter is moved along the local regression of theta on
  the summaries to the observed summaries, theta_i - B (s_i - s_obs).

For a linear-Gaussian model the regression of theta on the data is exactly linear with a
constant residual covariance, so the adjusted draws are draws of the exact posterior; that is
the toy on which this module is tested.

Bounded parameters are adjusted on the logit scale of their prior range (Hamilton et al. 2005,
PNAS 102, 11640), so that adjusted draws stay inside the prior's support.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtcd.errors import VtcdError

EDGE = 1e-6   # fraction of a prior range kept between a logit-scale draw and its bounds


def to_unbounded(values: np.ndarray, bounds) -> np.ndarray:
    """Parameters (N, p) on an unbounded scale: per column None (unchanged), "log" (positive
    values) or (lo, hi) (logit of the range)."""
    v = np.array(values, dtype=float, ndmin=2)
    out = v.copy()
    for j, b in enumerate(bounds):
        if b is None:
            continue
        if b == "log":
            out[:, j] = np.log(v[:, j])
            continue
        lo, hi = b
        u = np.clip((v[:, j] - lo) / (hi - lo), EDGE, 1 - EDGE)
        out[:, j] = np.log(u / (1 - u))
    return out


def from_unbounded(values: np.ndarray, bounds) -> np.ndarray:
    v = np.array(values, dtype=float, ndmin=2)
    out = v.copy()
    for j, b in enumerate(bounds):
        if b is None:
            continue
        if b == "log":
            out[:, j] = np.exp(v[:, j])
            continue
        lo, hi = b
        out[:, j] = lo + (hi - lo) / (1 + np.exp(-v[:, j]))
    return out


@dataclass
class SummaryMap:
    """s = [1, z, z^2] @ coef with z the standardised features."""

    centre: np.ndarray
    scale: np.ndarray
    coef: np.ndarray
    quadratic: bool

    def design(self, features: np.ndarray) -> np.ndarray:
        z = (np.atleast_2d(features) - self.centre) / self.scale
        cols = [np.ones((z.shape[0], 1)), z] + ([z**2] if self.quadratic else [])
        return np.hstack(cols)

    def __call__(self, features: np.ndarray) -> np.ndarray:
        return self.design(features) @ self.coef


def fit_summaries(features: np.ndarray, targets: np.ndarray, ridge: float = 1e-3,
                  quadratic: bool = True) -> SummaryMap:
    """Ridge regression of targets (N, k) on features (N, f): the semi-automatic summaries."""
    f = np.asarray(features, float)
    t = np.asarray(targets, float)
    if f.shape[0] != t.shape[0]:
        raise VtcdError(f"{f.shape[0]} feature rows for {t.shape[0]} parameter rows")
    if not np.all(np.isfinite(f)):
        raise VtcdError("a simulation's summary features are not finite (a diverged run?)")
    centre, scale = f.mean(axis=0), f.std(axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    sm = SummaryMap(centre, scale, np.zeros(0), quadratic)
    X = sm.design(f)
    pen = ridge * X.shape[0] * np.eye(X.shape[1])
    pen[0, 0] = 0.0                                  # no penalty on the intercept
    sm.coef = np.linalg.solve(X.T @ X + pen, X.T @ t)
    return sm


def cross_validated_r2(features, targets, ridge: float, quadratic: bool,
                       folds: int = 4) -> np.ndarray:
    """Out-of-fold R^2 of each target's summary (contiguous folds of the bank)."""
    n = features.shape[0]
    edges = np.linspace(0, n, folds + 1).astype(int)
    pred = np.empty_like(np.asarray(targets, float))
    for a, b in zip(edges[:-1], edges[1:]):
        train = np.r_[0:a, b:n]
        sm = fit_summaries(features[train], targets[train], ridge, quadratic)
        pred[a:b] = sm(features[a:b])
    resid = np.var(pred - targets, axis=0)
    return 1.0 - resid / np.maximum(np.var(targets, axis=0), 1e-300)


def choose_summaries(features, targets, ridges=(1e-3, 1e-2, 1e-1, 1.0),
                     min_r2: float = 0.05) -> tuple[SummaryMap, np.ndarray, np.ndarray]:
    """The ridge and degree with the best mean out-of-fold R^2, refitted on the whole bank;
    the targets whose summary explains less than min_r2 out of fold are dropped (a summary that
    predicts nothing only adds noise to the distance). Returns the map, the kept target
    columns and every target's R^2."""
    f, t = np.asarray(features, float), np.asarray(targets, float)
    best = None
    for quad in (False, True):
        for ridge in ridges:
            r2 = cross_validated_r2(f, t, ridge, quad)
            if best is None or np.mean(r2) > np.mean(best[2]):
                best = (ridge, quad, r2)
    ridge, quad, r2 = best
    keep = np.flatnonzero(r2 >= min_r2)
    if keep.size == 0:
        raise VtcdError("no summary of the response predicts any parameter (out-of-fold R^2 "
                        f"{np.round(r2, 2).tolist()}); a longer record or more simulations "
                        "are needed")
    return fit_summaries(f, t[:, keep], ridge, quad), keep, r2


def outside_bank(f_bank: np.ndarray, f_obs: np.ndarray, names) -> list[str]:
    """The observation's features that lie outside the bank's range (below its least member or
    above its largest). There the summaries of :func:`fit_summaries` extrapolate from members
    unlike the observation, and the posterior is not supported by the bank."""
    f_bank = np.atleast_2d(np.asarray(f_bank, float))
    f_obs = np.asarray(f_obs, float).ravel()
    out = (f_obs < f_bank.min(axis=0)) | (f_obs > f_bank.max(axis=0))
    return [str(n) for n, o in zip(names, out) if o]


def pilot_nearest(f_bank: np.ndarray, f_obs: np.ndarray, n: int) -> np.ndarray:
    """Indices of the n bank members nearest to the observation in the features, each scaled
    by its standard deviation over the bank (the pilot step; ascending distance)."""
    f_bank = np.atleast_2d(np.asarray(f_bank, float))
    f_obs = np.asarray(f_obs, float).ravel()
    if not 2 <= n <= f_bank.shape[0]:
        raise VtcdError(f"pilot size {n} must lie in 2..{f_bank.shape[0]} (the bank's size)")
    sd = f_bank.std(axis=0)
    sd = np.where(sd > 0, sd, 1.0)
    dist = np.sqrt(np.sum(((f_bank - f_obs) / sd) ** 2, axis=1))
    return np.argsort(dist, kind="stable")[:n]


@dataclass
class AbcPosterior:
    draws: np.ndarray       # (n_accept, p) regression-adjusted parameters (unbounded scale)
    weights: np.ndarray     # (n_accept,) Epanechnikov weights, summing to 1
    accepted: np.ndarray    # (n_accept,) indices into the bank
    bandwidth: float        # distance of the furthest kept member (scaled summaries)
    distances: np.ndarray   # (n_accept,)


def rejection_regression(theta_u: np.ndarray, s_bank: np.ndarray, s_obs: np.ndarray,
                         n_accept: int, adjust: bool = True) -> AbcPosterior:
    """Keep the n_accept bank members nearest to s_obs (summaries scaled by their bank MAD),
    weight them by the Epanechnikov kernel and regression-adjust their parameters."""
    theta_u = np.atleast_2d(np.asarray(theta_u, float))
    s_bank = np.atleast_2d(np.asarray(s_bank, float))
    s_obs = np.asarray(s_obs, float).ravel()
    n = s_bank.shape[0]
    if not 2 <= n_accept <= n:
        raise VtcdError(f"n_accept={n_accept} must lie in 2..{n} (the bank's size)")
    mad = np.median(np.abs(s_bank - np.median(s_bank, axis=0)), axis=0) * 1.4826
    mad = np.where(mad > 0, mad, np.std(s_bank, axis=0) + 1e-300)
    dist = np.sqrt(np.sum(((s_bank - s_obs) / mad) ** 2, axis=1))
    idx = np.argsort(dist)[:n_accept]
    h = float(dist[idx[-1]]) * (1 + 1e-9) + 1e-300
    w = 1.0 - (dist[idx] / h) ** 2
    w = np.maximum(w, 1e-12)
    w /= w.sum()
    th = theta_u[idx]
    if adjust:
        ds = (s_bank[idx] - s_obs) / mad
        X = np.hstack([np.ones((idx.size, 1)), ds])
        XtW = X.T * w
        beta = np.linalg.lstsq(XtW @ X, XtW @ th, rcond=None)[0]
        th = th - ds @ beta[1:]
    return AbcPosterior(th, w, idx, h, dist[idx])


def weighted_quantiles(values: np.ndarray, weights: np.ndarray, qs) -> list[float]:
    """Quantiles of a weighted sample (the weighted empirical CDF, interpolated)."""
    order = np.argsort(values)
    v = np.asarray(values, float)[order]
    c = np.cumsum(np.asarray(weights, float)[order])
    c = (c - 0.5 * np.asarray(weights, float)[order]) / c[-1]
    return [float(np.interp(q, c, v)) for q in qs]
