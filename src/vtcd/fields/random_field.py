"""Random fields of a track value along the line, their per-sample seed streams, and the
field of a run configuration's random table."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from scipy import fft as sfft

from vtcd.errors import VtcdError
from vtcd.fields.correlation import (
    _EIG_RTOL,
    DENSE_LIMIT,
    Independent,
    Nataf,
    PaperLinear,
    Triangular,
    _circulant,
    _dense_generator,
    _embedding_lags,
    _Generator,
)
from vtcd.fields.marginals import _KIND_ALIASES, Marginal, make_marginal, marginal_from_scipy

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
    """A field from a run-configuration table ``[random."pad.stiffness_z"]``
    (:class:`vtcd.config.RandomTable`).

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
