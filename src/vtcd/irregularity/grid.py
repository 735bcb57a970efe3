"""Values and slopes of an irregularity sampled on a uniform grid, between its points.

The coupled equations read an irregularity r(x) and its slope dr/dx at the wheels: the slope
times the speed is the rail's velocity under a wheel, which enters the creepages. Linear
interpolation would make that slope jump at every grid point (every 0.1 m by default), so a
creep force would jump each time a wheel crosses a point, and a wheel that lands on a point
(as every wheel does every 24 steps at 300 km/h, dt = 5e-5 s and dx = 0.1 m) would take the
slope of one cell or of the other as round-off falls. The interpolant is therefore the cubic
Hermite one with central-difference slopes at the points (the Catmull-Rom spline: Catmull &
Rom 1974, "A class of local interpolating splines", Computer Aided Geometric Design, Academic
Press, 317-326): it passes through the samples, its slope is continuous, it reproduces
quadratics exactly away from the ends, and the slope read is the derivative of the value read.
At the two end points the slopes are one-sided differences; beyond the grid the value stays at
the end point's and the slope at the end point's slope.
"""

from __future__ import annotations

import numpy as np

from vtcd.track import elements


def cell(x0: float, dx: float, n: int, x):
    """Cell k (0..n-2) and weight w in [0, 1] of x on the grid x0 + i dx (n points), clamped
    at the ends; a non-finite x reads the first point (as the compiled step's ``_grid``)."""
    t = (np.asarray(x, dtype=float) - x0) / dx
    t = np.where(np.isfinite(t), np.clip(t, 0.0, n - 1.0), 0.0)
    k = np.minimum(t.astype(np.int64), n - 2)
    return k, t - k


def point_slope(values: np.ndarray, k):
    """Slope (per grid step) at points k of samples ``values`` (..., n): the central difference
    inside, the one-sided one at either end."""
    n = values.shape[-1]
    lo, hi = np.maximum(k - 1, 0), np.minimum(k + 1, n - 1)
    return (values[..., hi] - values[..., lo]) / (hi - lo)


def hermite(z0, z1, m0, m1, w):
    """Cubic Hermite value and derivative (per unit w) on one cell from the end values z0, z1
    and end slopes m0, m1 (per unit w) at w in [0, 1]: the beam elements' shape functions
    (``vtcd.track.elements.hermite``) on a unit interval."""
    N, dN = elements.hermite(w, 1.0), elements.hermite_d1(w, 1.0)

    def combine(shape):
        return shape[..., 0] * z0 + shape[..., 1] * m0 + shape[..., 2] * z1 + shape[..., 3] * m1

    return combine(N), combine(dN)


def on_grid(values: np.ndarray, x0: float, dx: float, x):
    """Value and slope d/dx at x (any shape) of samples ``values`` (..., n) on x0 + i dx:
    arrays of shape values.shape[:-1] + x.shape (see the module docstring)."""
    values = np.asarray(values, dtype=float)
    k, w = cell(x0, dx, values.shape[-1], x)
    z0, z1 = values[..., k], values[..., k + 1]
    m0, m1 = point_slope(values, k), point_slope(values, k + 1)
    value, slope = hermite(z0, z1, m0, m1, w)
    return value, slope / dx
