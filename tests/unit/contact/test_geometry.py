"""Contact geometry of a wheelset on two rails, contact tables and equivalent conicity."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import fsolve

from vtcd.contact.geometry import (
    WheelsetGeometry,
    contact_table,
    equivalent_conicity,
    interp_uniform,
    numba_interp_uniform,
)
from vtcd.contact.profiles import Profile
from vtcd.contact.builtin_profiles import circular_rail, conical_wheel, rail_60e1, s1002
from vtcd.errors import VtcdError


@pytest.fixture(scope="module")
def s1002_60e1():
    shifts = np.linspace(-0.008, 0.008, 33)
    return contact_table(s1002(), rail_60e1(1 / 40), shifts)


# -- symmetry ----------------------------------------------------------------------------------


def test_centred_wheelset_gives_mirror_image_contacts(s1002_60e1):
    tab = s1002_60e1
    k = int(np.argmin(np.abs(tab.lateral_shift)))
    assert tab.lateral_shift[k] == 0.0
    assert abs(tab.roll[k]) < 1e-12 and abs(tab.vertical[k]) < 1e-12
    for name in ("contact_angle", "rolling_radius", "wheel_contact_y", "rail_contact_y",
                 "curvature_long", "curvature_lat"):
        left, right = getattr(tab, name)[:, k]
        assert left == pytest.approx(right, rel=1e-9, abs=1e-12), name
    # side-local coordinates are equal, so in the track frame Y_left = -Y_right
    y_left, y_right = tab.track_contact_y[0, k], -tab.track_contact_y[1, k]
    assert y_left == pytest.approx(-y_right, abs=1e-12)
    assert 0.7 < y_left < 0.8


def test_opposite_shifts_swap_the_sides(s1002_60e1):
    tab = s1002_60e1
    for name in ("contact_angle", "rolling_radius", "rail_contact_y", "curvature_lat"):
        arr = getattr(tab, name)
        np.testing.assert_allclose(arr[0], arr[1][::-1], rtol=1e-7, atol=1e-10, err_msg=name)
    np.testing.assert_allclose(tab.roll, -tab.roll[::-1], atol=1e-12)
    np.testing.assert_allclose(tab.rolling_radius_difference,
                               -tab.rolling_radius_difference[::-1], atol=1e-12)


def test_s1002_60e1_plausible(s1002_60e1):
    tab = s1002_60e1
    dr = tab.rolling_radius_difference
    assert np.all(np.diff(dr) >= -1e-9)  # Delta r grows with the shift to the left
    # flange contact at 8 mm, up to the 70-degree flank of S1002 (+ cant and roll)
    assert math.radians(50) < tab.contact_angle[0, -1] < math.radians(72)
    assert tab.contact_angle[1, -1] < 0.03  # the other wheel stays on its tread
    assert np.all(tab.curvature_long > 0) and np.all(tab.curvature_lat > 0)
    assert 0.1 < tab.equivalent_conicity(0.003) < 0.25


# -- cone on a small-radius rail: known answers -----------------------------------------------

LAMBDA, R_RAIL = 0.05, 0.005


@pytest.fixture(scope="module")
def cone_case():
    # gauge measured 1 mm below the top of an R5 rail: gauge point 3 mm inside the top (3-4-5)
    geo = WheelsetGeometry(gauge_height=0.001)
    wheel, rail = conical_wheel(LAMBDA), circular_rail(R_RAIL)
    shifts = np.linspace(-0.006, 0.006, 13)
    return geo, wheel, rail, shifts


def test_cone_without_roll_gives_2_lambda_y(cone_case):
    geo, wheel, rail, shifts = cone_case
    tab = contact_table(wheel, rail, shifts, geo, include_roll=False)
    np.testing.assert_allclose(tab.rolling_radius_difference, 2 * LAMBDA * shifts, atol=1e-12)
    assert np.all(tab.roll == 0.0)
    assert tab.equivalent_conicity(0.005) == pytest.approx(LAMBDA, rel=1e-9)
    np.testing.assert_allclose(tab.contact_angle, math.atan(LAMBDA), atol=1e-6)
    # Hertz A = cos(delta_w) / (2 r), B = (0 + 1/R_rail) / 2
    np.testing.assert_allclose(tab.curvature_long,
                               math.cos(math.atan(LAMBDA)) / (2 * tab.rolling_radius), rtol=1e-12)
    np.testing.assert_allclose(tab.curvature_lat, 0.5 / R_RAIL, rtol=1e-4)


def _exact_cone_on_circle(geo: WheelsetGeometry, y: float) -> tuple[float, float]:
    """Roll and Delta r of a cone on circular rails by line-circle tangency (both sides)."""
    b, r0 = geo.wheel_offset, geo.nominal_radius
    centre = np.array([geo.gauge / 2 + 0.003, R_RAIL])  # side-local (lateral, down)

    def point(phi, h, s, u):
        r = r0 - LAMBDA * u
        return np.array([s * y + (b + u) * math.cos(phi) + s * r * math.sin(phi),
                         -h - s * (b + u) * math.sin(phi) + r * math.cos(phi)])

    def distance_and_u(phi, h, s):
        p0, p1 = point(phi, h, s, 0.0), point(phi, h, s, 1.0)
        t = (p1 - p0) / np.linalg.norm(p1 - p0)
        along = float(np.dot(centre - p0, t))
        return float(np.linalg.norm(centre - p0 - along * t)), along / np.linalg.norm(p1 - p0)

    def eqs(x):
        return [distance_and_u(x[0], x[1], s)[0] - R_RAIL for s in (1.0, -1.0)]

    phi, h = fsolve(eqs, [0.0, r0], xtol=1e-13)
    u_left, u_right = distance_and_u(phi, h, 1.0)[1], distance_and_u(phi, h, -1.0)[1]
    return phi, LAMBDA * (u_right - u_left)


def test_cone_with_roll_matches_exact_solution(cone_case):
    geo, wheel, rail, shifts = cone_case
    tab = contact_table(wheel, rail, shifts, geo)
    for k, y in enumerate(shifts):
        phi, dr = _exact_cone_on_circle(geo, float(y))
        assert tab.roll[k] == pytest.approx(phi, abs=1e-10)
        assert tab.rolling_radius_difference[k] == pytest.approx(dr, abs=1e-10)
    # the roll lets the contact run further towards the flange: about lambda / (1 - lambda r0/b)
    expected = LAMBDA / (1 - LAMBDA * geo.nominal_radius / geo.wheel_offset)
    assert tab.equivalent_conicity(0.005) == pytest.approx(expected, rel=3e-3)
    # track-frame contact angle = wheel-profile angle + roll on the left, - roll on the right
    delta_w = -np.arctan(wheel.slope(tab.wheel_contact_y))
    np.testing.assert_allclose(tab.contact_angle[0], delta_w[0] + tab.roll, atol=1e-6)
    np.testing.assert_allclose(tab.contact_angle[1], delta_w[1] - tab.roll, atol=1e-6)


# -- EN 15302 reference case -------------------------------------------------------------------
# EN 15302:2021, Annex I: wheel A (I.2) and rail A (I.7, 60E1 at 1:20, coordinates in mm,
# z downwards); Annex J.2: Delta r, Annex K.2: equivalent conicity with its tolerance window.
# Values as transcribed in the rohrbecka/EN15302 package (Sources/EN15302/Profiles, ValidationData).


def _circle(y, a, radius, centre, sign):
    return a + sign * np.sqrt(np.maximum(radius**2 - (y - centre) ** 2, 0.0))


def _en15302_rail_a(y):
    return np.select(
        [y < -23.2401, y < -7.8749, y < 13.0989, y < 28.6709, y <= 39.2705],
        [_circle(y, 15.899044, 13, -19.63949, -1), _circle(y, 80.277908, 80, -1.0825, -1),
         _circle(y, 299.48349, 300, 17.5966, -1), _circle(y, 79.508225, 80, 14.29829, -1),
         _circle(y, 13.598369, 13, 26.33535, -1)])


def _en15302_wheel_a(y):
    return np.select(
        [y < -62.7647, y < -49.6625, y < -39.7645, y < -38.7372, y < -29.4591, y < -10.8749,
         y < 18.4173, y < 30, y < 60, y <= 65],
        [_circle(y, 9.51926, 20.5, -49.5, 1), _circle(y, 16.00065, 12, -55, 1),
         _circle(y, 8.83556, 20, -58.5583, 1), -93.57685 - 2.7475 * y,
         _circle(y, 17.64215, 14, -25.5816, -1), _circle(y, 97.16493, 96.76055, -2.6594, -1),
         _circle(y, 344.50806, 345, 18.4173, -1), -0.49194 + 0 * y, 1.50804 - 0.066666 * y,
         57.50808 - y])


EN15302_DELTA_R = {  # Annex J.2, mm
    0.5: 0.116, 1.0: 0.259, 1.5: 0.442, 2.0: 0.667, 2.5: 0.934, 3.0: 1.243, 3.5: 1.534,
    4.5: 2.379, 5.0: 2.936, 5.5: 3.584, 6.0: 4.327, 6.5: 6.515, 6.8: 10.940,
}
EN15302_CONICITY = {  # Annex K.2: amplitude mm -> (reference, tolerance window)
    1.0: (0.125, 0.075, 0.175), 2.0: (0.155, 0.105, 0.205), 3.0: (0.188, 0.138, 0.238),
    4.0: (0.216, 0.166, 0.266), 5.0: (0.254, 0.204, 0.304), 6.0: (0.303, 0.253, 0.353),
    6.4: (0.332, 0.282, 0.382), 6.8: (0.425, 0.375, 0.475),
}


def test_en15302_wheel_a_rail_a_reference_results():
    yr, yw = np.linspace(-32.6, 39.27, 1500), np.linspace(-69.5, 65.0, 6000)
    rail = Profile(yr * 1e-3, _en15302_rail_a(yr) * 1e-3, "rail", "EN15302 rail A")
    wheel = Profile(yw * 1e-3, _en15302_wheel_a(yw) * 1e-3, "wheel", "EN15302 wheel A")
    # gauge 1435 mm at 14 mm below the profile's z = 0 line; flange back 1360 mm; no roll
    geo = WheelsetGeometry(nominal_radius=0.46, gauge_reference="origin")
    tab = contact_table(wheel, rail, np.linspace(-0.0074, 0.0074, 149), geo, include_roll=False)
    for y_mm, ref in EN15302_DELTA_R.items():
        for sign in (1.0, -1.0):
            dr = np.interp(sign * y_mm * 1e-3, tab.lateral_shift, tab.rolling_radius_difference)
            # measured <= 0.6 um, 1.5 um at 3.0 mm where the contact sits on a profile kink
            assert dr * 1e3 == pytest.approx(sign * ref, abs=3e-3), y_mm
    for amp, (ref, low, high) in EN15302_CONICITY.items():
        value = float(tab.equivalent_conicity(amp * 1e-3))
        assert low <= value <= high, amp
        if amp <= 6.0:
            assert value == pytest.approx(ref, abs=4e-3), amp  # measured <= 0.003


# -- two-point contact -------------------------------------------------------------------------


def test_two_point_contact_reports_the_second_point():
    """A wheel with two equal bumps (u = -10 and +10 mm) on a flat-topped rail."""
    u = np.linspace(-0.015, 0.015, 601)
    wheel = Profile(u, -1e-4 * np.cos(2 * np.pi * u / 0.02), "wheel", "two bumps")
    v = np.linspace(-0.040, 0.040, 801)
    rail = Profile(v, 1e3 * np.maximum(np.abs(v) - 0.03, 0.0) ** 3, "rail", "flat top")
    # wheel-profile origin over the rail-profile origin: gauge point 34.64 mm inside the origin
    y_gauge = 0.03 + (1e-4 / 1e3) ** (1 / 3)
    geo = WheelsetGeometry(gauge=1.5, gauge_height=1e-4, flange_back_y=-0.05,
                           flange_back=2 * (0.75 + y_gauge - 0.05))
    tab = contact_table(wheel, rail, np.linspace(-0.002, 0.002, 5), geo)
    assert np.all(tab.has_secondary)
    assert np.all(np.abs(tab.secondary["gap"]) < 1e-9)
    pairs = np.sort(np.stack([tab.wheel_contact_y, tab.secondary["wheel_contact_y"]]), axis=0)
    np.testing.assert_allclose(pairs[0], -0.010, atol=1e-6)
    np.testing.assert_allclose(pairs[1], 0.010, atol=1e-6)
    single = contact_table(wheel, rail, [0.0], geo, two_point_tol=0.0)
    assert not np.any(single.has_secondary)


# -- interpolation -----------------------------------------------------------------------------


def test_interpolation_linear_and_numba(cone_case):
    geo, wheel, rail, shifts = cone_case
    tab = contact_table(wheel, rail, shifts, geo)
    at_nodes = tab.interpolate(shifts)
    np.testing.assert_allclose(at_nodes.contact_angle, tab.contact_angle, atol=1e-15)
    mid = tab.interpolate(0.5 * (shifts[3] + shifts[4]))
    np.testing.assert_allclose(mid.rolling_radius,
                               0.5 * (tab.rolling_radius[:, 3] + tab.rolling_radius[:, 4]))
    assert tab.interpolate(1.0).roll == pytest.approx(tab.roll[-1])  # clamped
    cubic = tab.interpolate(0.0025, kind="cubic")
    assert cubic.roll == pytest.approx(tab.interpolate(0.0025).roll, rel=1e-3)

    y0, dy, data = tab.kernel_arrays()
    assert data.shape == (len(tab.kernel_rows), shifts.size)
    i_dr = tab.kernel_rows.index("rolling_radius_left")
    jit = numba_interp_uniform()
    for y in (-0.0061, -0.0023, 0.0, 0.00137, 0.0059, 0.01):
        out_py, out_nb = np.empty(data.shape[0]), np.empty(data.shape[0])
        interp_uniform(y0, dy, data, y, out_py)
        jit(y0, dy, data, y, out_nb)
        np.testing.assert_allclose(out_nb, out_py, rtol=0, atol=0)
        assert out_py[i_dr] == pytest.approx(float(tab.interpolate(y).rolling_radius[0]))


def test_kernel_arrays_need_uniform_grid(cone_case):
    geo, wheel, rail, _ = cone_case
    tab = contact_table(wheel, rail, [-0.002, 0.0, 0.001], geo, include_roll=False)
    with pytest.raises(VtcdError, match="uniform shift grid"):
        tab.kernel_arrays()
    with pytest.raises(VtcdError, match="kind 'spline'"):
        tab.interpolate(0.0, kind="spline")


# -- equivalent conicity -----------------------------------------------------------------------


def test_harmonic_conicity_of_a_cubic_delta_r():
    y = np.linspace(-0.01, 0.01, 20001)
    c = 5e3  # Delta r = c y^3  ->  tan(gamma_e) = 3 c a^2 / 8
    amps = np.array([0.002, 0.004, 0.008])
    np.testing.assert_allclose(equivalent_conicity(y, c * y**3, amps), 3 * c * amps**2 / 8,
                               rtol=1e-6)
    assert equivalent_conicity(y, c * y**3, 0.004, "secant") == pytest.approx(c * 0.004**2 / 2)


def test_conicity_input_errors():
    y = np.linspace(-0.004, 0.006, 11)
    with pytest.raises(VtcdError, match=r"must be in \(0, 0.004\] m"):
        equivalent_conicity(y, 0.3 * y, 0.005)
    with pytest.raises(VtcdError, match="same length"):
        equivalent_conicity(y, y[:-1], 0.001)
    with pytest.raises(VtcdError, match="method 'klingel'"):
        equivalent_conicity(y, y, 0.001, "klingel")


# -- validation --------------------------------------------------------------------------------


def test_geometry_and_table_validation(cone_case):
    geo, wheel, rail, _ = cone_case
    with pytest.raises(VtcdError, match=r"gauge = 1435.0 m is outside the plausible range"):
        WheelsetGeometry(gauge=1435.0)
    with pytest.raises(VtcdError, match="flange_back = 1.44 m must be smaller than the gauge"):
        WheelsetGeometry(flange_back=1.44)
    with pytest.raises(VtcdError, match="gauge_reference = 'middle'"):
        WheelsetGeometry(gauge_reference="middle")
    with pytest.raises(VtcdError, match="strictly increasing"):
        contact_table(wheel, rail, [0.001, 0.0], geo)
    with pytest.raises(VtcdError, match=r"beyond \+-0.05 m; shifts are in m"):
        contact_table(wheel, rail, [5.0], geo)
    with pytest.raises(VtcdError, match="wheel must be a wheel profile"):
        contact_table(rail, rail, [0.0], geo)
    with pytest.raises(VtcdError, match="rail must be a Profile"):
        contact_table(wheel, "60e1", [0.0], geo)
    with pytest.raises(VtcdError, match="wheel leaves the rail"):
        contact_table(wheel, rail, [0.045], geo)


# -- command line ------------------------------------------------------------------------------


def test_cli_json_and_plot(tmp_path):
    from click.testing import CliRunner

    from vtcd.cli.contact_geometry import geometry

    png = tmp_path / "geo.png"
    res = CliRunner().invoke(geometry, ["--shift=-0.004:0.004:0.001", "--json", "--plot",
                                        str(png)])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert len(out["lateral_shift"]) == 9
    for key in ("contact_angle", "rolling_radius", "rail_contact_y", "wheel_contact_y"):
        assert len(out[key]["left"]) == len(out[key]["right"]) == 9
    assert out["contact_angle"]["left"][4] == pytest.approx(out["contact_angle"]["right"][4])
    assert 0.1 < out["equivalent_conicity"] < 0.25
    assert png.stat().st_size > 10_000

    res = CliRunner().invoke(geometry, ["--shift", "-0.002:0.002:0.001"])
    assert res.exit_code == 0 and "equivalent conicity at 3 mm" in res.output
    assert "n/a" in res.output
    res = CliRunner().invoke(geometry, ["--shift", "0.01:-0.01:0.001"])
    assert isinstance(res.exception, VtcdError) and "MAX > MIN" in str(res.exception)
