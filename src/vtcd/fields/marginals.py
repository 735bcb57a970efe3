"""Marginal distributions of a random track value (eq. 18, eq. 19)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import special, stats

from vtcd.errors import VtcdError

TAIL = 0.01  # eq. 18: the 1 % and 99 % quantiles are matched


# --------------------------------------------------------------------------------------------
# Marginals (eq. 18, eq. 19)
# --------------------------------------------------------------------------------------------


def quantile_z(tail: float = TAIL) -> float:
    """Standard-normal quantile z = Phi^-1(1 - tail); 2.3263 for the paper's 1 %/99 % (eq. 18)."""
    return float(stats.norm.isf(tail))


def cv_limit(tail: float = TAIL) -> float:
    """Largest CV for which the normal's `tail` quantile M (1 - z CV) stays positive: 1/z."""
    return 1.0 / quantile_z(tail)


@dataclass(frozen=True)
class Marginal:
    """A frozen continuous distribution of a track parameter, with its parameters and a text.

    ``dist`` is a frozen ``scipy.stats`` distribution; ``params`` the named parameters
    (uniform: ``low``/``high``; normal: ``mu``/``sigma``; log-normal: log-space ``mu``/``sigma``;
    a scipy distribution: its keyword arguments).
    """

    kind: str
    dist: object
    params: dict
    description: str

    def mean(self) -> float:
        return float(self.dist.mean())

    def std(self) -> float:
        return float(self.dist.std())

    def entropy(self) -> float:
        """Differential entropy in nats (depends on the unit of the values)."""
        return float(self.dist.entropy())

    def ppf(self, q):
        return self.dist.ppf(q)

    def cdf(self, x):
        return self.dist.cdf(x)

    def pdf(self, x):
        return self.dist.pdf(x)

    def from_gaussian(self, z):
        """Map standard-normal values z to this marginal: F^-1(Phi(z)) (the copula transform).

        Closed forms for the three eq.-18 marginals; otherwise ppf for z <= 0 and isf for z > 0
        so that far tails (|z| > 8, where Phi(z) rounds to 1) stay finite.
        """
        z = np.asarray(z, dtype=float)
        p = self.params
        if self.kind == "normal":
            return p["mu"] + p["sigma"] * z
        if self.kind == "lognormal":
            return np.exp(p["mu"] + p["sigma"] * z)
        if self.kind == "uniform":
            return p["low"] + (p["high"] - p["low"]) * special.ndtr(z)
        lower = self.dist.ppf(special.ndtr(np.minimum(z, 0.0)))
        upper = self.dist.isf(special.ndtr(-np.maximum(z, 0.0)))
        return np.where(z <= 0.0, lower, upper)

    @property
    def is_normal(self) -> bool:
        return self.kind in ("normal", "norm")

    def summary(self, tail: float = TAIL) -> dict:
        """Parameters, mean, std, the `tail` and 1 - `tail` quantiles and entropy (nats)."""
        return {
            "description": self.description,
            "parameters": {k: float(v) for k, v in self.params.items()},
            "mean": self.mean(),
            "std": self.std(),
            "q01": float(self.ppf(tail)),
            "q99": float(self.ppf(1.0 - tail)),
            "entropy_nat": self.entropy(),
        }


_KIND_ALIASES = {
    "uniform": "uniform", "u": "uniform",
    "normal": "normal", "gaussian": "normal", "norm": "normal", "n": "normal",
    "lognormal": "lognormal", "log-normal": "lognormal", "lognorm": "lognormal",
    "log_normal": "lognormal",
}


def _check_mean_cv(mean: float, cv: float, tail: float) -> None:
    if not (np.isfinite(mean) and mean > 0):
        raise VtcdError(f"mean={mean!r} must be a positive finite number in SI units "
                        "(e.g. 4.0e7 N/m for a pad stiffness)")
    limit = cv_limit(tail)
    if not (np.isfinite(cv) and 0.0 < cv < limit):
        raise VtcdError(
            f"cv={cv!r} must satisfy 0 < cv < {limit:.4f}: the normal's {100 * tail:g} % quantile "
            f"M (1 - {quantile_z(tail):.4f} cv) must stay positive for a stiffness and for the "
            "log-normal's logarithm (eq. 18); the paper uses cv = 0.2")


def _normal_quantiles(mean: float, cv: float, tail: float) -> tuple[float, float, float]:
    """(sigma, q_low, q_high) of N(mean, (cv mean)^2); eq. 19: sigma = CV mu."""
    sigma = cv * mean
    z = quantile_z(tail)
    return sigma, mean - z * sigma, mean + z * sigma


def make_marginal(kind: str, mean: float, cv: float, tail: float = TAIL) -> Marginal:
    """One of the eq.-18 marginals: same `tail` and 1 - `tail` quantiles as N(mean, (cv mean)^2).

    uniform: low + tail (high - low) = q_low and low + (1 - tail)(high - low) = q_high, so the
    half-width is z sigma / (1 - 2 tail) around the mean.
    log-normal: ln q = mu_ln +- z sigma_ln, so sigma_ln = (ln q_high - ln q_low)/(2 z) and
    mu_ln = (ln q_high + ln q_low)/2.
    """
    name = _KIND_ALIASES.get(str(kind).lower())
    if name is None:
        raise VtcdError(f"unknown marginal kind {kind!r}: use 'uniform', 'normal' or "
                        "'lognormal' (eq. 18), or marginal_from_scipy(name, **params)")
    _check_mean_cv(mean, cv, tail)
    sigma, q_lo, q_hi = _normal_quantiles(mean, cv, tail)
    z = quantile_z(tail)
    pct = f"{100 * tail:g} %/{100 * (1 - tail):g} %"
    if name == "normal":
        params = {"mu": mean, "sigma": sigma}
        dist = stats.norm(loc=mean, scale=sigma)
        text = f"normal N(mu={mean:.6g}, sigma={sigma:.6g}) (CV {cv:g}, eq. 19)"
    elif name == "uniform":
        half = z * sigma / (1.0 - 2.0 * tail)
        params = {"low": mean - half, "high": mean + half}
        dist = stats.uniform(loc=mean - half, scale=2.0 * half)
        text = (f"uniform U({mean - half:.6g}, {mean + half:.6g}) with the {pct} quantiles of "
                f"N({mean:.6g}, {sigma:.6g}) (eq. 18)")
    else:
        s_ln = (math.log(q_hi) - math.log(q_lo)) / (2.0 * z)
        mu_ln = 0.5 * (math.log(q_hi) + math.log(q_lo))
        params = {"mu": mu_ln, "sigma": s_ln}
        dist = stats.lognorm(s=s_ln, scale=math.exp(mu_ln))
        text = (f"log-normal, ln X ~ N(mu={mu_ln:.6g}, sigma={s_ln:.6g}), with the {pct} "
                f"quantiles of N({mean:.6g}, {sigma:.6g}) (eq. 18)")
    return Marginal(name, dist, params, text)


def marginals(mean: float, cv: float, tail: float = TAIL) -> dict[str, Marginal]:
    """The three eq.-18 marginals keyed "uniform", "normal", "lognormal"."""
    return {k: make_marginal(k, mean, cv, tail) for k in ("uniform", "normal", "lognormal")}


def marginal_from_scipy(name: str, **params) -> Marginal:
    """Any continuous ``scipy.stats`` distribution by name: ``("gamma", a=25, scale=1.6e6)``."""
    dist_type = getattr(stats, str(name), None)
    if not isinstance(dist_type, stats.rv_continuous):
        raise VtcdError(f"{name!r} is not a continuous scipy.stats distribution: use a name such "
                        "as 'gamma', 'weibull_min', 'lognorm', 'truncnorm'")
    try:
        dist = dist_type(**params)
        probe = dist.ppf([TAIL, 0.5, 1 - TAIL])
    except TypeError as exc:
        raise VtcdError(f"bad parameters {params} for scipy.stats.{name}: {exc}") from None
    if not np.all(np.isfinite(probe)):
        raise VtcdError(f"scipy.stats.{name}({params}) is not a valid distribution (its quantiles "
                        "are not finite): check the shape, loc and scale parameters")
    args = ", ".join(f"{k}={v:.6g}" for k, v in params.items())
    kind = "normal" if name == "norm" else name
    if kind == "normal":
        params = {"mu": float(dist.mean()), "sigma": float(dist.std())}
    return Marginal(kind, dist, dict(params), f"scipy.stats.{name}({args})")
