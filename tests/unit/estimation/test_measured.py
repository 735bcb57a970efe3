"""Measured input: CSV layout, units, and one-line errors for input that does not fit."""

import numpy as np
import pytest
import xarray as xr

from vtcd.estimation.measured import (MeasuredError, export_measured, on_records,
                                      parse_channel, read_measured)


def _run_like(n=200):
    x = np.arange(n) * 0.04
    rng = np.random.default_rng(0)
    ds = xr.Dataset(
        {"rail_displacement_z": (("time", "wheelset", "side"), 8e-4 + 1e-5 * rng.random((n, 4, 2))),
         "wheel_rail_force_z": (("time", "wheelset", "side"), 7e4 + 1e3 * rng.random((n, 4, 2))),
         "vehicle_position": (("time",), x)},
        coords={"time": np.arange(n) * 5e-4, "wheelset": [1, 2, 3, 4], "side": ["left", "right"]})
    return ds


def test_round_trip_keeps_values_and_names(tmp_path):
    ds = _run_like()
    p = export_measured(ds, tmp_path / "m.csv")
    m = read_measured(p)
    assert len(m.channels) == 16
    np.testing.assert_allclose(m.x, ds.vehicle_position.values)
    np.testing.assert_allclose(m.values["wheel_rail_force_z_w3_right"],
                               ds.wheel_rail_force_z.sel(wheelset=3, side="right"), rtol=1e-8)
    nc = tmp_path / "r.nc"
    ds.to_netcdf(nc)
    assert read_measured(nc).values.keys() == m.values.keys()


def _write(path, header, rows, comment=""):
    path.write_text(comment + header + "\n" + "\n".join(",".join(map(str, r)) for r in rows))
    return path


def test_units_comment_converts_to_si(tmp_path):
    rows = [[0.04 * i, 0.8, 70.0] for i in range(20)]
    p = _write(tmp_path / "u.csv", "x,rail_displacement_z_w1_left,wheel_rail_force_z_w1_left",
               rows, "# units: rail_displacement_z=mm, wheel_rail_force_z=kN\n")
    m = read_measured(p)
    assert m.values["rail_displacement_z_w1_left"][0] == pytest.approx(8e-4)
    assert m.values["wheel_rail_force_z_w1_left"][0] == pytest.approx(7e4)


def test_time_column_uses_the_speed(tmp_path):
    rows = [[5e-4 * i, 0.8] for i in range(20)]
    p = _write(tmp_path / "t.csv", "time,rail_displacement_z_w2_right", rows, "# units: mm\n")
    m = read_measured(p, speed=80.0)
    assert m.x[1] == pytest.approx(0.04)


@pytest.mark.parametrize("header,rows,comment,match", [
    ("x,rail_disp_w1_left", [[0.04 * i, 1.0] for i in range(20)], "", "not a channel name"),
    ("x,rail_displacement_z_w5_left", [[0.04 * i, 1.0] for i in range(20)], "", "w{1-4}"),
    ("x,rail_displacement_z_w1_left", [[0.04 * i, float("nan") if i == 3 else 1.0]
                                       for i in range(20)], "", "NaN"),
    ("x,wheel_rail_force_z_w1_left", [[0.04 * i, 1.0] for i in range(20)],
     "# units: mm\n", "does not fit"),
    ("x,rail_displacement_z_w1_left", [[0.04 * i, 1.0] for i in range(20)],
     "# units: furlong\n", "unknown unit"),
    ("x,rail_displacement_z_w1_left", [[0.04 * (20 - i), 1.0] for i in range(20)], "",
     "increase"),
    ("rail_displacement_z_w1_left", [[1.0] for i in range(20)], "", "position column"),
])
def test_bad_files_get_one_line_errors(tmp_path, header, rows, comment, match):
    p = _write(tmp_path / "bad.csv", header, rows, comment)
    with pytest.raises(MeasuredError, match=match) as info:
        read_measured(p)
    assert "\n" not in str(info.value)


def test_sampling_and_length_must_fit_the_config(tmp_path):
    coarse = _write(tmp_path / "c.csv", "x,rail_displacement_z_w1_left",
                    [[0.5 * i, 1e-3] for i in range(40)])
    with pytest.raises(MeasuredError, match="apart"):
        on_records(read_measured(coarse), np.linspace(0, 20, 500), 20.0, 0.65)
    long = _write(tmp_path / "l.csv", "x,rail_displacement_z_w1_left",
                  [[0.04 * i, 1e-3] for i in range(1000)])
    with pytest.raises(MeasuredError, match="line.length"):
        on_records(read_measured(long), np.linspace(0, 20, 500), 20.0, 0.65)


def test_channel_parsing():
    ch = parse_channel("wheel_rail_force_z_w3_right")
    assert (ch.variable, ch.wheelset, ch.side, ch.side_index) == ("wheel_rail_force_z", 3,
                                                                  "right", 1)


@pytest.mark.parametrize("header,value,units", [
    ("x,rail_displacement_z_w1_left", 0.8, "rail_displacement_z=mm"),     # 0.8 mm as 0.8 m
    ("x,wheel_rail_force_z_w2_right", 70.0, "wheel_rail_force_z=kN"),   # 70 kN as 70 N
])
def test_a_file_in_other_units_without_the_units_line_says_which_line_to_add(
        tmp_path, header, value, units):
    p = _write(tmp_path / "u.csv", header, [[0.04 * i, value] for i in range(20)])
    with pytest.raises(MeasuredError, match=f"add the line '# units: {units}'") as info:
        read_measured(p)
    assert "\n" not in str(info.value)
    # with the line the same file reads, in SI
    p = _write(tmp_path / "u.csv", header, [[0.04 * i, value] for i in range(20)],
               f"# units: {units}\n")
    got = next(iter(read_measured(p).values.values()))[0]
    assert got == pytest.approx(value * (1e-3 if "mm" in units else 1e3))


def test_a_pandas_index_column_is_ignored(tmp_path):
    pd = pytest.importorskip("pandas")
    x = np.arange(20) * 0.04
    df = pd.DataFrame({"x": x, "rail_displacement_z_w1_left": 8e-4 + 1e-6 * x})
    p = tmp_path / "p.csv"
    df.to_csv(p)                     # with the default index column: ",x,rail_..."
    m = read_measured(p)
    np.testing.assert_allclose(m.x, x)
    np.testing.assert_allclose(m.values["rail_displacement_z_w1_left"], 8e-4 + 1e-6 * x)


def test_a_variable_name_selects_all_its_channels(tmp_path):
    m = read_measured(export_measured(_run_like(), tmp_path / "m.csv"))
    got = m.select(["wheel_rail_force_z", "rail_displacement_z_w2_left"])
    assert [c.name for c in got.channels] == (
        ["rail_displacement_z_w2_left"]
        + [f"wheel_rail_force_z_w{w}_{s}" for w in (1, 2, 3, 4) for s in ("left", "right")])
    only = read_measured(export_measured(_run_like(), tmp_path / "d.csv", ["rail_displacement_z"]))
    with pytest.raises(MeasuredError, match="'wheel_rail_force_z' is not in"):
        only.select(["wheel_rail_force_z"])
