"""The irregularity between its grid points as the coupled equations read it (NumPy reference
and compiled step): samples kept, quadratics exact, a slope that is continuous and is the
derivative of the value."""

import numpy as np
import pytest

from vtcd.coupled.kernels import _irr
from vtcd.coupled.system import RailIrregularity

X0, DX, N = 2.0, 0.1, 40


def numpy_at(z, x):
    """(value, slope) of rail 0 at the points x from ``RailIrregularity.at``."""
    irr = RailIrregularity(X0, DX, np.vstack([z, -z]), np.vstack([2 * z, z]))
    value, _, slope, _ = irr.at(np.asarray(x, dtype=float))
    return value[0], slope[0]


def compiled_at(z, x):
    """(value, slope) of rail 0 at the points x from the compiled step's ``_irr``."""
    arr = np.ascontiguousarray(np.vstack([z, -z]))
    pairs = [_irr(X0, DX, arr, 0, float(xi)) for xi in np.ravel(x)]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


EVALUATORS = pytest.mark.parametrize("at", [numpy_at, compiled_at], ids=["numpy", "compiled"])


def samples(seed=5):
    return 1e-3 * np.random.default_rng(seed).standard_normal(N)


@EVALUATORS
def test_the_samples_are_kept_and_a_quadratic_is_exact(at):
    z = samples()
    xg = X0 + DX * np.arange(N)
    value, _ = at(z, xg)
    np.testing.assert_allclose(value, z, rtol=0, atol=1e-17)
    # r(x) = a + b u + c u^2 (u = x - X0): central differences are exact on a quadratic, so
    # is the interpolant away from the end cells
    a, b, c = 1e-3, -2e-3, 4e-3
    u = DX * np.arange(N)
    xq = X0 + np.linspace(DX, (N - 2) * DX, 397)
    value, slope = at(a + b * u + c * u * u, xq)
    uq = xq - X0
    np.testing.assert_allclose(value, a + b * uq + c * uq * uq, rtol=0, atol=1e-15)
    np.testing.assert_allclose(slope, b + 2 * c * uq, rtol=0, atol=1e-13)


@EVALUATORS
def test_the_slope_is_continuous_across_the_points(at):
    """The slope just below and just above each point (1e-9 m apart): the same to the
    interpolant's curvature times the gap, not a jump of a cell's slope to the next."""
    z = samples()
    xk = X0 + DX * np.arange(1, N - 1)
    eps = 1e-9
    _, below = at(z, xk - eps)
    _, above = at(z, xk + eps)
    rms_slope = np.sqrt(np.mean((np.diff(z) / DX) ** 2))
    # the interpolant's curvature is below 20 max|z| / DX^2 on a cell; 2 eps of it
    bound = 2 * eps * 24 * np.abs(z).max() / DX**2
    assert bound < 1e-6 * rms_slope
    assert np.abs(above - below).max() < bound


@EVALUATORS
def test_the_slope_is_the_derivative_of_the_value(at):
    z = samples()
    xq = X0 + np.linspace(0.013, (N - 1) * DX - 0.013, 501)
    h = 1e-6
    v_plus, _ = at(z, xq + h)
    v_minus, _ = at(z, xq - h)
    _, slope = at(z, xq)
    scale = np.abs(slope).max()
    np.testing.assert_allclose((v_plus - v_minus) / (2 * h), slope, rtol=0, atol=1e-6 * scale)


@EVALUATORS
def test_beyond_the_grid_the_end_values_hold(at):
    z = samples()
    value, slope = at(z, [X0 - 0.5, X0 + N * DX + 3.0])
    np.testing.assert_allclose(value, [z[0], z[-1]], rtol=0, atol=1e-18)
    np.testing.assert_allclose(slope, [(z[1] - z[0]) / DX, (z[-1] - z[-2]) / DX], rtol=1e-12)


def test_numpy_and_compiled_interpolants_agree():
    z = samples(7)
    xq = X0 + np.linspace(-0.2, N * DX + 0.2, 1003)
    for a, b in zip(numpy_at(z, xq), compiled_at(z, xq)):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-18)
