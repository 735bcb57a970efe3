"""`vtcd stats` and `vtcd ensemble`: bad options and outputs refused before anything is computed
or replaced."""

import numpy as np
import pytest
import xarray as xr

from vtcd import cli


@pytest.fixture
def store(tmp_path):
    """A small sample-dimensioned result as `vtcd stats` reads it (netCDF)."""
    rng = np.random.default_rng(3)
    ds = xr.Dataset({"pad_force_z": (("sample", "pad"), rng.normal(3e4, 1e3, (6, 40))),
                     "run_status": ("sample", np.zeros(6, dtype=np.int32)),
                     "run_message": ("sample", np.array([""] * 6))})
    path = tmp_path / "s.nc"
    ds.to_netcdf(path)
    return path


def run(capsys, *args):
    code = cli.main(list(args))
    captured = capsys.readouterr()
    return code, captured.err


def test_stats_refuses_a_figure_over_an_existing_file(capsys, tmp_path, store):
    keep = tmp_path / "keep.nc"
    keep.write_bytes(b"result")
    code, err = run(capsys, "stats", str(store), "--var", "pad_force_z", "--plot", str(keep))
    assert code == 2 and ".png" in err and err.count("\n") == 1
    figure = tmp_path / "f.png"
    figure.write_bytes(b"old")
    code, err = run(capsys, "stats", str(store), "--var", "pad_force_z", "--plot", str(figure))
    assert code == 2 and "--overwrite" in err
    assert keep.read_bytes() == b"result" and figure.read_bytes() == b"old"
    code, _ = run(capsys, "stats", str(store), "--var", "pad_force_z", "--plot", str(figure),
                  "--overwrite")
    assert code == 0 and figure.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("rtol", ["nan", "-1", "0", "2"])
def test_stats_refuses_a_meaningless_tolerance(capsys, store, rtol):
    code, err = run(capsys, "stats", str(store), "--var", "pad_force_z", "--rtol", rtol)
    assert code == 2 and "--rtol" in err


def test_stats_of_a_text_variable_is_a_one_line_error(capsys, store):
    code, err = run(capsys, "stats", str(store), "--var", "run_message")
    assert code == 2 and "not numbers" in err and "Traceback" not in err


@pytest.mark.parametrize("args, hint", [(["--batch", "0"], "--batch"),
                                        (["-o", "ens.nc"], ".zarr")])
def test_ensemble_refuses_a_zero_batch_and_a_non_zarr_store(capsys, tmp_path, args, hint):
    out = ["-o", str(tmp_path / "e.zarr")] if "-o" not in args else []
    code, err = run(capsys, "ensemble", "-n", "2", "--kind", "static", "--length", "10",
                    *out, *[str(tmp_path / a) if a.endswith(".nc") else a for a in args])
    assert code == 2 and hint in err
    assert not list(tmp_path.glob("*.zarr")) and not list(tmp_path.glob("*.nc"))
