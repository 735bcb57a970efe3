"""`vtcd run` as a user runs it."""

import numpy as np
import xarray as xr

from vtcd.cli import main


def run(capsys, *args):
    code = main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_run_default_case_short(capsys, tmp_path):
    nc = tmp_path / "r.nc"
    code, out, err = run(capsys, "run", "-o", str(nc), "--set", "line.length=20",
                         "--set", "record.probes=[10.0]", "--quiet")
    assert code == 0, err
    ds = xr.open_dataset(nc)
    for var in ("wheel_rail_force_z", "wheel_rail_force_y", "derailment_coefficient",
                "wheel_unloading_rate", "wheelset_lateral_force", "carbody_acceleration_z",
                "rail_displacement_z", "probe_rail_displacement_z", "probe_slab_displacement_z",
                "sperling_index_z", "sperling_index_y",
                "pad_stiffness_z"):
        assert var in ds and "units" in ds[var].attrs and "long_name" in ds[var].attrs
    assert ds["wheel_rail_force_z"].dims == ("time", "wheelset", "side")
    assert ds["pad_stiffness_z"].dims == ("pad",)
    kz = ds["pad_stiffness_z"].values
    assert 0.1 < kz.std() / kz.mean() < 0.3  # the default random pads, CV 0.2
    assert "[random]" in ds.attrs["config"]
    assert 40e3 < float(ds["wheel_rail_force_z"].mean()) < 110e3


def test_run_measured_irregularity_file_and_errors(capsys, tmp_path):
    csv = tmp_path / "irr.csv"
    x = np.arange(0, 60.0, 0.25)
    z = 1e-3 * np.sin(2 * np.pi * x / 20)
    csv.write_text("x,vertical,alignment,cross_level,gauge\n" + "\n".join(
        f"{a},{b},0,0,0" for a, b in zip(x, z)))
    code, _, err = run(capsys, "run", "-o", str(tmp_path / "m.nc"), "--set", "line.length=20",
                       "--set", f'irregularity.file="{csv}"', "--set", "random=none", "--quiet")
    assert code == 0, err
    bad = tmp_path / "bad.csv"
    bad.write_text("x,vertical\n0,0\n1,nan\n")
    code, _, err = run(capsys, "run", "-o", str(tmp_path / "b.nc"), "--set", "line.length=20",
                       "--set", f'irregularity.file="{bad}"', "--quiet")
    assert code == 2 and err.startswith("error:") and err.count("\n") == 1
    code, _, err = run(capsys, "run", "--set", "run.dt=2e-4", "--set", "line.length=5",
                       "--quiet")
    assert code == 2 and "stability limit" in err and err.count("\n") == 1
    code, _, err = run(capsys, "run", "--set", "run.sped=80", "--quiet")
    assert code == 2 and "[run] has no key 'sped'" in err


def test_soft_pad_zone_in_line_coordinates(capsys, tmp_path):
    """A zone of half-stiffness pads given as an expression of the line position x (0 where
    recording starts) sits where asked and deepens the rail deflection under the wheels."""
    nc = tmp_path / "soft.nc"
    code, _, err = run(capsys, "run", "-o", str(nc), "--set", "line.length=40", "--set",
                       "random=none", "--set", "irregularity.spectrum=none", "--set",
                       "pad.stiffness_z=where((x > 20) & (x < 25), 2e7, 4e7)", "--quiet")
    assert code == 0, err
    ds = xr.open_dataset(nc)
    soft = ds["x_pad"].values[ds["pad_stiffness_z"].values < 3e7]
    assert soft.min() > 20 and soft.max() < 25 and soft.size == 8
    z = ds["rail_displacement_z"].sel(wheelset=1, side="left").values
    pos = ds["vehicle_position"].values
    assert z.max() > 1.3 * np.median(z[(pos < 10)])


def test_contact_section_and_set_reach_the_run(capsys, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[contact]\nfriction = 0.4\n[line]\nlength = 2.0\nrun_in = 1.0\n'
                   "[irregularity]\nspectrum = \"none\"\n[random]\n")
    nc = tmp_path / "c.nc"
    code, _, err = run(capsys, "run", str(cfg), "-o", str(nc), "--quiet")
    assert code == 0, err
    assert "friction = 0.4\n" in xr.open_dataset(nc).attrs["config"]
    code, _, err = run(capsys, "run", str(cfg), "-o", str(nc), "--quiet", "--overwrite",
                       "--set", "contact.friction=0.25")
    assert code == 0, err
    assert "friction = 0.25\n" in xr.open_dataset(nc).attrs["config"]


def test_misspelt_key_in_a_file_is_refused(capsys, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[run]\nsped = 80\n")
    code, _, err = run(capsys, "run", str(cfg), "-o", str(tmp_path / "r.nc"), "--quiet")
    assert code == 2 and "[run] has no key 'sped'; did you mean speed" in err
    assert not (tmp_path / "r.nc").exists()
