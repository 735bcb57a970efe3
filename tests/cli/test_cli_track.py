"""The command line as a user runs it: JSON outputs, files, one-line errors."""

import json

import pytest
import xarray as xr

from vtcd.cli import main


def run(capsys, *args):
    code = main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_params_show_json(capsys):
    code, out, _ = run(capsys, "params", "show", "seed-paper-slab-track", "--json")
    assert code == 0
    assert json.loads(out)["rail"]["second_moment_y"] == 3.217e-5


def test_track_static_json_and_netcdf(capsys, tmp_path):
    nc = tmp_path / "s.nc"
    code, out, _ = run(capsys, "track", "static", "--load", "1e5", "--json", "-o", str(nc),
                       "--plot", str(tmp_path / "s.png"))
    assert code == 0
    doc = json.loads(out)
    for key in ("rail_displacement_z", "slab_displacement_z", "pad_force_z_max",
                "support_reaction_z"):
        assert key in doc
    assert abs(doc["support_reaction_z"] / 1e5 - 1) < 1e-9
    ds = xr.open_dataset(nc)
    assert ds["rail_displacement_z"].attrs["units"] == "m"
    assert 'set = "seed-paper-slab-track"' in ds.attrs["config"]
    assert (tmp_path / "s.png").stat().st_size > 10_000


def test_track_static_variants_with_set(capsys, tmp_path):
    def w(*extra):
        code, out, err = run(capsys, "track", "static", "--json", "-o", str(tmp_path / "v.nc"),
                             "--overwrite", *extra)
        assert code == 0, err
        return json.loads(out)["rail_displacement_z"]

    base = w()
    rigid_cam = w("--set", "cam.stiffness_z=1e12")
    soft_zone = w("--set", "pad.stiffness_z=where(abs(x - 32.8) < 2, 2e7, 4e7)")
    assert rigid_cam < base < soft_zone


def test_track_receptance_json(capsys, tmp_path):
    code, out, _ = run(capsys, "track", "receptance", "--fmin", "50", "--fmax", "2000",
                       "--n", "12", "--json", "-o", str(tmp_path / "r.nc"))
    assert code == 0
    doc = json.loads(out)
    assert len(doc["frequency_hz"]) == len(doc["magnitude"]) == 12


def test_errors_are_one_line(capsys, tmp_path):
    code, out, err = run(capsys, "track", "static", "--set", "pad.stiffness_z=40",
                         "-o", str(tmp_path / "x.nc"))
    assert code == 2 and err.startswith("error: pad.stiffness_z = 40 N/m")
    assert err.count("\n") == 1 and "Traceback" not in err
    code, _, err = run(capsys, "track", "static", "--set", "pad.stifnes_z=4e7")
    assert code == 2 and "did you mean pad.stiffness_z" in err
    with pytest.raises(Exception):
        main(["--traceback", "track", "static", "--set", "pad.stiffness_z=40"])


def test_track_set_items_outside_the_track_section_are_warned_about(capsys, tmp_path):
    args = ["track", "static", "--json", "--length", "20", "-o", str(tmp_path / "s.nc")]
    code, out, err = run(capsys, *args, "--set", "run.speed=70", "--set", "pad.stiffness_z=5e7")
    assert code == 0, err
    assert err.count("warning:") == 1 and "--set run.speed=70" in err and "no effect" in err
    code, _, err = run(capsys, *args, "--overwrite", "--set", "track.pad.stiffness_z=5e7")
    assert code == 0 and "warning" not in err
