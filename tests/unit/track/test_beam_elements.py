"""Rail beam elements against closed forms: Euler-Bernoulli and Timoshenko."""

import numpy as np
import pytest
import scipy.linalg as sla

from vtcd.track import elements as el

E, I, m, G, A, kappa = 2.059e11, 3.217e-5, 60.64, 7.92e10, 7.745e-3, 0.4


def _assemble_beam(n, length, timoshenko=False, lumped=False):
    h = length / n
    phi = el.beam_shear_parameter(E, I, G, A, kappa, np.full(n, h), timoshenko)
    ke = el.beam_stiffness(E, I, np.full(n, h), phi)
    me = el.beam_consistent_mass(m, 0.0, np.full(n, h), phi)
    nd = 2 * (n + 1)
    K, M = np.zeros((nd, nd)), np.zeros((nd, nd))
    for e in range(n):
        d = slice(2 * e, 2 * e + 4)
        K[d, d] += ke[e]
        M[d, d] += me[e]
    if lumped:
        M = np.diag(np.zeros(nd))
        ml = el.beam_lumped_mass(m, 0.0, np.full(n, h))
        for e in range(n):
            M[np.arange(2 * e, 2 * e + 4), np.arange(2 * e, 2 * e + 4)] += ml[e]
    return K, M


def _ss_first_frequency(n, length):
    K, M = _assemble_beam(n, length)
    keep = [i for i in range(K.shape[0]) if i not in (0, K.shape[0] - 2)]  # w = 0 at both ends
    w2 = sla.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)[0]
    return np.sqrt(w2)


def test_hermite_element_converges_at_fourth_order():
    """First frequency of a simply supported beam: error of the cubic Hermite element with
    consistent mass falls as h^4 (exact: (pi/L)^2 sqrt(EI/m))."""
    length = 3.0
    exact = (np.pi / length) ** 2 * np.sqrt(E * I / m)
    errors = [abs(_ss_first_frequency(n, length) / exact - 1) for n in (2, 4, 8)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.7) and np.all(orders < 4.3), orders


def test_cantilever_tip_deflection_exact_euler_and_timoshenko():
    """Tip load P on a cantilever: PL^3/(3EI), plus PL/(kappa G A) with shear deformation."""
    length, P = 2.0, 1e4
    for timo, extra in ((False, 0.0), (True, P * length / (kappa * G * A))):
        K, _ = _assemble_beam(4, length, timoshenko=timo)
        f = np.zeros(K.shape[0])
        f[-2] = P
        u = np.zeros_like(f)
        u[2:] = np.linalg.solve(K[2:, 2:], f[2:])
        exact = P * length**3 / (3 * E * I) + extra
        assert abs(u[-2] / exact - 1) < 1e-10


def test_lumped_mass_keeps_total_mass():
    ml = el.beam_lumped_mass(m, 0.0, np.full(5, 0.325))
    assert np.isclose(ml[:, [0, 2]].sum(), m * 5 * 0.325)
    me = el.beam_consistent_mass(m, 0.0, np.full(1, 0.325), np.zeros(1))[0]
    unit = np.array([1.0, 0.0, 1.0, 0.0])  # rigid translation
    assert np.isclose(unit @ me @ unit, m * 0.325)


def test_timoshenko_element_matrices_symmetric_and_reduce_to_euler():
    L = np.full(3, 0.325)
    phi = el.beam_shear_parameter(E, I, G, A, kappa, L, True)
    for mat in (el.beam_stiffness(E, I, L, phi), el.beam_consistent_mass(m, 7830 * I, L, phi)):
        assert np.allclose(mat, np.swapaxes(mat, 1, 2))
    k0 = el.beam_stiffness(E, I, L, np.zeros(3))[0]
    h = 0.325
    euler = E * I / h**3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                     [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    assert np.allclose(k0, euler)


# --- the rail between nodes under a point load ---------------------------------------------

def _clamped_pair(s, L, phi_of):
    """Two exact elements of lengths s L and (1 - s) L sharing a node, outer nodes free DOFs:
    the 6 x 6 stiffness (w1, t1, w_mid, t_mid, w2, t2)."""
    a, b = s * L, (1 - s) * L
    K = np.zeros((6, 6))
    K[:4, :4] += el.beam_stiffness(E, I, a, phi_of(a))
    K[2:, 2:] += el.beam_stiffness(E, I, b, phi_of(b))
    return K


def _phi_of(timoshenko):
    return lambda h: el.beam_shear_parameter(E, I, G, A, kappa, h, timoshenko)


def test_point_compliance_closed_forms():
    """Euler: s^3 (1-s)^3 L^3 / (3 EI) (Roark, Table 8.1 case 1d); shear beam: s (1-s) L /
    (kappa G A); and the Timoshenko element pair condensed onto the load point."""
    L = 0.65
    for s in (0.1, 0.37, 0.5, 0.8):
        euler = el.clamped_point_compliance(s, L, E * I, 0.0)
        assert euler == pytest.approx(s**3 * (1 - s) ** 3 * L**3 / (3 * E * I), rel=1e-12)
        stiff_bending = el.clamped_point_compliance(s, L, 1e6 * E * I, 12e6 * E * I /
                                                    (kappa * G * A * L**2))
        assert stiff_bending == pytest.approx(s * (1 - s) * L / (kappa * G * A), rel=1e-5)
        for timo in (False, True):
            K = _clamped_pair(s, L, _phi_of(timo))
            g = np.linalg.inv(K[2:4, 2:4])[0, 0]
            phi = float(_phi_of(timo)(L))
            assert el.clamped_point_compliance(s, L, E * I, phi) == pytest.approx(g, rel=1e-10)


def test_shape_functions_are_the_exact_static_deflection_between_nodes():
    L = 0.65
    for timo in (False, True):
        for s in (0.2, 0.5, 0.9):
            K = _clamped_pair(s, L, _phi_of(timo))
            inner, outer = [2, 3], [0, 1, 4, 5]
            shape = -np.linalg.solve(K[np.ix_(inner, inner)], K[np.ix_(inner, outer)])[0]
            phi = float(_phi_of(timo)(L))
            np.testing.assert_allclose(el.beam_shape(s, L, phi), shape, rtol=1e-10, atol=1e-14)
