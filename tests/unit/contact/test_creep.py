"""Creep forces: Kalker's coefficients, linear theory, SHE, Polach, FASTSIM, kinematics, CLI."""

import numpy as np
import pytest

from vtcd.contact import (
    fastsim,
    fastsim_reference,
    hertz_patch,
    kalker_coefficients,
    kalker_linear,
    polach,
    she_saturate,
    shen_hedrick_elkins,
    wheelset_creepages,
)
from vtcd.errors import VtcdError

G, NU, MU, N = 8.0e10, 0.3, 0.3, 70e3
PATCH = hertz_patch(N, 0.5 / 0.43, 0.5 / 0.3, G, NU)
A, B = PATCH.a, PATCH.b
MUN = MU * N

# (a/b, nu, C11, C22, C23) typed from Kalker (1990) Table E.3 as copied in CONTACT's m_hertz.f90
# (linrol); b/a = 0.5 is a/b = 2 and b/a = 0.1 is a/b = 10.
PUBLISHED_CIJ = [
    (1.0, 0.25, 4.12, 3.67, 1.47),
    (0.5, 0.0, 2.88, 2.88, 0.827),
    (0.1, 0.25, 3.31, 2.52, 0.473),
    (0.8, 0.5, 5.05, 3.65, 1.40),
    (2.0, 0.5, 6.11, 5.56, 2.96),
    (10.0, 0.0, 10.7, 10.7, 12.2),
]
# C33, Kalker (1990) Table E.3 at nu = 0.25 (a/b rows, then b/a rows as a/b = 1/g), and the
# nu = 0.5 column that follows from the published nu = 0.3 blend 0.8 C(0.25) + 0.2 C(0.5):
# C(0.5) = 5 C(0.3) - 4 C(0.25), e.g. a/b = 0.1: 5 * 8.964 - 4 * 8.28 = 11.70.
PUBLISHED_C33 = [(0.1, 0.25, 8.28), (0.5, 0.25, 1.93), (1.0, 0.25, 1.19), (1 / 0.9, 0.25, 1.11),
                 (2.0, 0.25, 0.819), (10.0, 0.25, 0.526),
                 (0.1, 0.5, 11.70), (1.0, 0.5, 1.16), (2.0, 0.5, 5 * 0.7852 - 4 * 0.819),
                 (10.0, 0.5, 0.228)]
# the published nu = 0.3 column (a linear blend in C, where the model interpolates 1/C as for
# C11..C23); rows a/b > 2 are left out: there C(0.25) / C(0.5) reaches 2.3 and the blends differ
# by up to 11 %
PUBLISHED_C33_NU03 = [(0.1, 8.964), (0.5, 1.988), (1.0, 1.184), (2.0, 0.7852)]


@pytest.mark.parametrize("aob, nu, c11, c22, c23", PUBLISHED_CIJ)
def test_kalker_coefficients_published_entries(aob, nu, c11, c22, c23):
    got = kalker_coefficients(aob, nu)
    assert got[:3] == pytest.approx((c11, c22, c23), rel=1e-9)


@pytest.mark.parametrize("aob, nu, c33", PUBLISHED_C33)
def test_kalker_c33_table_entries(aob, nu, c33):
    assert kalker_coefficients(aob, nu)[3] == pytest.approx(c33, rel=1e-9)


@pytest.mark.parametrize("aob, c33", PUBLISHED_C33_NU03)
def test_kalker_c33_between_nodes_near_the_published_blend(aob, c33):
    # 1/C linear in nu against C linear in nu: they differ by under 2.5 % at nu = 0.3
    assert kalker_coefficients(aob, 0.3)[3] == pytest.approx(c33, rel=0.025)
    lo, hi = sorted(kalker_coefficients(aob, nu)[3] for nu in (0.25, 0.5))
    assert lo <= kalker_coefficients(aob, 0.3)[3] <= hi


def test_kalker_c33_follows_the_slender_ellipse_limit_in_nu():
    """C33 -> pi^2 / (16 (1 - nu) g) for g = a/b -> 0: at g = 0.1 within 7 % for every nu,
    the extension below nu = 0.25 included (table: +0.7 % at 0.25, -5.2 % at 0.5)."""
    nu = np.linspace(0.0, 0.5, 11)
    c33 = np.asarray(kalker_coefficients(0.1, nu)[3])
    limit = np.pi**2 / (16 * (1 - nu) * 0.1)
    assert np.all(np.abs(c33 / limit - 1) < 0.07)
    assert np.all(np.diff(c33) > 0)  # C33 grows with nu at a/b = 0.1, as in Table E.3


def test_kalker_coefficients_smooth_between_nodes():
    aob = np.linspace(0.1, 10.0, 400)
    c = np.array(kalker_coefficients(aob, 0.28))
    assert np.all(np.isfinite(c)) and np.all(c > 0)
    assert np.all(np.diff(c[0]) > 0) and np.all(np.diff(c[2]) > 0)  # C11, C23 grow with a/b
    mid = kalker_coefficients(0.55, 0.25)[0]
    assert kalker_coefficients(0.5, 0.25)[0] < mid < kalker_coefficients(0.6, 0.25)[0]
    between = kalker_coefficients(1.0, 0.4)[0]
    assert 4.12 < between < 5.20


@pytest.mark.parametrize("aob, nu, word", [(0.05, 0.3, "a_over_b"), (12.0, 0.3, "a_over_b"),
                                           (1.0, 0.6, "poisson_ratio")])
def test_kalker_coefficients_validation(aob, nu, word):
    with pytest.raises(VtcdError, match=word) as info:
        kalker_coefficients(aob, nu)
    assert "\n" not in str(info.value)


def test_linear_theory_signs_oppose_creepage():
    fx, fy, mz = kalker_linear(A, B, G, NU, 1e-4, 0.0, 0.0)
    assert fx < 0 and fy == 0
    fx, fy, mz = kalker_linear(A, B, G, NU, 0.0, 1e-4, 0.0)
    assert fy < 0 and mz > 0  # Kalker: Mz = +G c^3 C23 eta
    fx, fy, mz = kalker_linear(A, B, G, NU, 0.0, 0.0, 0.1)
    assert fy < 0 and mz < 0


def test_she_limits_and_monotone():
    s = np.linspace(0.0, 0.02, 400)
    fx_lin = kalker_linear(A, B, G, NU, s, 0.0, 0.0)[0]
    fx = shen_hedrick_elkins(A, B, N, G, NU, MU, s, 0.0, 0.0)[0]
    tiny = shen_hedrick_elkins(A, B, N, G, NU, MU, 1e-7, 0.0, 0.0)[0]
    assert tiny == pytest.approx(kalker_linear(A, B, G, NU, 1e-7, 0.0, 0.0)[0], rel=1e-4)
    assert np.all(np.abs(fx) <= np.abs(fx_lin) + 1e-9)
    assert fx[-1] == pytest.approx(-MUN)  # saturates at mu N
    assert np.all(np.diff(fx) <= 1e-9 * MUN) and np.all(np.abs(fx) <= MUN * (1 + 1e-12))
    fx2, fy2, _ = she_saturate(3e5, 4e5, 0.0, N, MU)  # direction kept
    assert np.hypot(fx2, fy2) == pytest.approx(MUN) and fy2 / fx2 == pytest.approx(4 / 3)
    assert she_saturate(1.0, 1.0, 1.0, 0.0, MU) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("creep, index", [((1e-6, 0, 0), 0), ((0, 1e-6, 0), 1), ((0, 0, 1e-4), 1)])
def test_polach_limits(creep, index):
    """Pure creepages: Polach's small-creepage force is Kalker's linear one; large: mu N."""
    small = polach(A, B, N, G, NU, MU, *creep)[index]
    assert small == pytest.approx(kalker_linear(A, B, G, NU, *creep)[index], rel=1e-3)
    big = polach(A, B, N, G, NU, MU, 0.3, 0.4, 0.0)
    assert np.hypot(big[0], big[1]) == pytest.approx(MUN, rel=0.02)
    assert big[0] < 0 and big[1] < 0


@pytest.mark.parametrize("creep, index", [((1e-6, 0, 0), 0), ((0, 1e-6, 0), 1), ((0, 0, 1e-4), 1)])
def test_fastsim_tends_to_linear_theory(creep, index):
    got = fastsim(A, B, N, G, NU, MU, *creep)[index]
    lin = kalker_linear(A, B, G, NU, *creep)[index]
    assert got == pytest.approx(lin, rel=0.02)


@pytest.mark.parametrize("bound", ["parabolic", "elliptic"])
@pytest.mark.parametrize("n", [4, 10, 33])
def test_fastsim_full_slip_is_mu_n_on_any_grid(bound, n):
    fx, fy, mz = fastsim(A, B, N, G, NU, MU, np.array([0.5, 0.0, 0.3]), np.array([0.0, -0.5, 0.4]),
                         0.0, n_x=n, n_y=n, bound=bound)
    assert np.all(np.isfinite([fx, fy, mz]))
    assert np.hypot(fx, fy) == pytest.approx(np.full(3, MUN), rel=1e-6)
    assert fx[0] < 0 and fy[1] > 0


def test_fastsim_grid_convergence():
    xi, eta, phi = 1e-3, 5e-4, 0.3
    ref = np.array(fastsim(A, B, N, G, NU, MU, xi, eta, phi, n_x=320, n_y=320))
    errors = []
    for n in (5, 10, 20, 40):
        got = np.array(fastsim(A, B, N, G, NU, MU, xi, eta, phi, n_x=n, n_y=n))
        errors.append(np.abs(got - ref)[:2].max())
    assert all(e2 < e1 for e1, e2 in zip(errors, errors[1:]))
    assert errors[-1] < 0.01 * MUN


def test_fastsim_compiled_matches_reference():
    creep = (np.array([2e-4, -1e-3, 3e-3]), np.array([1e-3, 0.0, -2e-3]),
             np.array([0.0, 0.5, -1.0]))
    for bound in ("parabolic", "elliptic"):
        fast = fastsim(A, B, N, G, NU, MU, *creep, n_x=12, n_y=9, bound=bound)
        ref = fastsim_reference(A, B, N, G, NU, MU, *creep, n_x=12, n_y=9, bound=bound)
        np.testing.assert_allclose(fast, ref, rtol=1e-10, atol=1e-9)


def test_fastsim_symmetry_zero_load_and_validation():
    fx1 = fastsim(A, B, N, G, NU, MU, 2e-3, 0.0, 0.0)[0]
    fx2 = fastsim(A, B, N, G, NU, MU, -2e-3, 0.0, 0.0)[0]
    assert fx1 == pytest.approx(-fx2) and fx1 < 0
    assert fastsim(A, B, 0.0, G, NU, MU, 1e-3, 1e-3, 0.1) == (0.0, 0.0, 0.0)
    for kwargs, word in (({"n_x": 1}, "n_x"), ({"bound": "square"}, "bound")):
        with pytest.raises(VtcdError, match=word):
            fastsim(A, B, N, G, NU, MU, 1e-3, 0.0, 0.0, **kwargs)
    with pytest.raises(VtcdError, match="friction"):
        fastsim(A, B, N, G, NU, 30.0, 1e-3, 0.0, 0.0)
    with pytest.raises(VtcdError, match="normal_force"):
        shen_hedrick_elkins(A, B, -5.0, G, NU, MU, 1e-3, 0.0, 0.0)


def test_fastsim_batch_is_fast():
    import time

    s = np.linspace(-5e-3, 5e-3, 3000)
    fastsim(A, B, N, G, NU, MU, s[:2], 0.0, 0.1)  # compile / load cache
    t0 = time.perf_counter()
    fastsim(A, B, N, G, NU, MU, s, 0.0, 0.1)
    assert time.perf_counter() - t0 < 1.0


def test_wheelset_creepages_pure_rolling_and_yaw():
    r0, delta, l0, v = 0.43, 0.05, 0.7465, 80.0
    xi, eta, phi = wheelset_creepages(v, 0.0, 0.0, 0.0, r0, delta, l0, nominal_radius=r0)
    assert xi == pytest.approx(0.0, abs=1e-15) and eta == 0.0
    assert phi == pytest.approx(-np.sin(delta) / r0)
    phi_right = wheelset_creepages(v, 0.0, 0.0, 0.0, r0, delta, -l0, nominal_radius=r0)[2]
    assert phi_right == pytest.approx(np.sin(delta) / r0)
    eta_yaw = wheelset_creepages(v, 0.0, 1e-3, 0.0, r0, delta, l0, nominal_radius=r0)[1]
    assert eta_yaw == pytest.approx(-1e-3 / np.cos(delta))
    xi_big = wheelset_creepages(v, 0.0, 0.0, 0.0, r0 + 1e-3, delta, l0, nominal_radius=r0)[0]
    assert xi_big == pytest.approx(-1e-3 / r0)  # larger rolling radius: wheel surface lags
    with pytest.raises(VtcdError, match="nominal_radius"):
        wheelset_creepages(v, 0.0, 0.0, 0.0, r0, delta, l0)
