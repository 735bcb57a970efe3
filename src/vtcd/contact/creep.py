"""Tangential wheel-rail contact: Kalker's linear theory, Shen-Hedrick-Elkins, Polach, FASTSIM.

Sign convention (Kalker, *Three-dimensional elastic bodies in rolling contact*, Kluwer 1990,
Ch. 1): contact frame x = rolling direction, z = contact normal pointing into the wheel,
y = z cross x. Creepages are the rigid slip of the wheel relative to the rail divided by the
rolling speed V: ``xi = (v_wheel - v_rail)_x / V``, ``eta = (...)_y / V`` (dimensionless) and
``phi = (omega_wheel - omega_rail) . n / V`` (spin, 1/m). Returned forces ``fx``, ``fy`` (N) and
the spin moment ``mz`` (N m, about n) are those the rail exerts on the wheel: they oppose the
creepage, e.g. ``fx = -G a b C11 xi`` in the linear range.

All functions broadcast their array arguments and return floats for scalar input.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.interpolate import CubicSpline

from vtcd.errors import VtcdError
from vtcd.params.materials import STEEL_POISSON_RATIO, STEEL_SHEAR_MODULUS  # noqa: F401

__all__ = [
    "kalker_coefficients",
    "kalker_linear",
    "she_saturate",
    "shen_hedrick_elkins",
    "polach",
    "fastsim",
    "fastsim_reference",
    "flexibilities",
    "creepages",
    "wheelset_creepages",
]

# ----------------------------------------------------------------------------- Kalker's table
# Kalker's creepage coefficients C11, C22, C23 for nu = 0, 0.25, 0.5: Kalker (1990), Table E.3
# (first published in Kalker 1967). Numbers as typed in the open-source CONTACT program
# (E.A.H. Vollebregt, Vtech CMCC, Apache-2.0), module m_hertz.f90, subroutine linrol, found with
# the search tool. Row g = 0.1 ... 1.0; block "a<b" has g = a/b, block "a>b" has g = b/a.
# (An older CONTACT copy reads C23(g=0.8, a<b, nu=0.25) = 1.15; 1.25 is taken here, being the
# value of the newer file and the one consistent with the neighbouring entries 1.14 and 1.36.)
_G_ROWS = np.round(np.arange(1, 11) * 0.1, 10)
# [coefficient][row][nu]: coefficient order C11, C22, C23
_TABLE_A_LT_B = np.array(
    [
        [[2.51, 3.31, 4.85], [2.59, 3.37, 4.81], [2.68, 3.44, 4.80], [2.78, 3.53, 4.82],
         [2.88, 3.62, 4.83], [2.98, 3.72, 4.91], [3.09, 3.81, 4.97], [3.19, 3.91, 5.05],
         [3.29, 4.01, 5.12], [3.40, 4.12, 5.20]],
        [[2.51, 2.52, 2.53], [2.59, 2.63, 2.66], [2.68, 2.75, 2.81], [2.78, 2.88, 2.98],
         [2.88, 3.01, 3.14], [2.98, 3.14, 3.31], [3.09, 3.28, 3.48], [3.19, 3.41, 3.65],
         [3.29, 3.54, 3.82], [3.40, 3.67, 3.98]],
        [[0.334, 0.473, 0.731], [0.483, 0.603, 0.809], [0.607, 0.715, 0.889],
         [0.720, 0.823, 0.977], [0.827, 0.929, 1.07], [0.930, 1.03, 1.18], [1.03, 1.14, 1.29],
         [1.13, 1.25, 1.40], [1.23, 1.36, 1.51], [1.33, 1.47, 1.63]],
    ]
)  # fmt: skip
_TABLE_A_GT_B = np.array(
    [
        [[10.7, 11.7, 12.9], [6.96, 7.78, 8.82], [5.57, 6.34, 7.34], [4.84, 5.57, 6.57],
         [4.37, 5.10, 6.11], [4.06, 4.78, 5.80], [3.82, 4.54, 5.58], [3.65, 4.36, 5.42],
         [3.51, 4.22, 5.30], [3.40, 4.12, 5.20]],
        [[10.7, 12.8, 16.0], [6.96, 8.14, 9.79], [5.57, 6.40, 7.51], [4.84, 5.48, 6.31],
         [4.37, 4.90, 5.56], [4.06, 4.50, 5.04], [3.82, 4.21, 4.67], [3.65, 3.99, 4.39],
         [3.51, 3.81, 4.16], [3.40, 3.67, 3.98]],
        [[12.2, 14.6, 18.0], [5.72, 6.63, 7.89], [3.79, 4.32, 5.01], [2.88, 3.24, 3.70],
         [2.35, 2.62, 2.96], [2.01, 2.23, 2.50], [1.76, 1.95, 2.18], [1.58, 1.75, 1.94],
         [1.44, 1.59, 1.77], [1.33, 1.47, 1.63]],
    ]
)  # fmt: skip
_NU_NODES = np.array([0.0, 0.25, 0.5])
# C33 (spin moment), Kalker (1990) Table E.3 at nu = 0.25, as transcribed in public railway codes
# (collected in the project's research notes on C33). Same row order as above.
_C33_025_A_LT_B = np.array([8.28, 4.27, 2.96, 2.32, 1.93, 1.68, 1.50, 1.37, 1.27, 1.19])
_C33_025_A_GT_B = np.array([0.526, 0.601, 0.674, 0.747, 0.819, 0.892, 0.965, 1.04, 1.11, 1.19])
# A published nu = 0.3 column (a public Python port of Zhai's vehicle-track program, class
# ContactMechanics, tables _Cij_table1/_Cij_table2) is the blend 0.8 C(0.25) + 0.2 C(0.5) of
# Kalker's table: its C11/C22/C23 entries reproduce that blend of the numbers above exactly. Its
# C33 entries therefore give Kalker's nu = 0.5 column as C(0.5) = 5 C(0.3) - 4 C(0.25).
_C33_030_A_LT_B = np.array([8.964, 4.548, 3.112, 2.41, 1.988, 1.716, 1.52, 1.38, 1.27, 1.184])
_C33_030_A_GT_B = np.array([0.4664, 0.549, 0.6284, 0.7074, 0.7852, 0.8638, 0.9424, 1.0228, 1.1,
                            1.184])
_C33_050_A_LT_B = 5.0 * _C33_030_A_LT_B - 4.0 * _C33_025_A_LT_B
_C33_050_A_GT_B = 5.0 * _C33_030_A_GT_B - 4.0 * _C33_025_A_GT_B
_C33_NU = np.array([0.25, 0.5])

AOB_MIN, AOB_MAX = 0.1, 10.0


def _table_nodes():
    """Nodes ln(a/b) and ln C (19 x 11: C11, C22, C23 at 3 nu each, then C33 at nu = 0.25 and
    0.5) for the spline."""
    aob = np.concatenate([_G_ROWS, 1.0 / _G_ROWS[-2::-1]])
    lt = _TABLE_A_LT_B.transpose(1, 0, 2).reshape(10, 9)  # row, (coef, nu)
    gt = _TABLE_A_GT_B.transpose(1, 0, 2).reshape(10, 9)[-2::-1]
    c33 = [np.concatenate([lt_, gt_[-2::-1]]) for lt_, gt_ in
           ((_C33_025_A_LT_B, _C33_025_A_GT_B), (_C33_050_A_LT_B, _C33_050_A_GT_B))]
    values = np.column_stack([np.vstack([lt, gt]), *c33])
    return np.log(aob), np.log(values)


# Cubic spline of ln C against ln(a/b) (smooth, positive, exact at the table nodes).
_SPLINE = CubicSpline(*_table_nodes(), axis=0)


def _lagrange_nu(nu: np.ndarray) -> np.ndarray:
    """Quadratic Lagrange weights through nu = 0, 0.25, 0.5; shape (3, ...)."""
    n0, n1, n2 = _NU_NODES
    return np.stack(
        [
            (nu - n1) * (nu - n2) / ((n0 - n1) * (n0 - n2)),
            (nu - n0) * (nu - n2) / ((n1 - n0) * (n1 - n2)),
            (nu - n0) * (nu - n1) / ((n2 - n0) * (n2 - n1)),
        ]
    )


def kalker_coefficients(a_over_b, poisson_ratio):
    """Kalker's creepage coefficients ``(c11, c22, c23, c33)`` for ellipticity ``a/b``.

    Interpolated in Kalker (1990) Table E.3: cubic spline of ln C in ln(a/b) over the table nodes
    0.1 <= a/b <= 10, and in nu on 1/C (the compliance, smoother in nu; CONTACT's linrol does
    the same): for C11, C22, C23 a quadratic through nu = 0, 0.25, 0.5; for C33, known at
    nu = 0.25 and 0.5 only, the line through them (extended below 0.25: in the slender-patch
    limit 1/C33 = 16 (1 - nu) (a/b) / pi^2 is exactly linear in nu; Kalker 1990, App. E).
    """
    aob = np.asarray(a_over_b, dtype=float)
    nu = np.asarray(poisson_ratio, dtype=float)
    outside = (aob < AOB_MIN * (1 - 1e-9)) | (aob > AOB_MAX * (1 + 1e-9))
    if not np.all(np.isfinite(aob)) or np.any(outside):
        raise VtcdError(
            f"a_over_b must be in [{AOB_MIN}, {AOB_MAX}] (Kalker's table), got {_show(aob)}"
        )
    if not np.all(np.isfinite(nu)) or np.any((nu < 0.0) | (nu > 0.5)):
        raise VtcdError(f"poisson_ratio must be in [0, 0.5], got {_show(nu)}")
    aob, nu = np.broadcast_arrays(aob, nu)
    vals = np.exp(_SPLINE(np.log(np.clip(aob, AOB_MIN, AOB_MAX))))  # (..., 10)
    w = _lagrange_nu(nu)  # (3, ...)
    out = []
    for i in range(3):
        comp = sum(w[j] / vals[..., 3 * i + j] for j in range(3))
        out.append(1.0 / comp)
    w50 = (nu - _C33_NU[0]) / (_C33_NU[1] - _C33_NU[0])
    out.append(1.0 / ((1.0 - w50) / vals[..., 9] + w50 / vals[..., 10]))
    return tuple(_out(c) for c in out)


# ----------------------------------------------------------------------------- helpers


def _show(arr) -> str:
    """Short one-line description of a value for error messages."""
    arr = np.asarray(arr, dtype=float)
    if arr.size == 1:
        return f"{arr.item():g}"
    return f"values from {np.nanmin(arr):g} to {np.nanmax(arr):g}"


def _out(x):
    x = np.asarray(x, dtype=float)
    return float(x) if x.ndim == 0 else x


def _arr(name, value, *, positive=False, nonneg=False, lo=None, hi=None):
    from vtcd.contact.normal import _as_array

    return _as_array(name, value, positive=positive, nonneg=nonneg, lo=lo, hi=hi)


def _contact_inputs(a, b, normal_force, shear_modulus, poisson_ratio, friction, xi, eta, phi):
    """Validate and broadcast the common inputs of the creep-force models."""
    args = (
        _arr("a", a, positive=True),
        _arr("b", b, positive=True),
        _arr("normal_force", normal_force, nonneg=True),
        _arr("shear_modulus", shear_modulus, positive=True),
        _arr("poisson_ratio", poisson_ratio, lo=0.0, hi=0.5),
        _arr("friction", friction, lo=1e-6, hi=1.5),
        _arr("xi", xi),
        _arr("eta", eta),
        _arr("phi", phi),
    )
    return np.broadcast_arrays(*args)


# ----------------------------------------------------------------------------- linear theory


def kalker_linear(a, b, shear_modulus, poisson_ratio, xi, eta, phi):
    """Kalker's linear creep forces ``(fx, fy, mz)`` (N, N, N m); Kalker (1967, 1990)::

        fx = -G c^2 C11 xi
        fy = -G c^2 (C22 eta + c C23 phi)
        mz = -G c^3 (-C23 eta + c C33 phi),      c = sqrt(a b)
    """
    a = _arr("a", a, positive=True)
    b = _arr("b", b, positive=True)
    g = _arr("shear_modulus", shear_modulus, positive=True)
    xi, eta, phi = (_arr(n, v) for n, v in (("xi", xi), ("eta", eta), ("phi", phi)))
    c11, c22, c23, c33 = kalker_coefficients(a / b, poisson_ratio)
    c = np.sqrt(a * b)
    fx = -g * c**2 * c11 * xi
    fy = -g * c**2 * (c22 * eta + c * c23 * phi)
    mz = -g * c**3 * (-c23 * eta + c * c33 * phi)
    return _out(fx), _out(fy), _out(mz)


def she_saturate(fx, fy, mz, normal_force, friction):
    """Shen, Hedrick & Elkins (1983) saturation of linear creep forces.

    ``F = |(fx, fy)|``, ``beta = F/(mu N)``; ``F' = mu N (beta - beta^2/3 + beta^3/27)`` for
    ``beta <= 3`` and ``mu N`` beyond; all three components are scaled by ``F'/F`` (the spin
    moment too, as in Zhai 2020 Ch. 2). Monotone, slope 1 at 0, equal to mu N at beta = 3.
    """
    fx, fy, mz = (np.asarray(v, dtype=float) for v in (fx, fy, mz))
    mun = np.asarray(friction, dtype=float) * np.asarray(normal_force, dtype=float)
    f = np.hypot(fx, fy)
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.where(mun > 0.0, f / mun, np.inf)
        ratio = np.where(beta <= 3.0, 1.0 - beta / 3.0 + beta**2 / 27.0, 1.0 / beta)
    ratio = np.where(mun > 0.0, ratio, 0.0)
    return _out(ratio * fx), _out(ratio * fy), _out(ratio * mz)


def shen_hedrick_elkins(a, b, normal_force, shear_modulus, poisson_ratio, friction, xi, eta, phi):
    """Kalker linear forces saturated by Shen, Hedrick & Elkins (1983); returns (fx, fy, mz)."""
    a, b, n, g, nu, mu, xi, eta, phi = _contact_inputs(
        a, b, normal_force, shear_modulus, poisson_ratio, friction, xi, eta, phi
    )
    fx, fy, mz = kalker_linear(a, b, g, nu, xi, eta, phi)
    return she_saturate(fx, fy, mz, n, mu)


# ----------------------------------------------------------------------------- Polach


def polach(a, b, normal_force, shear_modulus, poisson_ratio, friction, xi, eta, phi):
    """Polach's creep forces (Polach 2000, "A fast wheel-rail forces calculation computer code",
    Veh. Syst. Dyn. 33 Suppl., 728-739), returned in Kalker's sign convention ``(fx, fy, mz)``.

    ``F = 2 mu N / pi [eps/(1+eps^2) + arctan eps]``, ``eps = pi G a b c_J s_C / (4 mu N)``,
    ``c_J = sqrt((c11 xi/s)^2 + (c22 eta/s)^2)``, ``s = |(xi, eta)|``; spin enters through
    ``eta_C = eta + phi a`` (when it increases the magnitude), ``s_C = |(xi, eta_C)|``, and the
    lateral term ``F_yS = -(9/16) a mu N K_M (1 + 6.3(1 - exp(-a/b))) phi / s_C``. Polach's
    method gives no spin moment: ``mz`` is 0. Small creepage recovers Kalker's linear theory.
    """
    a, b, n, g, nu, mu, xi, eta, phi = _contact_inputs(
        a, b, normal_force, shear_modulus, poisson_ratio, friction, xi, eta, phi
    )
    c11, c22, c23, _ = kalker_coefficients(a / b, nu)
    mun = mu * n
    eta_c = np.where(np.abs(eta + phi * a) > np.abs(eta), eta + phi * a, eta)
    s = np.hypot(xi, eta)
    s_c = np.hypot(xi, eta_c)
    safe_s = np.where(s > 0.0, s, 1.0)
    c_j = np.where(s > 0.0, np.hypot(c11 * xi / safe_s, c22 * eta / safe_s), c22)
    active = (s_c > 0.0) & (mun > 0.0)
    safe_mun = np.where(active, mun, 1.0)
    safe_sc = np.where(active, s_c, 1.0)
    eps = 0.25 * np.pi * g * a * b * c_j * s_c / safe_mun
    f = 2.0 * mun / np.pi * (eps / (1.0 + eps**2) + np.arctan(eps))
    k_s = 1.0 + 6.3 * (1.0 - np.exp(-a / b))
    eps_m = 8.0 / 3.0 * g * b * np.sqrt(a * b) * c23 * s_c / (k_s * safe_mun)
    delta = (eps_m**2 - 1.0) / (eps_m**2 + 1.0)
    k_m = np.abs(eps_m) * (delta**3 / 3.0 - delta**2 / 2.0 + 1.0 / 6.0) - np.sqrt(
        (1.0 - delta**2) ** 3
    ) / 3.0
    f_ys = -9.0 / 16.0 * a * mun * k_m * k_s * phi / safe_sc  # along +phi in Polach's sense
    fx = np.where(active, -f * xi / safe_sc, 0.0)
    fy = np.where(active, -(f * eta / safe_sc + f_ys), 0.0)
    return _out(fx), _out(fy), _out(np.zeros_like(fx))


# ----------------------------------------------------------------------------- FASTSIM


def flexibilities(a, b, shear_modulus, c11, c22, c23):
    """Kalker's (1982) flexibilities ``L1 = 8a/(3 C11 G)``, ``L2 = 8a/(3 C22 G)``,
    ``L3 = pi a sqrt(a/b) / (4 C23 G)`` (m/Pa) that reproduce the linear theory."""
    return (
        8.0 * a / (3.0 * c11 * shear_modulus),
        8.0 * a / (3.0 * c22 * shear_modulus),
        np.pi * a * np.sqrt(a / b) / (4.0 * c23 * shear_modulus),
    )


@njit(cache=True)
def _shape(xn, yn, elliptic):
    r = 1.0 - xn * xn - yn * yn
    if r <= 0.0:
        return 0.0
    return np.sqrt(r) if elliptic else r


@njit(cache=True)
def _unit_load(n_x, n_y, elliptic):
    """Discrete integral (midpoint rule on the element centres) of the bound shape over the
    unit-semi-axis ellipse, so that the discrete pressure integrates exactly to N."""
    dy = 2.0 / n_y
    total = 0.0
    for j in range(n_y):
        yn = -1.0 + (j + 0.5) * dy
        xl = np.sqrt(1.0 - yn * yn)
        dx = 2.0 * xl / n_x
        for k in range(n_x):
            total += _shape(xl - (k + 0.5) * dx, yn, elliptic) * dx * dy
    return total


@njit(cache=True)
def _fastsim_one(a, b, pn, mu, l1, l2, l3, xi, eta, phi, n_x, n_y, elliptic, unit):
    """FASTSIM for one contact (Kalker 1982): strips across y, march from the leading edge.

    Tractions live at element centres; between centres the rigid slip is integrated exactly
    (midpoint of the step), the bound is applied at each centre, and the forces are midpoint
    sums -- so in full adhesion the linear theory is reproduced up to the y quadrature.
    """
    p_scale = pn / (unit * a * b)
    dy = 2.0 * b / n_y
    fx = 0.0
    fy = 0.0
    mz = 0.0
    for j in range(n_y):
        y = -b + (j + 0.5) * dy
        xl = a * np.sqrt(1.0 - (y / b) ** 2)
        dx = 2.0 * xl / n_x
        px = 0.0
        py = 0.0
        for k in range(n_x):
            x = xl - (k + 0.5) * dx
            step = 0.5 * dx if k == 0 else dx
            xm = x + 0.5 * step
            px -= step * (xi / l1 - phi * y / l3)
            py -= step * (eta / l2 + phi * xm / l3)
            bound = mu * p_scale * _shape(x / a, y / b, elliptic)
            mag = np.sqrt(px * px + py * py)
            if mag > bound:
                scale = bound / mag if mag > 0.0 else 0.0
                px *= scale
                py *= scale
            w = dx * dy
            fx += w * px
            fy += w * py
            mz += w * (x * py - y * px)
    return fx, fy, mz


@njit(cache=True)
def _fastsim_batch(a, b, pn, mu, l1, l2, l3, xi, eta, phi, n_x, n_y, elliptic):
    m = a.size
    out = np.zeros((3, m))
    unit = _unit_load(n_x, n_y, elliptic)
    for i in range(m):
        if pn[i] <= 0.0:
            continue
        fx, fy, mz = _fastsim_one(
            a[i], b[i], pn[i], mu[i], l1[i], l2[i], l3[i], xi[i], eta[i], phi[i],
            n_x, n_y, elliptic, unit,
        )  # fmt: skip
        out[0, i] = fx
        out[1, i] = fy
        out[2, i] = mz
    return out


def _check_grid(n_x, n_y, bound):
    for name, n in (("n_x", n_x), ("n_y", n_y)):
        if int(n) != n or not 2 <= int(n) <= 2000:
            raise VtcdError(f"{name} must be an integer in [2, 2000], got {n!r}")
    if bound not in ("parabolic", "elliptic"):
        raise VtcdError(f"bound must be 'parabolic' or 'elliptic', got {bound!r}")


def _fastsim_setup(a, b, normal_force, shear_modulus, poisson_ratio, friction, xi, eta, phi,
                   bound, blend):  # fmt: skip
    """Common inputs of the compiled and reference FASTSIM: flattened arrays and flexibilities."""
    a, b, n, g, nu, mu, xi, eta, phi = _contact_inputs(
        a, b, normal_force, shear_modulus, poisson_ratio, friction, xi, eta, phi
    )
    shape = a.shape
    c11, c22, c23, _ = kalker_coefficients(a / b, nu)
    l1, l2, l3 = flexibilities(a, b, g, c11, c22, c23)
    use_blend = (bound == "elliptic") if blend is None else bool(blend)
    if use_blend:
        l1, l2, l3 = _blend_flexibilities(a, b, n, g, mu, c11, c22, c23, xi, eta, phi, l1, l2, l3)
    flat = [np.ascontiguousarray(np.broadcast_to(v, shape), dtype=float).ravel()
            for v in (a, b, n, mu, l1, l2, l3, xi, eta, phi)]  # fmt: skip
    return shape, flat


def _blend_flexibilities(a, b, n, g, mu, c11, c22, c23, xi, eta, phi, l1, l2, l3):
    """Blend the three flexibilities towards one weighted flexibility as creepage grows.

    Weighted flexibility ``L = (|xi| L1 + |eta| L2 + c |phi| L3) / |(xi, eta, c phi)|`` (Kalker
    1982); blending weight ``min(1, s/(3 s_char))`` with ``s_char`` the creepage at which the
    linear force reaches mu N -- the approach of CONTACT's simpflex (Vollebregt, Vtech CMCC),
    used there with FASTSIM's elliptical traction bound.
    """
    c = np.sqrt(a * b)
    s = np.sqrt(xi**2 + eta**2 + (c * phi) ** 2)
    safe = np.where(s > 0.0, s, 1.0)
    l_w = np.where(s > 0.0, (np.abs(xi) * l1 + np.abs(eta) * l2 + c * np.abs(phi) * l3) / safe, l1)
    mun = mu * n
    ch = mun / (g * c**2) * np.sqrt(1.0 / c11**2 + 1.0 / c22**2 + 1.0 / c23**2)
    w = np.clip(np.where(ch > 0.0, s / (3.0 * np.where(ch > 0.0, ch, 1.0)), 1.0), 0.0, 1.0)
    return tuple((1.0 - w) * li + w * l_w for li in (l1, l2, l3))


def fastsim(a, b, normal_force, shear_modulus, poisson_ratio, friction, xi, eta, phi,
            n_x=20, n_y=20, bound="parabolic", blend=None):  # fmt: skip
    """Kalker's FASTSIM (Kalker 1982, "A fast algorithm for the simplified theory of rolling
    contact", Veh. Syst. Dyn. 11, 1-13): creep forces ``(fx, fy, mz)`` in N, N, N m.

    Simplified theory ``u = L p`` with the flexibilities of :func:`flexibilities` (exact linear
    limit for each creepage). ``n_y`` strips across y, ``n_x`` elements along x per strip
    (tractions at element centres, midpoint rule in x and y); the traction bound ``mu p`` is the
    parabolic pressure ``p ~ 1 - (x/a)^2 - (y/b)^2`` (Kalker) or, with ``bound="elliptic"``, the
    Hertzian ``p ~ sqrt(1 - ...)`` (Vollebregt's variant in CONTACT); ``p`` is normalised so that
    its discrete integral is exactly N, hence full slip gives exactly mu N on any grid.
    ``blend`` (default: on for the elliptic bound) see :func:`_blend_flexibilities`. Inputs
    broadcast; a zero normal force gives zero forces. Compiled with numba. Note: ``mz`` is the
    simplified-theory moment; with these flexibilities it is 15-25 % below Kalker's linear
    ``C23``/``C33`` moment at small creepage (checked at a/b = 1.27, nu = 0.3).
    """
    _check_grid(n_x, n_y, bound)
    shape, flat = _fastsim_setup(a, b, normal_force, shear_modulus, poisson_ratio, friction,
                                 xi, eta, phi, bound, blend)  # fmt: skip
    out = _fastsim_batch(*flat, int(n_x), int(n_y), bound == "elliptic")
    return tuple(_out(o.reshape(shape)) for o in out)


def fastsim_reference(a, b, normal_force, shear_modulus, poisson_ratio, friction, xi, eta, phi,
                      n_x=20, n_y=20, bound="parabolic", blend=None):  # fmt: skip
    """Plain-NumPy FASTSIM (vectorised over strips), the reference for the compiled path."""
    _check_grid(n_x, n_y, bound)
    shape, flat = _fastsim_setup(a, b, normal_force, shear_modulus, poisson_ratio, friction,
                                 xi, eta, phi, bound, blend)  # fmt: skip
    elliptic = bound == "elliptic"
    yn = -1.0 + (np.arange(n_y) + 0.5) * 2.0 / n_y
    xln = np.sqrt(1.0 - yn**2)
    k = np.arange(n_x)[:, None]
    rr = np.maximum(1.0 - (xln - (k + 0.5) * 2.0 * xln / n_x) ** 2 - yn**2, 0.0)
    unit = np.sum((np.sqrt(rr) if elliptic else rr) * (2.0 * xln / n_x) * (2.0 / n_y))
    out = np.zeros((3, flat[0].size))
    for i, (ai, bi, ni, mui, l1, l2, l3, xii, etai, phii) in enumerate(zip(*flat)):
        if ni > 0.0:
            out[:, i] = _reference_one(ai, bi, ni, mui, l1, l2, l3, xii, etai, phii,
                                       n_x, n_y, elliptic, unit)  # fmt: skip
    return tuple(_out(o.reshape(shape)) for o in out)


def _reference_one(a, b, pn, mu, l1, l2, l3, xi, eta, phi, n_x, n_y, elliptic, unit):
    dy = 2.0 * b / n_y
    y = -b + (np.arange(n_y) + 0.5) * dy
    xl = a * np.sqrt(1.0 - (y / b) ** 2)
    dx = 2.0 * xl / n_x
    px = np.zeros(n_y)
    py = np.zeros(n_y)
    total = np.zeros(3)
    for k in range(n_x):
        x = xl - (k + 0.5) * dx
        step = 0.5 * dx if k == 0 else dx
        px = px - step * (xi / l1 - phi * y / l3)
        py = py - step * (eta / l2 + phi * (x + 0.5 * step) / l3)
        r = np.maximum(1.0 - (x / a) ** 2 - (y / b) ** 2, 0.0)
        bound = mu * pn / (unit * a * b) * (np.sqrt(r) if elliptic else r)
        mag = np.hypot(px, py)
        scale = np.where(mag > bound, bound / np.where(mag > 0.0, mag, 1.0), 1.0)
        px, py = px * scale, py * scale
        w = dx * dy
        total += [np.sum(w * px), np.sum(w * py), np.sum(w * (x * py - y * px))]
    return total


# ----------------------------------------------------------------------------- kinematics


def creepages(rolling_speed, slip_velocity_x, slip_velocity_y, spin_velocity):
    """Creepages from the rigid slip of wheel relative to rail in the contact frame (Kalker 1990):
    ``xi = v_x/V``, ``eta = v_y/V``, ``phi = omega_n/V`` (velocities in m/s, rad/s; V > 0)."""
    v = _arr("rolling_speed", rolling_speed, positive=True)
    return tuple(_out(np.asarray(s, dtype=float) / v)
                 for s in (slip_velocity_x, slip_velocity_y, spin_velocity))  # fmt: skip


def wheelset_creepages(forward_speed, lateral_velocity, yaw_angle, yaw_rate, rolling_radius,
                       contact_angle, contact_lateral_position, *, spin_speed=None,
                       nominal_radius=None, roll_rate=0.0, rail_lateral_velocity=0.0):  # fmt: skip
    """Linearised creepages of one wheel of a wheelset on a rail at rest (small angles).

    Rigid-body kinematics of a wheelset (x forward, y left, z up) with forward speed ``V``,
    angular speed ``Omega`` about its axle (default ``V / nominal_radius``), contact point at
    lateral position ``l`` (+ left wheel, - right wheel), rolling radius ``r`` and contact angle
    ``delta`` (tilt of the contact plane, > 0; the normal leans towards the track centre)::

        xi  = (V - Omega r - l dpsi/dt) / V
        eta = (dy/dt + r dphi_x/dt - V psi - dy_rail/dt) / (V cos delta)
        phi = (dpsi/dt cos delta - sign(l) Omega sin delta) / V

    derived from the rigid-body velocities above; the same linearised form as in Garg &
    Dukkipati, *Dynamics of Railway Vehicle Systems* (1984) and Zhai (2020) Ch. 2, written here
    in Kalker's sign convention (wheel minus rail).
    """
    v = _arr("forward_speed", forward_speed, positive=True)
    if spin_speed is None:
        if nominal_radius is None:
            raise VtcdError("give spin_speed (rad/s) or nominal_radius (m) for Omega = V / r0")
        spin_speed = v / _arr("nominal_radius", nominal_radius, positive=True)
    r = _arr("rolling_radius", rolling_radius, positive=True)
    delta = _arr("contact_angle", contact_angle, lo=-1.5, hi=1.5)
    lpos = _arr("contact_lateral_position", contact_lateral_position)
    if np.any(lpos == 0.0):
        raise VtcdError("contact_lateral_position must be non-zero (+ left, - right wheel), got 0")
    omega = np.asarray(spin_speed, dtype=float)
    xi = (v - omega * r - lpos * np.asarray(yaw_rate)) / v
    lat = np.asarray(lateral_velocity) + r * np.asarray(roll_rate) - v * np.asarray(yaw_angle)
    eta = (lat - np.asarray(rail_lateral_velocity)) / (v * np.cos(delta))
    phi = (np.asarray(yaw_rate) * np.cos(delta) - np.sign(lpos) * omega * np.sin(delta)) / v
    return _out(xi), _out(eta), _out(phi)

