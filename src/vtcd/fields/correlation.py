"""Correlation along the line (eq. 13), the Nataf transformation, and the linear maps from
white noise to a correlated Gaussian line."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy import fft as sfft
from scipy import interpolate, linalg, optimize

from vtcd.errors import VtcdError
from vtcd.fields.marginals import Marginal

DENSE_LIMIT = 4000  # largest line (points) for which a dense Cholesky factor is allowed
_EIG_RTOL = 1e-9  # circulant eigenvalues above -_EIG_RTOL * max are rounding, clipped to 0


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
