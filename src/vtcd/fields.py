"""Random fields of track parameters along the line (paper Sections 3 and 4.1).

Three pieces, each a plain-array function or a small immutable object:

* **Marginals** (eq. 18, eq. 19): from the normal's mean M and coefficient of variation CV, a
  uniform, a normal and a log-normal distribution with the same 1 % and 99 % quantiles, as
  frozen ``scipy.stats`` distributions (:func:`marginals`, :func:`make_marginal`); any other
  continuous ``scipy.stats`` distribution by name (:func:`marginal_from_scipy`).
* **Correlation along the line** (eq. 13): a Gaussian copula. The target correlation of the
  *parameter values* falls linearly, either as the triangular model rho(d) = max(0, 1 - d/L_c)
  with a correlation length L_c in metres (:class:`Triangular`) or as the paper's N-scaled form
  rho(g, h) = R1 - |g - h| (R1 - R0) / N (:class:`PaperLinear`). The Gaussian-space correlation
  that yields this target after the marginal transform is found by the Nataf transformation
  (:class:`Nataf`). Long lines are generated without an N x N factorisation: an exact
  moving-average construction where it applies, else exact circulant embedding; the dense
  Cholesky factor is kept for checks (:class:`RandomField`).
* **Algorithm 1** (acceptance-rejection from a tabulated PDF), literally as the paper states it,
  and the exact inverse-CDF sampler of the same tabulated PDF.

Reproducibility: sample ``i`` of an ensemble draws only from the generator
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))`` (:func:`sample_rngs`), which is
what ``SeedSequence(seed).spawn(n)[i]`` gives, so a sample is the same whatever the batching.

SI units throughout (a stiffness in N/m, a spacing or correlation length in m).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import fft as sfft
from scipy import interpolate, linalg, optimize, special, stats

from vtcd.errors import VtcdError

TAIL = 0.01  # eq. 18: the 1 % and 99 % quantiles are matched
DENSE_LIMIT = 4000  # largest line (points) for which a dense Cholesky factor is allowed
_EIG_RTOL = 1e-9  # circulant eigenvalues above -_EIG_RTOL * max are rounding, clipped to 0

__all__ = [
    "Marginal", "marginals", "make_marginal", "marginal_from_scipy", "quantile_z", "cv_limit",
    "Independent", "Triangular", "PaperLinear", "CustomCorrelation", "Nataf", "RandomField",
    "sample_rngs", "sample_cross_correlated", "field_from_spec", "draw_by_sample",
    "acceptance_rejection_paper", "inverse_cdf_sample", "tabulated_cdf", "tabulated_ppf",
    "paper_algorithm_density",
]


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


# --------------------------------------------------------------------------------------------
# Correlation models along the line (eq. 13). Each gives the target correlation of the parameter
# values at integer lags k (points k * spacing apart) and the lag after which it is constant.
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Independent:
    """Independent points (correlation_length = 0)."""

    def lag_correlation(self, lags, spacing: float, n_points: int):
        return np.where(np.asarray(lags) == 0, 1.0, 0.0)

    def constant_after(self, spacing: float, n_points: int) -> int:
        return 1

    tail_value = 0.0


@dataclass(frozen=True)
class Triangular:
    """rho(d) = max(0, 1 - d / length), length in m: the linear fall of eq. 13 to R0 = 0.

    It is the autocorrelation of a moving average of white noise over a window `length`.
    """

    length: float

    def __post_init__(self):
        if not (np.isfinite(self.length) and self.length > 0):
            raise VtcdError(f"correlation_length={self.length!r} m must be > 0 (use 0.0 or "
                            "Independent() for independent points)")

    def lag_correlation(self, lags, spacing: float, n_points: int):
        d = np.abs(np.asarray(lags, dtype=float)) * spacing
        return np.maximum(0.0, 1.0 - d / self.length)

    def constant_after(self, spacing: float, n_points: int) -> int:
        return max(1, math.ceil(self.length / spacing - 1e-12))

    tail_value = 0.0


@dataclass(frozen=True)
class PaperLinear:
    """Eq. 13: rho(g, h) = R1 - |g - h| (R1 - R0) / N between points g != h; rho(g, g) = 1.

    N defaults to the number of points generated (the paper's N); for |g - h| > N the
    correlation stays at its minimum R0. For R0 >= 0 this is the sum of a common random component
    (variance R0), a moving average over N points (variance R1 - R0) and white noise
    (variance 1 - R1, the nugget when R1 < 1).
    """

    r0: float
    r1: float
    n: int | None = None

    def __post_init__(self):
        if not (-1.0 <= self.r0 <= self.r1 <= 1.0):
            raise VtcdError(f"eq. 13 needs -1 <= r0 <= r1 <= 1 (r0 is the minimum and r1 the "
                            f"maximum correlation); got r0={self.r0}, r1={self.r1}")
        if self.n is not None and self.n < 1:
            raise VtcdError(f"eq. 13's N must be a positive number of points, got {self.n}")

    def n_ref(self, n_points: int) -> int:
        return int(self.n if self.n is not None else n_points)

    def lag_correlation(self, lags, spacing: float, n_points: int):
        k = np.abs(np.asarray(lags, dtype=float))
        n = self.n_ref(n_points)
        rho = self.r0 + (self.r1 - self.r0) * np.maximum(0.0, 1.0 - k / n)  # eq. 13
        return np.where(k == 0, 1.0, rho)

    def constant_after(self, spacing: float, n_points: int) -> int:
        return self.n_ref(n_points)

    @property
    def tail_value(self) -> float:
        return self.r0


@dataclass(frozen=True)
class CustomCorrelation:
    """A user correlation function rho(d) of the distance d in m (rho(0) must be 1)."""

    function: Callable
    support: float | None = None  # m beyond which rho is 0 (None: unknown)

    def lag_correlation(self, lags, spacing: float, n_points: int):
        d = np.abs(np.asarray(lags, dtype=float)) * spacing
        rho = np.asarray(self.function(d), dtype=float)
        return np.where(d == 0, 1.0, rho)

    def constant_after(self, spacing: float, n_points: int) -> int:
        if self.support is None:
            return n_points
        return int(math.floor(self.support / spacing + 1e-12)) + 1

    tail_value = 0.0


# --------------------------------------------------------------------------------------------
# Nataf transformation
# --------------------------------------------------------------------------------------------


class Nataf:
    """Gaussian-space correlation rho_z that gives a target rho_x after the marginal transforms.

    rho_x(rho_z) = E[(T_a(Z1) - m_a)(T_b(Z2) - m_b)] / (s_a s_b), with (Z1, Z2) standard normal of
    correlation rho_z and T = F^-1 o Phi, by 2-D Gauss-Hermite quadrature (moments taken from
    the same quadrature, so rho_x(1) = 1 for a = b). The inverse is tabulated: rho_x on a grid of
    rho_z in [-1, 1], inverted by monotone (PCHIP) interpolation; :meth:`gaussian_correlation`
    with ``exact=True`` solves each value with a root finder (brentq) instead.
    """

    def __init__(self, marginal_a: Marginal, marginal_b: Marginal | None = None,
                 n_nodes: int = 64, n_table: int = 513):
        self.a = marginal_a
        self.b = marginal_a if marginal_b is None else marginal_b
        self.identity = self.a.is_normal and self.b.is_normal
        nodes, weights = np.polynomial.hermite_e.hermegauss(n_nodes)
        self._u, self._w = nodes, weights / math.sqrt(2.0 * math.pi)
        self._ta = self._transform(self.a, nodes)
        self._tb = self._transform(self.b, nodes)
        self._ma, self._sa = self._moments(self._ta)
        self._mb, self._sb = self._moments(self._tb)
        self._table_z = np.linspace(-1.0, 1.0, n_table)
        self._table_x = None if self.identity else self.rho_x(self._table_z)
        if self._table_x is not None:
            self._inverse = interpolate.PchipInterpolator(self._table_x, self._table_z)
            self._forward = interpolate.PchipInterpolator(self._table_z, self._table_x)

    @staticmethod
    def _transform(m: Marginal, nodes: np.ndarray) -> Callable:
        """T = F^-1 o Phi; a cubic spline on a fine z grid for marginals without a closed form
        (the quadrature evaluates T some 10^6 times; scipy's ppf would take seconds)."""
        if m.kind in ("normal", "lognormal", "uniform"):
            return m.from_gaussian
        zmax = float(np.abs(nodes).max()) + 1e-9
        z = np.linspace(-zmax, zmax, 4001)
        return interpolate.CubicSpline(z, m.from_gaussian(z))

    def _moments(self, transform: Callable) -> tuple[float, float]:
        t = transform(self._u)
        mean = float(self._w @ t)
        return mean, float(math.sqrt(self._w @ (t - mean) ** 2))

    def rho_x(self, rho_z):
        """Correlation after the transform for Gaussian correlation(s) rho_z (Gauss-Hermite)."""
        rz = np.atleast_1d(np.asarray(rho_z, dtype=float))
        if self.identity:
            return rz.copy()
        u, w = self._u, self._w
        ta = (self._ta(u) - self._ma) / self._sa  # (n,)
        out = np.empty(rz.size)
        for lo in range(0, rz.size, 128):  # chunks keep the (r, n, n) node array small
            r = rz[lo:lo + 128]
            z2 = r[:, None, None] * u[:, None] + np.sqrt(1.0 - r**2)[:, None, None] * u[None, :]
            tb = (self._tb(z2) - self._mb) / self._sb  # (r, n, n)
            out[lo:lo + 128] = np.einsum("i,j,i,rij->r", w, w, ta, tb)
        return out.reshape(rz.shape)

    def rho_x_table(self, rho_z):
        """rho_x(rho_z) interpolated (PCHIP) from the quadrature table: fast, ~1e-7 accurate."""
        rz = np.asarray(rho_z, dtype=float)
        if self.identity:
            return rz.copy()
        return self._forward(np.clip(rz, -1.0, 1.0))

    @property
    def bounds(self) -> tuple[float, float]:
        """Smallest and largest reachable target correlation (rho_z = -1 and +1)."""
        if self.identity:
            return -1.0, 1.0
        return float(self._table_x[0]), float(self._table_x[-1])

    def gaussian_correlation(self, rho_x, exact: bool = False):
        """rho_z for target correlation(s) rho_x; a one-line error if one is not reachable."""
        rx = np.asarray(rho_x, dtype=float)
        if self.identity:
            return rx.copy()
        lo, hi = self.bounds
        bad = (rx < lo - 1e-9) | (rx > hi + 1e-9)
        if np.any(bad):
            raise VtcdError(
                f"target correlation {float(rx[bad].flat[0]):.4g} is not reachable with the "
                f"{self.a.kind} and {self.b.kind} marginals: it must lie in [{lo:.4f}, {hi:.4f}]"
                " (Nataf bounds)")
        rx = np.clip(rx, lo, hi)
        out = self._inverse(rx)
        if exact:
            flat = [self._solve(v) for v in np.ravel(rx)]
            out = np.reshape(flat, rx.shape)
        out = np.where(rx == 0.0, 0.0, out)  # rho_x = 0 <=> rho_z = 0 (independent)
        return np.clip(out, -1.0, 1.0)

    def _solve(self, target: float) -> float:
        lo, hi = self.bounds
        if target >= hi:
            return 1.0
        if target <= lo:
            return -1.0
        return optimize.brentq(lambda r: self.rho_x(r)[0] - target, -1.0, 1.0, xtol=1e-13)


# --------------------------------------------------------------------------------------------
# Gaussian generators: linear maps from white noise (length n_noise) to a correlated line (n)
# --------------------------------------------------------------------------------------------


@dataclass
class _Generator:
    """Y = apply(E): rows of E are white noise of length n_noise, rows of Y the Gaussian lines."""

    method: str
    n_points: int
    n_noise: int
    parts: dict = field(default_factory=dict)
    correlation_error: float = 0.0  # max |achieved - target| correlation of the values

    def apply(self, noise: np.ndarray) -> np.ndarray:
        noise = np.atleast_2d(noise)
        n = self.n_points
        if self.method == "independent":
            return noise[:, :n].copy()
        if self.method == "moving_average":
            return self._moving_average(noise)
        if self.method == "circulant":
            m = self.parts["size"]
            spec = sfft.rfft(noise, axis=1) * self.parts["sqrt_eig"]
            return sfft.irfft(spec, n=m, axis=1)[:, :n]
        return noise @ self.parts["chol"].T  # dense Cholesky, lower factor

    def _moving_average(self, noise: np.ndarray) -> np.ndarray:
        n, w = self.n_points, self.parts["window"]
        c_common, c_ma, c_white = self.parts["weights"]
        y = np.zeros((noise.shape[0], n))
        pos = 0
        if c_common:
            y += c_common * noise[:, :1]
            pos = 1
        if c_ma:
            e = noise[:, pos:pos + n + w - 1]
            csum = np.concatenate([np.zeros((e.shape[0], 1)), np.cumsum(e, axis=1)], axis=1)
            y += c_ma * (csum[:, w:w + n] - csum[:, :n]) / math.sqrt(w)
            pos += n + w - 1
        if c_white:
            y += c_white * noise[:, pos:pos + n]
        return y

    def covariance(self) -> np.ndarray:
        """The exact covariance B^T B of the lines this linear map produces (for checks)."""
        b = self.apply(np.eye(self.n_noise))
        return b.T @ b


def _not_pd_error(what: str, value: float, scale: float) -> VtcdError:
    return VtcdError(
        f"the Gaussian correlation {what} is not positive definite (smallest eigenvalue "
        f"{value:.3g} of {scale:.3g}): the target is not a valid correlation on this grid; use "
        "the triangular model or eq. 13 with 0 <= r0 <= r1 <= 1")


def _dense_generator(rho: np.ndarray, what: str) -> _Generator:
    n = rho.size
    if n > DENSE_LIMIT:
        raise VtcdError(f"a dense Cholesky factor of {n} points is too large (limit "
                        f"{DENSE_LIMIT}); use method='auto' (moving average / circulant embedding)")
    cov = linalg.toeplitz(rho)
    try:
        chol = linalg.cholesky(cov + 1e-12 * np.eye(n), lower=True)
    except linalg.LinAlgError:
        eig = linalg.eigvalsh(cov)
        raise _not_pd_error(what, eig[0], eig[-1]) from None
    return _Generator("cholesky", n, n, {"chol": chol})


def _embedding_lags(n: int, m_const: int) -> np.ndarray:
    """Lags of the first row of a circulant whose leading n x n block is the Toeplitz matrix.

    With the correlation constant beyond lag m_const, a size M >= n + m_const suffices (and
    M > 2 m_const). The circulant's eigenvalues, rfft of this row, are then samples of the
    correlation sequence's spectral density: all >= 0 exactly when the correlation is valid on
    an unbounded line.
    """
    size = sfft.next_fast_len(max(n + m_const, 2 * m_const + 2, 2), real=True)
    return np.minimum(np.arange(size), size - np.arange(size))


def _circulant(n: int, eig: np.ndarray, size: int, error: float = 0.0) -> _Generator:
    # C^(1/2) e = irfft(sqrt(lambda) rfft(e)) for the symmetric circulant C of eigenvalues lambda
    return _Generator("circulant", n, size, {"size": size, "sqrt_eig": np.sqrt(eig)}, error)


# --------------------------------------------------------------------------------------------
# Random fields
# --------------------------------------------------------------------------------------------


def sample_rngs(seed, indices: Iterable[int]) -> list[np.random.Generator]:
    """The generator of each sample index: default_rng(SeedSequence(seed, spawn_key=(i,))).

    Equal to ``SeedSequence(seed).spawn(n)[i]``, so sample i does not depend on the batching.
    `seed` may be an int or a SeedSequence (its spawn key is extended).
    """
    if isinstance(seed, np.random.SeedSequence):
        entropy, key = seed.entropy, tuple(seed.spawn_key)
    elif seed is None or isinstance(seed, (int, np.integer)):
        entropy, key = (None if seed is None else int(seed)), ()
        if entropy is None:
            entropy = np.random.SeedSequence().entropy
    else:
        raise VtcdError(f"seed must be an int or a numpy SeedSequence, got {type(seed).__name__}")
    return [np.random.default_rng(np.random.SeedSequence(entropy, spawn_key=key + (int(i),)))
            for i in indices]


def draw_by_sample(fields: Mapping[str, RandomField], n_points: Mapping[str, int], seed,
                   sample_indices: Iterable[int]) -> dict[str, np.ndarray]:
    """The fields of the given samples: ``{key: array (len(sample_indices), n_points[key])}``.

    Sample i draws only from its own generator ``sample_rngs(seed, [i])``, key after key in
    the mapping's order, so its values do not depend on which other samples are drawn with
    it (the batching, the worker, an interruption and resume)."""
    idx = [int(i) for i in sample_indices]
    out = {k: np.empty((len(idx), int(n_points[k]))) for k in fields}
    for j, i in enumerate(idx):
        rng = sample_rngs(seed, [i])
        for key, fld in fields.items():
            out[key][j] = fld.sample(int(n_points[key]), rng=rng, n_samples=1)[0]
    return out


def _resolve_rngs(rng, n_samples: int, start: int) -> list[np.random.Generator]:
    if isinstance(rng, np.random.Generator):
        return [rng] * n_samples
    if isinstance(rng, Sequence) and rng and isinstance(rng[0], np.random.Generator):
        if len(rng) != n_samples:
            raise VtcdError(f"got {len(rng)} generators for n_samples={n_samples}: give one each")
        return list(rng)
    return sample_rngs(rng, range(start, start + n_samples))


class RandomField:
    """A random field of one track parameter at equally spaced points (eq. 13 + eq. 18).

    Parameters
    ----------
    marginal : the distribution of the values at each point (:func:`make_marginal`, ...).
    correlation : a correlation model (:class:`Triangular`, :class:`PaperLinear`, ...), or give
        ``correlation_length`` in m (0 = independent points), or ``r0`` and ``r1`` (and ``n``)
        for the paper's eq. 13 form. The model is the target correlation of the *values*; the
        Gaussian copula correlation is corrected by the Nataf transformation.
    spacing : distance between points in m (e.g. the rail-pad spacing).
    method : "auto" (moving average when exact, else circulant embedding, else dense for short
        lines), "moving_average", "circulant" or "cholesky" (dense, for checks).
    clip_tolerance : largest accepted error in the values' correlation when the Nataf-corrected
        Gaussian correlation has to be made positive definite (see :meth:`_circulant`).
    """

    METHODS = ("auto", "moving_average", "circulant", "cholesky")

    def __init__(self, marginal: Marginal, correlation=None, *, correlation_length=None,
                 r0=None, r1=None, n=None, spacing: float = 1.0, method: str = "auto",
                 clip_tolerance: float = 0.02):
        self.marginal = marginal
        self.correlation = _pick_correlation(correlation, correlation_length, r0, r1, n)
        if not (np.isfinite(spacing) and spacing > 0):
            raise VtcdError(f"spacing={spacing!r} m must be > 0 (e.g. the pad spacing 0.63 m)")
        if method not in self.METHODS:
            raise VtcdError(f"method={method!r}: use one of {', '.join(self.METHODS)}")
        self.spacing = float(spacing)
        self.method = method
        self.clip_tolerance = float(clip_tolerance)
        self._nataf: Nataf | None = None
        self._cache: dict[int, _Generator] = {}

    @property
    def nataf(self) -> Nataf:
        """The Nataf transformation of this field's marginal (built on first use)."""
        if self._nataf is None:
            self._nataf = Nataf(self.marginal)
        return self._nataf

    def target_correlation(self, n_points: int, lags=None) -> np.ndarray:
        """Target correlation of the values at lags 0..n_points-1 (or the given lags)."""
        lags = np.arange(n_points) if lags is None else lags
        return self.correlation.lag_correlation(lags, self.spacing, n_points)

    def gaussian_correlation(self, n_points: int, lags=None) -> np.ndarray:
        """Nataf-corrected correlation of the underlying Gaussian field at the lags."""
        rho_x = self.target_correlation(n_points, lags)
        rho_z = self.nataf.gaussian_correlation(rho_x)
        return np.where(np.asarray(rho_x) == 1.0, 1.0, rho_z)

    def generator(self, n_points: int) -> _Generator:
        """The (cached) linear map from white noise to Gaussian lines of n_points."""
        if n_points < 1:
            raise VtcdError(f"n_points={n_points} must be >= 1")
        if n_points not in self._cache:
            self._cache[n_points] = self._build(int(n_points))
        return self._cache[n_points]

    def _build(self, n: int) -> _Generator:
        corr = self.correlation
        m_const = corr.constant_after(self.spacing, n)
        if isinstance(corr, Independent) or (m_const <= 1 and corr.tail_value == 0):
            return _Generator("independent", n, n)
        method = self.method
        what = f"({type(corr).__name__}, {self.marginal.kind} marginal)"
        if method in ("auto", "moving_average"):
            gen = self._moving_average(n)
            if gen is not None:
                return gen
            if method == "moving_average":
                raise VtcdError("the moving-average construction is exact only for a normal "
                                "marginal with a triangular correlation whose length is a whole "
                                "number of spacings, or eq. 13 with r0 >= 0; use method='auto'")
        if method == "cholesky":
            return _dense_generator(self.gaussian_correlation(n), what)
        return self._circulant(n, m_const, what)

    def _circulant(self, n: int, m_const: int, what: str) -> _Generator:
        """Circulant embedding: exact when the Gaussian correlation's spectrum is >= 0.

        When the target is valid but its Nataf-corrected Gaussian correlation is not (the
        triangular model with a whole number of spacings has spectral zeros that the correction
        pushes below 0), the negative eigenvalues are set to 0 and the variance renormalised:
        the nearest valid Gaussian correlation in this spectral sense. The resulting error in the
        values' correlation is kept as ``correlation_error`` (about 0.003 for the eq.-18 uniform)
        and must stay below ``clip_tolerance``.
        """
        lags = _embedding_lags(n, m_const)
        size = lags.size
        rho_x = self.target_correlation(n, lags)
        rho_z = np.where(rho_x == 1.0, 1.0, self.nataf.gaussian_correlation(rho_x))
        eig = sfft.rfft(rho_z).real
        if eig.min() >= -_EIG_RTOL * eig.max():
            return _circulant(n, np.maximum(eig, 0.0), size)
        eig_x = sfft.rfft(rho_x).real
        if eig_x.min() < -_EIG_RTOL * eig_x.max():  # the target itself is not valid
            if n <= DENSE_LIMIT:  # ... on an unbounded line; a short line may still be PD
                return _dense_generator(self.gaussian_correlation(n), what)
            raise VtcdError(f"the target correlation {what} is not positive definite on a line "
                            f"of {n} points (negative spectral density {eig_x.min():.3g}): use the"
                            " triangular model or eq. 13 with 0 <= r0 <= r1 <= 1")
        eig = np.maximum(eig, 0.0)
        row = sfft.irfft(eig, n=size)
        eig, row = eig / row[0], row / row[0]
        error = float(np.max(np.abs(self.nataf.rho_x_table(row[:n]) - rho_x[:n])))
        if error > self.clip_tolerance:
            raise VtcdError(f"the Gaussian correlation {what} is not positive definite and the "
                            f"nearest valid one misses the target by {error:.3g} > clip_tolerance"
                            f"={self.clip_tolerance}: choose another correlation length or "
                            "marginal, or raise clip_tolerance")
        return _circulant(n, eig, size, error)

    def _moving_average(self, n: int) -> _Generator | None:
        """Exact sums of a common component, a moving average and white noise, if they apply."""
        if not self.nataf.identity:
            return None
        corr = self.correlation
        if isinstance(corr, Triangular):
            w = corr.length / self.spacing
            if abs(w - round(w)) > 1e-9 * max(1.0, w):
                return None
            w = int(round(w))
            return _Generator("moving_average", n, n + w - 1,
                              {"window": w, "weights": (0.0, 1.0, 0.0)})
        if isinstance(corr, PaperLinear) and corr.r0 >= 0:
            w = corr.n_ref(n)
            weights = tuple(math.sqrt(max(v, 0.0)) for v in
                            (corr.r0, corr.r1 - corr.r0, 1.0 - corr.r1))
            n_noise = int(weights[0] > 0) + (n + w - 1) * int(weights[1] > 0) + \
                n * int(weights[2] > 0)
            return _Generator("moving_average", n, n_noise, {"window": w, "weights": weights})
        return None

    def sample_gaussian(self, n_points: int, rng=None, n_samples: int = 1,
                        start: int = 0) -> np.ndarray:
        """Standard Gaussian lines (n_samples, n_points) with the Nataf-corrected correlation."""
        gen = self.generator(n_points)
        rngs = _resolve_rngs(rng, n_samples, start)
        noise = np.stack([r.standard_normal(gen.n_noise) for r in rngs])
        return gen.apply(noise)

    def sample(self, n_points: int, rng=None, n_samples: int = 1, start: int = 0) -> np.ndarray:
        """Fields of shape (n_samples, n_points), in the marginal's units (e.g. N/m).

        rng: an int seed or SeedSequence (sample j uses the generator of index start + j, see
        :func:`sample_rngs`, so results do not depend on batching), a list of Generators (one
        per sample), or one Generator used for all samples in turn.
        """
        return self.marginal.from_gaussian(self.sample_gaussian(n_points, rng, n_samples, start))

    def __repr__(self) -> str:
        return (f"RandomField({self.marginal.description}; {self.correlation}; "
                f"spacing={self.spacing} m)")


def _pick_correlation(correlation, length, r0, r1, n):
    given = [correlation is not None, length is not None, r0 is not None or r1 is not None]
    if sum(given) > 1:
        raise VtcdError("give one of correlation, correlation_length or (r0, r1), not several")
    if correlation is not None:
        return correlation
    if r0 is not None or r1 is not None:
        if r0 is None or r1 is None:
            raise VtcdError("eq. 13 needs both r0 (minimum) and r1 (maximum correlation)")
        return PaperLinear(float(r0), float(r1), n)
    if length is None or length == 0:
        return Independent()
    if length < 0:
        raise VtcdError(f"correlation_length={length} m must be >= 0 (0 = independent points)")
    return Triangular(float(length))


def sample_cross_correlated(field_a: RandomField, field_b: RandomField, rho: float,
                            n_points: int, rng=None, n_samples: int = 1, start: int = 0):
    """Two fields (e.g. pad vertical and lateral stiffness) correlated rho at the same point.

    rho is the target correlation of the *values*; the Gaussian coefficient rho_g follows from
    the bivariate Nataf transformation. Z_b = rho_g Z_a + sqrt(1 - rho_g^2) Z_b', so the point
    cross-correlation is exact; B's own correlation is rho_g^2 R_a + (1 - rho_g^2) R_b, equal to
    R_b when both fields share their Gaussian correlation (same model, e.g. both independent).
    Each sample's generator gives A's noise first, then B's. Returns (values_a, values_b).
    """
    if not -1.0 <= rho <= 1.0:
        raise VtcdError(f"cross-correlation rho={rho} must lie in [-1, 1]")
    rho_g = float(Nataf(field_a.marginal, field_b.marginal).gaussian_correlation(rho))
    rngs = _resolve_rngs(rng, n_samples, start)
    za = field_a.sample_gaussian(n_points, rngs, n_samples)
    zb = field_b.sample_gaussian(n_points, rngs, n_samples)
    zb = rho_g * za + math.sqrt(max(0.0, 1.0 - rho_g**2)) * zb
    return field_a.marginal.from_gaussian(za), field_b.marginal.from_gaussian(zb)


def field_from_spec(spec: Mapping, mean: float | None = None, spacing: float = 1.0) -> RandomField:
    """A field from a run-configuration table ``[random."pad.stiffness_z"]`` (DESIGN section 6).

    Keys: distribution ("uniform", "normal", "lognormal" matched by eq. 18, or a scipy name with
    ``params``), mean (else the nominal value passed here), cv, correlation_length (m) or r0/r1
    (and n), method.
    """
    spec = dict(spec)
    dist = str(spec.get("distribution", "normal"))
    mean = spec.get("mean", mean)
    if dist.lower() in _KIND_ALIASES:
        if mean is None or "cv" not in spec:
            raise VtcdError(f"distribution {dist!r} needs mean and cv (eq. 18, 19)")
        marg = make_marginal(dist, float(mean), float(spec["cv"]))
    else:
        marg = marginal_from_scipy(dist, **dict(spec.get("params", {})))
    return RandomField(marg, correlation_length=spec.get("correlation_length"),
                       r0=spec.get("r0"), r1=spec.get("r1"), n=spec.get("n"), spacing=spacing,
                       method=spec.get("method", "auto"))


# --------------------------------------------------------------------------------------------
# Algorithm 1 and the exact inverse-CDF sampler of a tabulated PDF
# --------------------------------------------------------------------------------------------


def _check_table(x, f) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(x, dtype=float)
    f = np.asarray(f, dtype=float)
    if x.ndim != 1 or x.shape != f.shape or x.size < 2:
        raise VtcdError("a tabulated PDF needs 1-D x and f of the same length (>= 2)")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(f))):
        raise VtcdError("a tabulated PDF must have finite x and f values")
    if np.any(np.diff(x) <= 0):
        raise VtcdError("x of a tabulated PDF must be strictly increasing")
    if np.any(f < 0) or not np.any(f > 0):
        raise VtcdError("f of a tabulated PDF must be >= 0 and not all zero")
    return x, f


def acceptance_rejection_paper(x, f, n: int, rng=None) -> np.ndarray:
    """Algorithm 1 of the paper, literally: n values from the tabulated PDF (x, f).

    x~ ~ U(min x, max x) and p~ ~ U(min f, max f); x~ is kept when p~ <= interp(x, f, x~).
    Because p~ starts at min f and not at 0, the values follow (f - min f) / integral, not f:
    where min f > 0 the tails are cut (density 0 where f = min f) and the shape is distorted;
    only when min f = 0 is this the tabulated PDF (see :func:`paper_algorithm_density`).
    Vectorised in rounds of proposals, which has the same distribution as the paper's loop.
    """
    x, f = _check_table(x, f)
    rng = np.random.default_rng(rng)
    x1, x2, p1, p2 = x[0], x[-1], f.min(), f.max()
    accept_rate = max(np.trapezoid(f - p1, x) / ((x2 - x1) * max(p2 - p1, 1e-300)), 1e-3)
    out, filled = np.empty(n), 0
    while filled < n:
        m = min(int(1.2 * (n - filled) / min(accept_rate, 1.0)) + 16, 2_000_000)
        xt = rng.uniform(x1, x2, m)
        pt = rng.uniform(p1, p2, m)
        keep = xt[pt <= np.interp(xt, x, f)][: n - filled]  # the while-loop test of Algorithm 1
        out[filled:filled + keep.size] = keep
        filled += keep.size
    return out


def paper_algorithm_density(x, f) -> np.ndarray:
    """The PDF that Algorithm 1 actually samples on the table: (f - min f) / its integral."""
    x, f = _check_table(x, f)
    g = f - f.min()
    area = np.trapezoid(g, x)
    if area <= 0:  # constant f: Algorithm 1 accepts every proposal, a uniform on [min x, max x]
        return np.full_like(f, 1.0 / (x[-1] - x[0]))
    return g / area


def tabulated_cdf(x, f, values) -> np.ndarray:
    """CDF of the PDF that linearly interpolates (x, f) (normalised on [min x, max x])."""
    x, f = _check_table(x, f)
    dx = np.diff(x)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (f[:-1] + f[1:]) * dx)])
    v = np.clip(np.asarray(values, dtype=float), x[0], x[-1])
    i = np.clip(np.searchsorted(x, v, side="right") - 1, 0, x.size - 2)
    t = v - x[i]
    slope = (f[i + 1] - f[i]) / dx[i]
    return (cum[i] + f[i] * t + 0.5 * slope * t**2) / cum[-1]


def tabulated_ppf(x, f, q) -> np.ndarray:
    """Exact inverse CDF of the linearly interpolated PDF (x, f): a quadratic in each segment."""
    x, f = _check_table(x, f)
    dx = np.diff(x)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (f[:-1] + f[1:]) * dx)])
    target = np.asarray(q, dtype=float) * cum[-1]
    i = np.clip(np.searchsorted(cum, target, side="right") - 1, 0, x.size - 2)
    r = np.maximum(target - cum[i], 0.0)
    fi, slope = f[i], (f[i + 1] - f[i]) / dx[i]
    root = np.sqrt(np.maximum(fi**2 + 2.0 * slope * r, 0.0))
    denom = fi + root
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(denom > 0, 2.0 * r / denom, 0.0)  # stable root of fi t + slope t^2/2 = r
    return x[i] + np.clip(t, 0.0, dx[i])


def inverse_cdf_sample(x, f, n: int, rng=None) -> np.ndarray:
    """n values drawn exactly from the linearly interpolated tabulated PDF by inverse CDF."""
    rng = np.random.default_rng(rng)
    return tabulated_ppf(x, f, rng.random(n))
