"""The frame-free simplified-theory integral against Kalker's linear theory in Kalker's frame
(x rolling, z normal into the wheel, y = z x x), and its independence of the frame's orientation."""

import numpy as np
import pytest

from vtcd.contact.creep import kalker_coefficients, kalker_linear
from vtcd.contact.slip_field import PatchFlexibilities, simplified_theory_forces

A, B, G, NU, V = 6e-3, 4e-3, 8e10, 0.28, 80.0


def _rigid_slip(xi, eta, phi, normal=(0.0, 0.0, 1.0)):
    """Rigid slip of a translation (xi, eta) V and a rotation phi V about the normal."""
    n = np.asarray(normal, float)

    def slip(points):
        trans = np.array([xi * V, eta * V, 0.0])
        return trans + phi * V * np.cross(n, points)
    return slip


@pytest.mark.parametrize("xi, eta, phi", [(1e-3, 0, 0), (0, 1e-3, 0), (0, 0, 0.05),
                                          (2e-4, -3e-4, 0.02)])
def test_simplified_theory_reproduces_kalker_linear(xi, eta, phi):
    flex = PatchFlexibilities.kalker(A, B, G, *kalker_coefficients(A / B, NU))
    force, moment = simplified_theory_forces([0, 0, 0], [0, 0, 1], [1, 0, 0], V, A, B, flex,
                                             _rigid_slip(xi, eta, phi), n_grid=200)
    fx, fy, mz = kalker_linear(A, B, G, NU, xi, eta, phi)
    scale = np.hypot(fx, fy)
    assert force[0] == pytest.approx(fx, abs=2e-4 * scale)
    assert force[1] == pytest.approx(fy, abs=2e-4 * scale)
    assert force[2] == 0.0
    assert moment == pytest.approx(mz, rel=1e-3, abs=1e-6)


def test_result_does_not_depend_on_the_normal_sign_or_a_tilt():
    """The same physical slip field seen with the normal flipped, or in a tilted plane, gives
    the same force vector in space."""
    flex = PatchFlexibilities.kalker(A, B, G, *kalker_coefficients(A / B, NU))
    slip = _rigid_slip(1e-4, 2e-4, 0.03)
    f_up, m_up = simplified_theory_forces([0, 0, 0], [0, 0, 1], [1, 0, 0], V, A, B, flex, slip)
    f_dn, m_dn = simplified_theory_forces([0, 0, 0], [0, 0, -1], [1, 0, 0], V, A, B, flex, slip)
    assert np.allclose(f_up, f_dn, rtol=1e-12, atol=1e-9)
    assert m_dn == pytest.approx(-m_up, rel=1e-12)  # a moment about the opposite axis
    # tilt the whole set-up by 0.3 rad about the rolling axis: the force tilts with it
    c, s = np.cos(0.3), np.sin(0.3)
    rot = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    n = rot @ [0, 0, 1]
    tilted = _rigid_slip(0, 0, 0.03, normal=n)

    def slip_t(points):
        return tilted(points) + rot @ np.array([1e-4 * V, 2e-4 * V, 0.0])
    f_t, m_t = simplified_theory_forces([0, 0, 0], n, [1, 0, 0], V, A, B, flex, slip_t)
    assert np.allclose(f_t, rot @ f_up, rtol=1e-9, atol=1e-6)
    assert m_t == pytest.approx(m_up, rel=1e-9)
