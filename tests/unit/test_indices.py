"""Ride and running-safety indices against answers worked out by hand."""

import math

import numpy as np
import pytest
import xarray as xr

from vtcd import indices as I
from vtcd.errors import VtcdError

FS = 200.0


def _sine(amplitude, f, duration=20.0, fs=FS, phase=0.3):
    t = np.arange(0.0, duration, 1.0 / fs)
    return amplitude * np.sin(2 * math.pi * f * t + phase)


# --- Sperling -------------------------------------------------------------------------------

def test_sperling_of_a_sinusoid_against_closed_form():
    a, f = 0.3, 2.0  # m/s^2, Hz; 2 Hz is an FFT line of a 20 s record
    a_cm = 100 * a
    F = 0.325 * f**2  # vertical, 0.5-5.9 Hz
    expected = 0.896 * (a_cm**3 * F / f) ** 0.1  # GB 5599, a in cm/s^2
    w = I.sperling_index(_sine(a, f), FS, "vertical")
    assert w == pytest.approx(expected, rel=1e-9)
    # the same number in the "3.57, m/s^2" form (3.57 is 0.896 * 100^0.3 rounded)
    assert w == pytest.approx(3.57 * (a**3 * F / f) ** 0.1, rel=1e-3)
    # 3.57 with cm/s^2 would be ~4x larger: guard against that mix-up
    assert 3.57 * (a_cm**3 * F / f) ** 0.1 > 3.9 * w


def test_sperling_amplitude_convention_and_record_length():
    f, amp = I.sperling_spectrum(_sine(0.5, 4.0, duration=10.0), FS)
    k = int(np.argmax(amp))
    assert f[k] == pytest.approx(4.0) and amp[k] == pytest.approx(0.5, rel=1e-12)
    w10 = I.sperling_index(_sine(0.5, 4.0, duration=10.0), FS)
    w40 = I.sperling_index(_sine(0.5, 4.0, duration=40.0), FS)
    assert w10 == pytest.approx(w40, rel=1e-9)


def test_vertical_and_lateral_weighting():
    a = 0.2
    # 2 Hz: F_v = 0.325 f^2, F_l = 0.8 f^2 -> ratio (0.8 / 0.325)^0.1
    wv = I.sperling_index(_sine(a, 2.0), FS, "vertical")
    wl = I.sperling_index(_sine(a, 2.0), FS, "lateral")
    assert wl / wv == pytest.approx((0.8 / 0.325) ** 0.1, rel=1e-9)
    # 10 Hz: F_v = 400 / f^2 = 4, F_l = 650 / f^2 = 6.5
    wv = I.sperling_index(_sine(a, 10.0), FS, "vertical")
    wl = I.sperling_index(_sine(a, 10.0), FS, "lateral")
    assert wv == pytest.approx(0.896 * ((100 * a) ** 3 * 4.0 / 10.0) ** 0.1, rel=1e-9)
    assert wl == pytest.approx(0.896 * ((100 * a) ** 3 * 6.5 / 10.0) ** 0.1, rel=1e-9)
    # 30 Hz: F = 1 for both
    assert I.sperling_index(_sine(a, 30.0), FS, "vertical") == pytest.approx(
        I.sperling_index(_sine(a, 30.0), FS, "lateral"), rel=1e-12)


def test_frequency_correction_branches():
    fv = I.frequency_correction([1.0, 5.0, 6.0, 19.0, 25.0], "vertical")
    np.testing.assert_allclose(fv, [0.325, 0.325 * 25, 400 / 36, 400 / 361, 1.0])
    fl = I.frequency_correction([1.0, 5.0, 6.0, 25.0, 27.0], "lateral")
    np.testing.assert_allclose(fl, [0.8, 0.8 * 25, 650 / 36, 650 / 625, 1.0])


def test_sperling_combines_lines_and_respects_the_band():
    w1 = I.sperling_index(_sine(0.2, 1.5), FS)
    w2 = I.sperling_index(_sine(0.1, 8.0), FS)
    both = I.sperling_index(_sine(0.2, 1.5) + _sine(0.1, 8.0, phase=1.0), FS)
    assert both == pytest.approx((w1**10 + w2**10) ** 0.1, rel=1e-9)
    assert I.sperling_index(_sine(0.2, 50.0), FS) == pytest.approx(0.0, abs=1e-3)
    assert I.sperling_index(_sine(0.2, 50.0), FS, band=(0.5, 60.0)) > 1.0


def test_sperling_segments_and_errors():
    x = _sine(0.3, 2.0, duration=22.0)
    seg = I.sperling_index_segments(x, FS, segment=5.0)
    assert seg.shape == (4,)
    np.testing.assert_allclose(seg, I.sperling_index(_sine(0.3, 2.0), FS), rtol=1e-9)
    with pytest.raises(VtcdError, match="direction"):
        I.sperling_index(x, FS, "longitudinal")
    with pytest.raises(VtcdError, match="segment"):
        I.sperling_index_segments(x[:100], FS, segment=5.0)
    with pytest.raises(VtcdError, match="NaN"):
        I.sperling_index(np.array([0.0, np.nan, 1.0]), FS)


def test_ride_grades():
    assert [I.ride_grade(w) for w in (2.4, 2.6, 2.9, 3.0, 3.1)] == [
        "excellent", "good", "acceptable", "acceptable", "not acceptable"]
    assert I.ride_grade(3.9, "freight") == "good"
    assert I.sperling_perception(3.1) == "strong, irregular, but still tolerable"
    with pytest.raises(VtcdError):
        I.ride_grade(2.0, "tram")


# --- running safety --------------------------------------------------------------------------

def test_derailment_coefficient_and_lift_off():
    Q = np.array([10.0, -20.0, 5.0, 3.0])
    P = np.array([100.0, 80.0, 0.0, -5.0])
    np.testing.assert_allclose(I.derailment_coefficient(Q, P), [0.1, 0.25, np.nan, np.nan])
    np.testing.assert_allclose(I.derailment_coefficient(Q, P, absolute=False)[:2], [0.1, -0.25])


def test_derailment_coefficient_running_mean():
    P = np.full(9, 100.0)
    Q = np.zeros(9)
    Q[4] = 60.0  # one-sample spike of Q/P = 0.6
    mean = I.derailment_coefficient(Q, P, window=3 / FS, fs=FS)
    np.testing.assert_allclose(mean[3:6], 0.2)
    assert mean[0] == 0 and mean[-1] == 0
    with pytest.raises(VtcdError, match="fs"):
        I.derailment_coefficient(Q, P, window=0.01)
    da = xr.DataArray(np.c_[Q, Q], dims=("time", "side"))
    out = I.derailment_coefficient(da, da + 100.0)
    assert isinstance(out, xr.DataArray) and out.dims == ("time", "side")


def test_unloading_rates():
    np.testing.assert_allclose(I.wheel_unloading_rate([60.0, 100.0, 0.0, 130.0], 100.0),
                               [0.4, 0.0, 1.0, -0.3])
    with pytest.raises(VtcdError):
        I.wheel_unloading_rate([1.0], 0.0)
    np.testing.assert_allclose(I.wheelset_unloading_rate([40.0, 50.0], [60.0, 50.0]), [0.2, 0.0])


def test_wheelset_lateral_force_and_prudhomme():
    # rail forces towards each field side: both rails pushed outwards by 1 and 3 kN give a net
    # 2 kN to the right; an inward 5 kN on the right rail and 2 kN outward on the left, 7 kN left
    np.testing.assert_allclose(I.wheelset_lateral_force([1.0, 2.0], [3.0, -5.0]), [2.0, -7.0])
    fy = xr.DataArray([[1.0, 3.0], [2.0, -5.0]], dims=("time", "side"),
                      coords={"side": ["left", "right"]})
    h = I.wheelset_lateral_force(fy.sel(side="left"), fy.sel(side="right"))
    np.testing.assert_allclose(h, [2.0, -7.0])
    # P0 = 170 kN static axle load: 10 + 170/3 = 66.67 kN
    assert I.prudhomme_limit(170e3) == pytest.approx(10e3 + 170e3 / 3)
    assert I.prudhomme_limit(170e3, alpha=0.85) == pytest.approx(0.85 * 66_666.667, rel=1e-6)
    with pytest.raises(VtcdError):
        I.prudhomme_limit(0.0)


# --- summary ---------------------------------------------------------------------------------

def _result_dataset():
    t = np.arange(0.0, 10.0, 1.0 / FS)
    n = t.size
    p_static = 80e3
    fz = np.full((n, 2, 2), p_static)
    fy = np.zeros((n, 2, 2))
    k = 500
    fz[k, 1, 0] = 40e3  # wheelset 1, left: unloaded to half
    fz[k, 1, 1] = 120e3
    fy[k, 1, 0] = 20e3  # Q/P = 0.5 there
    fy[k, 1, 1] = 10e3  # both rails pushed outwards: H = 10 - 20 = -10 kN
    acc_z = np.stack([_sine(0.3, 2.0, 10.0), _sine(0.1, 2.0, 10.0)], axis=1)
    acc_y = _sine(0.2, 10.0, 10.0)
    coords = {"time": t, "wheelset": [0, 1], "side": ["left", "right"],
              "position": ["front", "rear"]}
    return xr.Dataset(
        {"wheel_rail_force_z": (("time", "wheelset", "side"), fz, {"units": "N"}),
         "wheel_rail_force_y": (("time", "wheelset", "side"), fy, {"units": "N"}),
         "carbody_acceleration_z": (("time", "position"), acc_z, {"units": "m/s2"}),
         "carbody_acceleration_y": (("time",), acc_y, {"units": "m/s2"})},
        coords=coords, attrs={"static_wheel_load": p_static})


def test_summary_table_on_synthetic_dataset():
    ds = _result_dataset()
    s = I.summary_table(ds)
    assert s["max_wheel_rail_force_z"]["value"] == 120e3
    assert s["max_wheel_rail_force_z"]["units"] == "N"
    assert s["max_wheel_rail_force_y"]["value"] == 20e3
    qp = s["max_derailment_coefficient"]
    assert qp["value"] == pytest.approx(0.5) and qp["limit"] == 0.8
    assert qp["where"] == {"time": pytest.approx(500 / FS), "wheelset": 1, "side": "left"}
    ur = s["max_unloading_rate"]
    assert ur["value"] == pytest.approx(0.5) and "attribute" in ur["basis"]
    h = s["max_wheelset_lateral_force"]
    assert h["value"] == pytest.approx(10e3)
    assert h["limit"] == pytest.approx(10e3 + 160e3 / 3)
    assert h["utilisation"] == pytest.approx(10e3 / (10e3 + 160e3 / 3))
    assert s["lift_off_samples"]["value"] == 0
    front = 0.896 * (30.0**3 * 0.325 * 4 / 2) ** 0.1
    assert s["sperling_vertical[position=front]"]["value"] == pytest.approx(front, rel=1e-9)
    assert s["sperling_vertical[position=front]"]["grade"] == "excellent"
    assert "sperling_vertical[position=rear]" in s
    lateral = 0.896 * (20.0**3 * 6.5 / 10) ** 0.1
    assert s["sperling_lateral"]["value"] == pytest.approx(lateral, rel=1e-9)

    from rich.console import Console

    console = Console(record=True, width=120)
    console.print(I.summary_rich_table(s))
    text = console.export_text()
    assert "max_derailment_coefficient" in text and "kN" in text


def test_summary_skips_missing_and_checks_sign():
    ds = _result_dataset()
    only_acc = I.summary_table(ds[["carbody_acceleration_y"]])
    assert list(only_acc) == ["sperling_lateral"]
    no_attr = ds.copy()
    no_attr.attrs = {}
    est = I.summary_table(no_attr)["max_unloading_rate"]
    assert "estimate" in est["basis"] and est["value"] == pytest.approx(0.5, rel=1e-3)
    flipped = ds.assign(wheel_rail_force_z=-ds["wheel_rail_force_z"])
    with pytest.raises(VtcdError, match="compression"):
        I.summary_table(flipped)


def test_rich_summary_names_each_position_and_rounds_coordinates():
    from rich.console import Console

    from vtcd.indices import summary_rich_table

    summary = {
        "max_wheel_rail_force_z": {"value": 9e4, "units": "N",
                                   "where": {"time": 2.8320000000000003, "wheelset": 2}},
        "sperling_vertical[position=rear]": {"value": 1.2, "units": "1", "limit": 3.0,
                                             "grade": "excellent"},
    }
    console = Console(record=True, width=120)
    console.print(summary_rich_table(summary))
    text = console.export_text()
    assert "time=2.832," in text and "2.8320000000000003" not in text
    assert "excellent (position=rear)" in text and "90" in text
