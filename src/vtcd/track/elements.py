"""Element matrices of the slab-track model (paper Section 2.1), vectorised over elements.

Conventions: x along the track, y lateral (positive to the right), z vertical (positive down,
as in Zhai's vehicle-track models). Rotational degrees of freedom are stored as slopes:
a rail node carries (w, w_x, v, v_x, phi) and a slab node (W, W_y, W_x), so that no sign
convention for rotations is needed; phi is the rail roll about +x.
"""

from __future__ import annotations

import numpy as np

# ----------------------------------------------------------------------------- rail beams


def beam_shear_parameter(E, I, G, A, kappa, L, timoshenko: bool):
    """Phi = 12 EI / (kappa G A L^2); zero for an Euler-Bernoulli beam."""
    if not timoshenko:
        return np.zeros_like(np.asarray(L, dtype=float))
    return 12.0 * E * I / (kappa * G * A * L**2)


def beam_stiffness(E, I, L, phi):
    """Bending stiffness (n, 4, 4) in (w1, w1_x, w2, w2_x); Timoshenko for phi > 0.

    Interdependent-interpolation Timoshenko element (Przemieniecki 1968, Theory of Matrix
    Structural Analysis, section 5.6); phi = 0 gives the Hermite Euler-Bernoulli element.
    """
    E, I, L, phi = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (E, I, L, phi)))
    c = E * I / ((1.0 + phi) * L**3)
    k = np.empty(L.shape + (4, 4))
    k[..., 0, :] = np.stack([12 + 0 * L, 6 * L, -12 + 0 * L, 6 * L], -1)
    k[..., 1, :] = np.stack([6 * L, (4 + phi) * L**2, -6 * L, (2 - phi) * L**2], -1)
    k[..., 2, :] = np.stack([-12 + 0 * L, -6 * L, 12 + 0 * L, -6 * L], -1)
    k[..., 3, :] = np.stack([6 * L, (2 - phi) * L**2, -6 * L, (4 + phi) * L**2], -1)
    return c[..., None, None] * k


def beam_consistent_mass(m, rhoI, L, phi):
    """Consistent mass (n, 4, 4): translation m = rho A plus rotary inertia rho I.

    Friedman & Kosmatka (1993), Computers & Structures 47(3) 473-481, eqs. for the
    interdependent Timoshenko element; phi = 0 gives the Euler element with rotary inertia.
    """
    m, rhoI, L, p = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (m, rhoI, L, phi)))
    t = (m * L / (1 + p) ** 2)[..., None, None]
    a1 = 13 / 35 + 7 * p / 10 + p**2 / 3
    a2 = (11 / 210 + 11 * p / 120 + p**2 / 24) * L
    a3 = 9 / 70 + 3 * p / 10 + p**2 / 6
    a4 = (13 / 420 + 3 * p / 40 + p**2 / 24) * L
    a5 = (1 / 105 + p / 60 + p**2 / 120) * L**2
    a6 = (1 / 140 + p / 60 + p**2 / 120) * L**2
    mt = np.stack([
        np.stack([a1, a2, a3, -a4], -1), np.stack([a2, a5, a4, -a6], -1),
        np.stack([a3, a4, a1, -a2], -1), np.stack([-a4, -a6, -a2, a5], -1)], -2)
    r = (rhoI / ((1 + p) ** 2 * L))[..., None, None]
    b1 = 6 / 5 + 0 * p
    b2 = (1 / 10 - p / 2) * L
    b3 = (2 / 15 + p / 6 + p**2 / 3) * L**2
    b4 = (1 / 30 + p / 6 - p**2 / 6) * L**2
    mr = np.stack([
        np.stack([b1, b2, -b1, b2], -1), np.stack([b2, b3, -b2, -b4], -1),
        np.stack([-b1, -b2, b1, -b2], -1), np.stack([b2, -b4, -b2, b3], -1)], -2)
    return t * mt + r * mr


def beam_lumped_mass(m, rhoI, L):
    """Diagonal lumped mass (n, 4): m L / 2 per node; rotations get the HRZ share of the
    translational mass (m L^3 / 78, Hinton, Rock & Zienkiewicz 1976) plus rho I L / 2."""
    m, rhoI, L = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (m, rhoI, L)))
    t = m * L / 2
    r = m * L**3 / 78 + rhoI * L / 2
    return np.stack([t, r, t, r], -1)


def bar_stiffness(GJ, L):
    """Two-node torsion element (n, 2, 2)."""
    c = np.asarray(GJ / L, dtype=float)[..., None, None]
    return c * np.array([[1.0, -1.0], [-1.0, 1.0]])


def bar_consistent_mass(rhoI0, L):
    c = np.asarray(rhoI0 * L / 6, dtype=float)[..., None, None]
    return c * np.array([[2.0, 1.0], [1.0, 2.0]])


def beam_shape(s, L, phi):
    """Deflection shape functions of the interdependent Timoshenko element at s in [0, 1]
    (columns w1, w1_x, w2, w2_x as in ``beam_stiffness``): the exact static deflection of an
    unloaded element under its end displacements (Friedman & Kosmatka 1993, eq. 17a);
    phi = 0 gives the cubic Hermite functions."""
    s, L, p = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (s, L, phi)))
    d = 1.0 + p
    return np.stack([(2 * s**3 - 3 * s**2 - p * s + d) / d,
                     L * (s**3 - (2 + p / 2) * s**2 + (1 + p / 2) * s) / d,
                     (-2 * s**3 + 3 * s**2 + p * s) / d,
                     L * (s**3 - (1 - p / 2) * s**2 - p / 2 * s) / d], -1)


def clamped_point_compliance(s, L, EI, phi):
    """Deflection per unit force (m/N) under a point load at s in [0, 1] of a beam of length L
    clamped at both ends, at the load itself; phi = 12 EI / (kappa G A L^2):

        g = s (1 - s) L^3 [phi^2 + phi (1 + s - s^2) + 4 s^2 (1 - s)^2] / (12 EI (1 + phi)),

    obtained by condensing two exact (interdependent) Timoshenko elements of lengths s L and
    (1 - s) L onto their common node. Limits: s^3 (1 - s)^3 L^3 / (3 EI) for the Euler beam
    (phi = 0; Roark's Formulas for Stress and Strain, Table 8.1 case 1d) and
    s (1 - s) L / (kappa G A) for a pure shear beam. Added to the nodal interpolation this is
    the exact static deflection at a load anywhere in an element."""
    s, L, EI, p = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (s, L, EI, phi)))
    q = s * (1 - s)
    return q * L**3 * (p**2 + p * (1 + q) + 4 * q**2) / (12 * EI * (1 + p))


def hermite(s, L):
    """Cubic Hermite shape functions at s in [0, 1] for an interval of length L:
    columns (value at 0, slope at 0, value at 1, slope at 1)."""
    s, L = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(L, dtype=float))
    return np.stack([1 - 3 * s**2 + 2 * s**3, L * (s - 2 * s**2 + s**3),
                     3 * s**2 - 2 * s**3, L * (s**3 - s**2)], -1)


def hermite_d1(s, L):
    s, L = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(L, dtype=float))
    return np.stack([(-6 * s + 6 * s**2) / L, 1 - 4 * s + 3 * s**2,
                     (6 * s - 6 * s**2) / L, 3 * s**2 - 2 * s], -1)


def hermite_d2(s, L):
    s, L = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(L, dtype=float))
    return np.stack([(-6 + 12 * s) / L**2, (-4 + 6 * s) / L,
                     (6 - 12 * s) / L**2, (6 * s - 2) / L], -1)


# ----------------------------------------------------------------------------- slab plate

GAUSS_N = 4
_GP, _GW = np.polynomial.legendre.leggauss(GAUSS_N)
GAUSS_S = (_GP + 1) / 2  # points on [0, 1]
GAUSS_W = _GW / 2

# Node order of the rectangular slab element: corners at (xi, eta) =
# a (0, 0), b (1, 0), c (0, 1), d (1, 1); each corner carries (W, W_y, W_x).
CORNERS = ((0, 0), (1, 0), (0, 1), (1, 1))


def plate_shape(xi, eta, a, b, deriv=(0, 0)):
    """The slab-element interpolation of eqs. (1)-(5), shape (..., 12).

    Along the track (x, length a) the element is a Hermite cubic in the line values W and the
    longitudinal slope W_x of its two lateral edges (eq. 1-2); along each edge the deflection is
    a Hermite cubic in the corner values (W, W_y) across the width (b, eq. 3-4, N_V) and the
    longitudinal slope varies linearly across the width (N_T). ``deriv`` = (dx order,
    dy order), each 0, 1 or 2 (mixed up to (1, 1)).
    """
    fx = (hermite, hermite_d1, hermite_d2)[deriv[0]](xi, a)
    fy = (hermite, hermite_d1, hermite_d2)[deriv[1]](eta, b)
    eta, b = np.broadcast_arrays(np.asarray(eta, dtype=float), np.asarray(b, dtype=float))
    lin = [np.stack([1 - eta, eta], -1), np.stack([-1 / b + 0 * eta, 1 / b + 0 * eta], -1)]
    ly = lin[deriv[1]] if deriv[1] < 2 else np.zeros(eta.shape + (2,))
    cols = []
    for cx, cy in CORNERS:
        hx_w, hx_s = fx[..., 2 * cx], fx[..., 2 * cx + 1]
        hy_w, hy_s = fy[..., 2 * cy], fy[..., 2 * cy + 1]
        cols += [hx_w * hy_w, hx_w * hy_s, hx_s * ly[..., cy]]
    return np.stack(cols, -1)


def _gauss_grid(a, b):
    """Gauss points (xi, eta) and weights * area of an a x b element: arrays of 16."""
    xi, eta = np.meshgrid(GAUSS_S, GAUSS_S, indexing="ij")
    w = np.outer(GAUSS_W, GAUSS_W)
    return xi.ravel(), eta.ravel(), w.ravel()


def plate_gauss_points(x0, y0, a, b):
    """Global coordinates (n_el, 16) of the Gauss points of elements with corner (x0, y0)."""
    xi, eta, _ = _gauss_grid(1.0, 1.0)
    x = np.asarray(x0)[:, None] + np.asarray(a)[:, None] * xi
    y = np.asarray(y0)[:, None] + np.asarray(b)[:, None] * eta
    return x, y


def plate_bending_stiffness(a, b, E, H, nu):
    """Element stiffness of eq. (7)-(8), (n, 12, 12); E, H, nu given per Gauss point (n, 16)
    (or per element, broadcast), so they may vary within and between elements.

    The curvature vector is (W_xx, W_yy, 2 W_xy); the factor 2 on the twist goes with the
    (1 - mu)/2 entry of D (Kirchhoff plate strain energy).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n = a.shape[0]
    xi, eta, w = _gauss_grid(1.0, 1.0)
    E, H, nu = (np.broadcast_to(np.asarray(v, dtype=float).reshape(n, -1), (n, xi.size))
                for v in (E, H, nu))
    D = E * H**3 / (12.0 * (1.0 - nu**2))
    K = np.zeros((n, 12, 12))
    for g in range(xi.size):
        # shape functions depend on a, b through the scaling of slopes: evaluate per element
        Bxx = plate_shape(xi[g], eta[g], a[:, None], b[:, None], (2, 0))[:, 0]
        Byy = plate_shape(xi[g], eta[g], a[:, None], b[:, None], (0, 2))[:, 0]
        Bxy = 2.0 * plate_shape(xi[g], eta[g], a[:, None], b[:, None], (1, 1))[:, 0]
        d, m = D[:, g], nu[:, g]
        wg = (w[g] * a * b)[:, None, None]
        K += wg * d[:, None, None] * (
            _outer(Bxx, Bxx) + _outer(Byy, Byy) + m[:, None, None] * (_outer(Bxx, Byy)
            + _outer(Byy, Bxx)) + 0.5 * (1 - m)[:, None, None] * _outer(Bxy, Bxy))
    return K


def plate_weighted_mass(a, b, f):
    """Integral of f N^T N over the element, (n, 12, 12); f per Gauss point (n, 16).

    With f = rho H this is the consistent mass; with f = f_v the foundation matrix of eq. (6)
    (f_v evaluated inside the integral so it may vary over the element).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n = a.shape[0]
    xi, eta, w = _gauss_grid(1.0, 1.0)
    f = np.broadcast_to(np.asarray(f, dtype=float).reshape(n, -1), (n, xi.size))
    out = np.zeros((n, 12, 12))
    for g in range(xi.size):
        N = plate_shape(xi[g], eta[g], a[:, None], b[:, None])[:, 0]
        out += (w[g] * a * b * f[:, g])[:, None, None] * _outer(N, N)
    return out


def plate_lumped(consistent: np.ndarray, total: np.ndarray) -> np.ndarray:
    """HRZ lumping (Hinton, Rock & Zienkiewicz 1976): the diagonal of the consistent matrix,
    scaled so that the translational (W) entries sum to ``total`` (n, 12)."""
    diag = np.diagonal(consistent, axis1=1, axis2=2).copy()
    wsum = diag[:, 0::3].sum(axis=1)
    return diag * (total / wsum)[:, None]


def _outer(u, v):
    return u[:, :, None] * v[:, None, :]
