"""Algorithm 1 (acceptance-rejection from a tabulated PDF) and the exact inverse-CDF sampler."""

from __future__ import annotations

import numpy as np

from vtcd.errors import VtcdError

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
