"""The hunting scan: limit-cycle detection on known signals, its inputs, and (slow) a tiny scan
of the coupled model without yaw dampers."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from vtcd.cli.vehicle import group as vehicle_cli
from vtcd.coupled.simulation import RunSettings
from vtcd.errors import ModelError, VtcdError
from vtcd.vehicle.hunting import ScanSettings, limit_cycle


def test_limit_cycle_of_a_sine_and_of_a_decaying_oscillation():
    t = np.arange(0.0, 4.0, 1e-3)
    amp, freq, hunting = limit_cycle(3e-3 * np.sin(2 * np.pi * 5.3 * t), t)
    assert amp == pytest.approx(3e-3, rel=1e-3)
    assert freq == pytest.approx(5.3, rel=2e-2)
    assert hunting
    decaying = 3e-3 * np.exp(-t) * np.sin(2 * np.pi * 5.3 * t)
    assert not limit_cycle(decaying, t)[2]
    assert not limit_cycle(1e-4 * np.sin(2 * np.pi * 5.3 * t), t)[2]  # too small to count


def test_scan_inputs_are_checked():
    with pytest.raises(VtcdError, match="speeds"):
        ScanSettings(speeds=(400.0,))
    with pytest.raises(VtcdError, match="offsets"):
        ScanSettings(speeds=(80.0,), offsets=(6e-3, 1e-3))
    with pytest.raises(ModelError, match=r"outside \[1, 150\]"):
        RunSettings(speed=200.0)
    assert RunSettings(speed=200.0, max_speed=300.0).speed == 200.0
    bad = CliRunner().invoke(vehicle_cli, ["hunting", "--offsets", "6"])
    assert bad.exit_code == 2 and "--offsets" in bad.output
    with pytest.raises(VtcdError, match=r"offsets \(0.5, 9.5\) mm"):
        ScanSettings(speeds=(80.0,), offsets=(0.5e-3, 9.5e-3))


def test_the_largest_offset_given_in_mm_is_accepted():
    """9 mm, the documented limit, read from the command line as 9 / 1000 m."""
    from vtcd.cli.vehicle import _numbers

    offsets = tuple(_numbers("0.5,9", "--offsets", 1000))
    assert ScanSettings(speeds=(80.0,), offsets=offsets).offsets[1] == 0.009


@pytest.mark.slow
def test_tiny_scan_without_yaw_dampers_hunts_from_the_large_offset(tmp_path):
    """Without yaw dampers the large offset keeps hunting at 75 m/s, and every motion dies
    out at 45 m/s, well below the linear critical speed (about 88 m/s at 3 mm)."""
    out = tmp_path / "scan.nc"
    res = CliRunner().invoke(vehicle_cli, ["hunting", "--set", "yaw_damper.damping=0",
                                           "--speeds", "45,75", "--length", "150",
                                           "-o", str(out), "--plot", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output)
    assert doc["onset_large_offset"] == 75.0
    assert 80.0 < doc["linear_critical_speed"] < 95.0
    import xarray as xr

    ds = xr.open_dataset(out)
    hunt = ds["hunting"].values
    assert hunt[1, 1] == 1 and hunt[:, 0].sum() == 0
    assert hunt[2, 1] == 1 and doc["nonlinear_critical_speed"] == 75.0  # continued from 75
    assert 1e-3 < float(ds["amplitude"].values[1, 1]) < 9e-3
    assert 3.0 < float(ds["frequency"].values[1, 1]) < 9.0
    assert out.with_suffix(".png").stat().st_size > 1000


@pytest.mark.slow
def test_a_continued_run_starts_where_the_one_before_stopped():
    """At one speed, a run started from another run's final lateral state goes on with the
    same wheelset displacement and velocity (velocities carried, not only positions)."""
    from vtcd.cli.vehicle import load_tables, load_vehicle_params
    from vtcd.config import RunConfig
    from vtcd.vehicle import build_vehicle
    from vtcd.vehicle.hunting import run_speed

    veh = build_vehicle(load_vehicle_params(None, ("yaw_damper.damping=0",)))
    tables, track = load_tables(None, veh), RunConfig().track_parameters()
    settings = ScanSettings(speeds=(70.0,), length=60.0, record_every=1)
    _, y0, final = run_speed(veh, track, tables, 70.0, settings)
    carried = (final[0][:, 1], final[1][:, 1])
    _, y1, _ = run_speed(veh, track, tables, 70.0, settings, carried)
    y0, y1, step = np.asarray(y0, float), np.asarray(y1, float), settings.dt
    end_y, end_v = y0[1, -1], (y0[1, -1] - y0[1, -2]) / step
    start_y, start_v = y1[2, 0], (y1[2, 1] - y1[2, 0]) / step
    speed_scale = np.max(np.abs(np.diff(y0[1]))) / step
    assert abs(end_v) > 0.2 * speed_scale   # the junction is not at a turning point
    assert start_y == pytest.approx(end_y, abs=0.02 * np.max(np.abs(y0[1])))
    assert start_v == pytest.approx(end_v, abs=0.05 * speed_scale)
