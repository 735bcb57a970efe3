"""Wheel and rail profiles: readers, built-in standard profiles, validation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from vtcd.contact.profiles import (
    Profile,
    load_profile,
    longest_monotone_run,
    read_simpack,
    read_text,
    write_simpack,
)
from vtcd.contact.builtin_profiles import (
    HEAD_60E1,
    builtin_profile,
    circular_rail,
    rail_60e1,
    rail_chn60,
    s1002,
)
from vtcd.errors import VtcdError

PROFILES = Path(__file__).resolve().parents[2] / "data" / "profiles"
MBENCH_WHEEL = PROFILES / "MBench_S1002_v3.prw"
MBENCH_RAIL = PROFILES / "MBench_UIC60_v3.prr"


# -- built-in profiles -------------------------------------------------------------------------


def test_s1002_known_points():
    w = s1002()
    assert w.kind == "wheel"
    assert w(0.0) == pytest.approx(0.0, abs=1e-12)  # tread datum
    # flange height 28 mm: top of section G, circle R12 centred at y = -55 mm, z = 16 mm
    assert w(-0.055) == pytest.approx(0.028, abs=1e-9)
    assert float(np.max(w(np.linspace(-0.07, 0.0, 7001)))) == pytest.approx(0.028, abs=1e-7)
    # section A, the 1:15 field-side chamfer line: z = 1.364323640 - y/15 (mm)
    assert w(0.050) == pytest.approx((1.364323640 - 50 * 0.066666667) * 1e-3, abs=1e-9)
    # section E: straight 70-degree flank, slope -2.747477419
    assert w.slope(-0.039) == pytest.approx(-2.747477419, rel=1e-3)


def test_s1002_sections_join():
    from vtcd.contact.builtin_profiles import _S1002_BOUNDS, _s1002_mm

    inner = np.array(_S1002_BOUNDS[1:-1])
    jumps = np.abs(_s1002_mm(inner + 1e-9) - _s1002_mm(inner - 1e-9))
    assert jumps.max() < 5e-4  # mm; measured 0.12 um (at y = -35 mm)


def test_60e1_head_arcs_and_width():
    r = rail_60e1(inclination=0.0)
    assert r.top()[1] == pytest.approx(0.0, abs=1e-12)
    assert r.top()[0] == pytest.approx(0.0, abs=1e-6)
    radii = 1.0 / r.curvature(np.array([0.0, 0.005, 0.018, -0.018, 0.034, -0.034]))
    np.testing.assert_allclose(radii, [0.3, 0.3, 0.08, 0.08, 0.013, 0.013], rtol=2e-3)
    # EN 13674-1: 72 mm head, where the R13 arcs meet the 1:20 flanks
    assert 2 * HEAD_60E1.head_half_width() == pytest.approx(72.0, abs=0.01)
    assert r.gauge_point(0.014) == pytest.approx(-0.03598, abs=2e-5)


def test_inclination_tilts_towards_track_centre():
    flat, canted = rail_60e1(0.0), rail_60e1(1 / 40)
    y_top, z_top = canted.top()
    # the crown summit moves towards the field side by R300 * 1/40 = 7.5 mm
    assert y_top == pytest.approx(0.3 * math.sin(math.atan(1 / 40)), abs=2e-5)
    assert z_top == pytest.approx(0.0, abs=1e-12)
    assert canted.gauge_point() > flat.gauge_point()  # gauge face leans in, point moves out


def test_chn60_radii_and_width():
    r = rail_chn60(inclination=0.0)
    radii = 1.0 / r.curvature(np.array([0.0, 0.018, 0.0345]))
    np.testing.assert_allclose(radii, [0.3, 0.08, 0.013], rtol=3e-3)
    assert float(r.y_max - r.y_min) > 0.073  # 73 mm head plus the flanks


def test_builtin_names():
    assert builtin_profile("S1002").kind == "wheel"
    assert builtin_profile("uic60").name == "60e1"
    assert load_profile("chn60", "rail", inclination=0.05).meta["inclination"] == 0.05
    with pytest.raises(VtcdError, match="unknown built-in profile 'p99'"):
        builtin_profile("p99")
    with pytest.raises(VtcdError, match="is a rail profile, not a wheel"):
        load_profile("60e1", "wheel")
    with pytest.raises(VtcdError, match="rail inclination"):
        rail_60e1(1.5)


# -- against the Manchester-benchmark files ----------------------------------------------------


def test_builtin_s1002_matches_mbench_file():
    mb, w = read_simpack(MBENCH_WHEEL), s1002()
    yy = np.linspace(-0.060, 0.060, 4001)  # flange and tread
    assert np.max(np.abs(mb(yy) - w(yy))) < 2e-6  # measured 0.75 um
    yy = np.linspace(mb.y_min, 0.060, 4001)  # including the steep flange back
    assert np.max(np.abs(mb(yy) - w(yy))) < 2e-5  # measured 10.5 um


def test_builtin_60e1_matches_mbench_file():
    """Aligned as the contact geometry places rails: gauge point and top."""
    mb, r = read_simpack(MBENCH_RAIL), rail_60e1(1 / 40)
    g_mb, g_r = mb.gauge_point(), r.gauge_point()
    assert g_mb - mb.top()[0] == pytest.approx(g_r - r.top()[0], abs=5e-5)
    # running band: gauge point (43 mm inside the top) to the field-side R13 corner (26 mm out)
    yy = np.linspace(g_mb, mb.top()[0] + 0.026, 3001)
    dev = (mb(yy) - mb.top()[1]) - (r(yy - g_mb + g_r) - r.top()[1])
    assert np.max(np.abs(dev)) < 6e-5  # measured 47 um (R80 and R13 parts; crown < 1 um)


# -- SIMPACK and text files --------------------------------------------------------------------


def test_read_mbench_files():
    w, r = read_simpack(MBENCH_WHEEL), read_simpack(MBENCH_RAIL)
    assert (w.kind, r.kind) == ("wheel", "rail")
    assert w.y.size == 399 and r.y.size == 495
    # mm -> m and mirror.y: the flange (z = 28 mm at |y| = 54 mm in the file) is at y < 0
    assert w.y_min == pytest.approx(-0.069612628) and w.y_max == pytest.approx(0.060)
    assert w(-0.054117749) == pytest.approx(0.027967524, abs=1e-9)
    assert r.y_min == pytest.approx(-0.043704898) and r.y_max == pytest.approx(0.030595912)
    assert r.meta["comment"].startswith("UIC60 rail profile v3")


def _simpack_text(points, **opts) -> str:
    keys = "\n".join(f"    {k.replace('_', '.')} = {v}   ! comment" for k, v in opts.items())
    rows = "\n".join(f"{a:.9e}\t{b:.9e}\t1.0" for a, b in points)
    return (
        "! test file\n  header.begin\n    version = 1\n    type = 1   ! wheel\n  header.end\n"
        f"  spline.begin\n    comment = 'a ! test'\n{keys}\n    point.begin\n    ! y z w\n"
        f"!1.0 2.0\n{rows}\n    point.end\n  spline.end\n"
    )


def test_simpack_header_operations_round_trip(tmp_path):
    y_mm = np.linspace(-60.0, 60.0, 41)
    z_mm = 0.001 * y_mm**2 - 0.03 * y_mm
    pts = list(zip(y_mm, z_mm))
    # file holds y towards the flange, z upwards, in reverse order, shifted and rotated
    rot = 0.01
    path = tmp_path / "w.prw"
    path.write_text(_simpack_text(pts, shift_y=2.0, shift_z=-1.0, rotate=rot, mirror_y=1,
                                  mirror_z=1, inversion=1, units_len_f=1000.0,
                                  units_ang_f=1.0))
    prof = read_simpack(path)
    ys, zs = y_mm + 2.0, z_mm - 1.0  # SIMPACK order: shift, rotate, mirror, invert, unit
    yr = math.cos(rot) * ys - math.sin(rot) * zs
    zr = math.sin(rot) * ys + math.cos(rot) * zs
    exp_y, exp_z = -yr * 1e-3, -zr * 1e-3
    order = np.argsort(exp_y)
    np.testing.assert_allclose(prof.y, exp_y[order], atol=1e-12)
    np.testing.assert_allclose(prof.z, exp_z[order], atol=1e-12)
    assert prof.kind == "wheel" and prof.meta["comment"] == "a ! test"

    out = tmp_path / "copy.prw"
    write_simpack(prof, out)
    again = read_simpack(out)
    np.testing.assert_allclose(again.y, prof.y, atol=1e-15)
    np.testing.assert_allclose(again.z, prof.z, atol=1e-15)


def test_simpack_units_degrees_and_metres(tmp_path):
    pts = [(y, 0.0) for y in np.linspace(-0.05, 0.05, 11)]
    path = tmp_path / "r.prr"
    path.write_text(_simpack_text(pts, rotate=90.0 / 40.0, units_len_f=1.0,
                                  units_ang_f=180.0 / math.pi).replace("type = 1", "type = 0"))
    prof = read_simpack(path)
    assert prof.kind == "rail"
    np.testing.assert_allclose(prof.slope(prof.y), math.tan(math.radians(90 / 40)), rtol=1e-9)


def test_simpack_bounds(tmp_path):
    pts = [(y, y**2) for y in np.linspace(-50.0, 50.0, 101)]
    path = tmp_path / "b.prw"
    path.write_text(_simpack_text(pts, bound_y_min=-20.0, bound_y_max=30.0, bound_z_min=0.0,
                                  bound_z_max=400.0))
    prof = read_simpack(path)
    assert prof.y_min == pytest.approx(-0.020) and prof.y_max == pytest.approx(0.030)
    assert prof.z.max() == pytest.approx(0.400)


def test_read_text_mm_and_mirrors(tmp_path):
    path = tmp_path / "rail.txt"
    ys = np.linspace(-30, 30, 25)
    path.write_text("# y z\ny_mm,z_mm\n" + "".join(f"{a}, {-(a**2) / 600}\n" for a in ys))
    prof = read_text(path, "rail", mirror_y=True, mirror_z=True)
    np.testing.assert_allclose(prof.y, np.sort(-ys) * 1e-3)
    np.testing.assert_allclose(prof(0.01), 0.01**2 / 0.6, rtol=1e-9)
    again = tmp_path / "again.txt"
    again.write_text(prof.to_text())
    np.testing.assert_allclose(read_text(again, "rail").z, prof.z, atol=1e-15)


def test_load_profile_dispatch(tmp_path):
    path = tmp_path / "w.dat"
    path.write_text("".join(f"{a} {-a / 20}\n" for a in range(-40, 61, 5)))
    assert load_profile(str(path), "wheel").slope(0.0) == pytest.approx(-0.05, rel=1e-9)
    with pytest.raises(VtcdError, match="neither a file nor a built-in"):
        load_profile(str(tmp_path / "missing.prw"), "wheel")


# -- validation --------------------------------------------------------------------------------


def test_profile_validation_messages():
    y = np.linspace(-0.03, 0.03, 11)
    with pytest.raises(VtcdError, match="too few"):
        Profile(y[:3], y[:3], "wheel")
    folded = np.r_[y[:6], y[4:]]
    with pytest.raises(VtcdError, match="strictly monotone.*reverses at y = 0.0000 mm"):
        Profile(folded, np.zeros_like(folded), "rail")
    with pytest.raises(VtcdError, match="NaN or inf"):
        Profile(y, np.r_[np.nan, y[1:]], "rail")
    with pytest.raises(VtcdError, match="must be in m"):
        Profile(y * 1e3, y, "rail", "mm-data")
    with pytest.raises(VtcdError, match="kind 'tyre'"):
        Profile(y, y, "tyre")
    with pytest.raises(VtcdError, match="equal lengths"):
        Profile(y, y[:-1], "rail")
    with pytest.raises(VtcdError, match="applies to rail profiles"):
        s1002().gauge_point()
    with pytest.raises(VtcdError, match="does not reach 14 mm below"):
        circular_rail(0.3, half_width=0.03).gauge_point()


def test_reader_errors(tmp_path):
    bad = tmp_path / "x.prr"
    bad.write_text("  spline.begin\n    units.len.f = 1000\n  spline.end\n")
    with pytest.raises(VtcdError, match="no point.begin"):
        read_simpack(bad)
    wheel_file = tmp_path / "w.prw"
    wheel_file.write_text(_simpack_text([(float(a), 0.0) for a in range(-30, 31, 5)]))
    with pytest.raises(VtcdError, match="is a wheel profile.*rail profile was asked"):
        read_simpack(wheel_file, "rail")
    fold = tmp_path / "f.prw"
    pts = [(float(a), 0.0) for a in range(-30, 31, 5)] + [(25.0, 1.0)]
    fold.write_text(_simpack_text(pts))
    with pytest.raises(VtcdError, match="trim_foldback=True"):
        read_simpack(fold)
    assert read_simpack(fold, trim_foldback=True).y.size == 13


def test_longest_monotone_run():
    y, z = longest_monotone_run([0, 1, 2, 1.5, 3, 4, 5, 6], np.arange(8.0))
    np.testing.assert_array_equal(y, [1.5, 3, 4, 5, 6])
    np.testing.assert_array_equal(z, [3, 4, 5, 6, 7])


def test_wheel_with_its_flange_on_the_field_side_is_refused(tmp_path):
    wheel = s1002()
    good = tmp_path / "s1002.txt"
    good.write_text("\n".join(f"{a * 1e3:.6f} {b * 1e3:.6f}" for a, b in zip(wheel.y, wheel.z)))
    assert load_profile(good, "wheel").z.max() == pytest.approx(wheel.z.max())
    bad = tmp_path / "mirrored.txt"
    bad.write_text("\n".join(f"{-a * 1e3:.6f} {b * 1e3:.6f}" for a, b in zip(wheel.y, wheel.z)))
    with pytest.raises(VtcdError, match="flange .* lies on the field side; .* mirror y"):
        load_profile(bad, "wheel")
    with pytest.raises(VtcdError, match="rail's top .* not above both ends"):
        load_profile(bad, "rail")  # a wheel is not rail-shaped either
    assert load_profile(MBENCH_WHEEL, "wheel").z.max() > 0.02


def _write_mm(path, y, z):
    path.write_text("\n".join(f"{a * 1e3:.6f} {b * 1e3:.6f}" for a, b in zip(y, z)))
    return path


def test_rail_upside_down_or_mirrored_is_refused(tmp_path):
    rail = rail_60e1(1 / 40)  # inclined towards the track centre: top 7.5 mm field-side
    good = load_profile(_write_mm(tmp_path / "r.txt", rail.y, rail.z), "rail")
    assert good.top()[0] == pytest.approx(rail.top()[0], abs=1e-5)
    assert load_profile(MBENCH_RAIL, "rail").top()[1] == pytest.approx(0.0, abs=1e-4)
    assert load_profile(_write_mm(tmp_path / "u.txt", rail_60e1(0.0).y, rail_60e1(0.0).z),
                        "rail").y.size > 0  # an upright rail is symmetric: accepted
    with pytest.raises(VtcdError, match="not above both ends .* mirror z"):
        load_profile(_write_mm(tmp_path / "up.txt", rail.y, -rail.z), "rail")
    with pytest.raises(VtcdError, match="7.1 mm on the gauge side .* mirror y"):
        load_profile(_write_mm(tmp_path / "m.txt", -rail.y, rail.z), "rail")
    with pytest.raises(VtcdError, match="not above both ends"):
        load_profile(_write_mm(tmp_path / "f.txt", rail.y, 0 * rail.z), "rail")
