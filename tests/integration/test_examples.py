"""The example configurations run as shipped (on a shortened line)."""

from pathlib import Path

import pytest
import xarray as xr

from vtcd.cli import main

EXAMPLES = sorted((Path(__file__).parents[2] / "examples" / "runs").glob("*.toml"))


@pytest.mark.parametrize("config", EXAMPLES, ids=lambda p: p.stem)
def test_example_config_runs(config, tmp_path, capsys):
    out = tmp_path / "out.nc"
    code = main(["run", str(config), "-o", str(out), "--set", "line.length=12",
                 "--set", "record.probes=[6.0]", "--quiet"])
    assert code == 0, capsys.readouterr().err
    ds = xr.open_dataset(out)
    assert float(ds["wheel_rail_force_z"].mean()) > 50e3
