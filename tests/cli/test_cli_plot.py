"""`vtcd plot` on a synthetic result file: PNGs written, one-line errors."""

import numpy as np
import pytest
import xarray as xr

from vtcd import cli
from vtcd.cli import main


@pytest.fixture(autouse=True)
def _register_plot(monkeypatch):
    # until vtcd.cli.COMMANDS lists "plot" itself
    monkeypatch.setitem(cli.COMMANDS, "plot", "vtcd.cli.plot")


@pytest.fixture(scope="module")
def result_nc(tmp_path_factory):
    fs = 200.0
    t = np.arange(0.0, 4.0, 1.0 / fs)
    rng = np.random.default_rng(0)
    fz = 80e3 + 2e3 * rng.standard_normal((t.size, 2, 2))
    acc = 0.3 * np.sin(2 * np.pi * 2.0 * t) + 0.02 * rng.standard_normal(t.size)
    ds = xr.Dataset(
        {"wheel_rail_force_z": (("time", "wheelset", "side"), fz,
                                {"long_name": "vertical wheel-rail force", "units": "N"}),
         "carbody_acceleration_z": (("time",), acc,
                                    {"long_name": "carbody vertical acceleration",
                                     "units": "m/s2"}),
         "static_wheel_load": (("wheelset", "side"), np.full((2, 2), 80e3), {"units": "N"})},
        coords={"time": ("time", t, {"units": "s"}), "wheelset": [0, 1],
                "side": ["left", "right"]})
    path = tmp_path_factory.mktemp("plot") / "out.nc"
    ds.to_netcdf(path)
    return path


def run(capsys, *args):
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_plot_time_histories_and_psd(capsys, tmp_path, result_nc):
    png = tmp_path / "fig.png"
    code, _, err = run(capsys, "plot", result_nc, "wheel_rail_force_z",
                       "carbody_acceleration_z", "--psd", "-o", png)
    assert code == 0, err
    assert png.stat().st_size > 10_000
    assert f"wrote {png}" in err


def test_plot_select_and_default_output(capsys, result_nc):
    code, _, err = run(capsys, "plot", result_nc, "wheel_rail_force_z",
                       "--select", "side=left", "--select", "wheelset=1")
    assert code == 0, err
    default = result_nc.with_name("out.png")
    assert default.is_file() and default.stat().st_size > 5_000


def test_plot_figure_lines_and_labels(result_nc):
    from vtcd.plotting.results import plot_results

    with xr.open_dataset(result_nc) as ds:
        fig = plot_results(ds, ["wheel_rail_force_z"], select={"wheelset": "0"})
    ax = fig.axes[0]
    assert [line.get_label() for line in ax.lines] == ["side=left", "side=right"]
    assert ax.get_ylabel() == "vertical wheel-rail force (N)"
    import matplotlib.pyplot as plt

    plt.close(fig)


@pytest.mark.parametrize("args, expected", [
    (("wheel_rail_force_zz",), ["unknown variable 'wheel_rail_force_zz'",
                                "did you mean 'wheel_rail_force_z'", "available:"]),
    (("static_wheel_load",), ["'static_wheel_load' has no time dimension"]),
    (("wheel_rail_force_z", "--select", "side=middle"), ["not a side value"]),
    (("wheel_rail_force_z", "--select", "bogie=1"), ["no dimension 'bogie'"]),
    (("wheel_rail_force_z", "--select", "side"), ["DIM=VALUE"]),
])
def test_plot_errors_are_one_line(capsys, tmp_path, result_nc, args, expected):
    code, out, err = run(capsys, "plot", result_nc, *args, "-o", tmp_path / "x.png")
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1, err
    for text in expected:
        assert text in err
    assert not (tmp_path / "x.png").exists()


def test_plot_missing_file_is_one_line(capsys, tmp_path):
    code, _, err = run(capsys, "plot", tmp_path / "nope.nc", "wheel_rail_force_z")
    assert code == 2
    assert err == f"error: file not found: {tmp_path / 'nope.nc'}\n"
