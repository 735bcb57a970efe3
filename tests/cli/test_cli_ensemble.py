"""`vtcd ensemble` on the command line: runs, resumes, repairs, forced resumes, one-line errors."""

import json
import shutil

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

from vtcd import ensemble as E
from vtcd.cli.ensemble import group
from vtcd.errors import VtcdError

LENGTH = 13.0  # two slabs: 20 pad stations


def test_cli_runs_resumes_and_reports(tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text('[run]\nseed = 5\n[random."pad.stiffness_z"]\ndistribution = "uniform"\n'
                   'cv = 0.2\ncorrelation_length = 0.0\n')
    out = tmp_path / "cli.zarr"
    cli = CliRunner()
    args = [str(cfg), "-n", "6", "--batch", "3", "-o", str(out), "--length", str(LENGTH),
            "--kind", "static"]
    res = cli.invoke(group, args + ["--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output)
    assert doc["n_ok"] == 6 and doc["n_computed"] == 6
    info = E.store_info(out)
    assert info["seed"] == 5 and info["config_text"] == cfg.read_text()
    # the same seed through the library gives the same fields
    spec = E.EnsembleSpec.from_toml(cfg, 6, batch_size=3)
    np.testing.assert_array_equal(xr.open_zarr(out)["pad_stiffness_z"].values,
                                  E.draw_fields(spec, 20, 0.65, range(6))["pad.stiffness_z"])
    # resume without CONFIG or -n: both come from the store; nothing left to compute
    res = cli.invoke(group, ["--resume", "-o", str(out), "--length", str(LENGTH), "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["n_computed"] == 0
    res = cli.invoke(group, args)
    assert isinstance(res.exception, VtcdError) and "--resume" in str(res.exception)
    # the dynamic kind takes no static-load options
    res = cli.invoke(group, [str(cfg), "-n", "2", "-o", str(out), "--length", str(LENGTH),
                             "--kind", "dynamic", "--overwrite"])
    assert res.exit_code == 2 and "--kind static" in res.output


def test_vtcd_main_reports_errors_in_one_line(monkeypatch, capsys, tmp_path):
    from vtcd import cli

    monkeypatch.setitem(cli.COMMANDS, "ensemble", "vtcd.cli.ensemble")  # as registered
    code = cli.main(["ensemble", "-n", "2", "-o", str(tmp_path / "d.zarr"), "--kind", "dynamic",
                     "--set", "random.pad.stifness_z.cv=0.2"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "did you mean pad.stiffness_z" in err
    code = cli.main(["ensemble", "-o", str(tmp_path / "e.zarr"), "--kind", "static",
                     "--length", str(LENGTH)])
    assert code == 2 and "-n" in capsys.readouterr().err
    code = cli.main(["ensemble", "-n", "2", "-o", str(tmp_path / "f.zarr"), "--kind", "static",
                     "--length", str(LENGTH), "--no-progress",
                     "--set", "random.pad.stiffness_z.cv=0.2", "--set", "run.seed=4"])
    assert code == 0 and "2 ok" in capsys.readouterr().out
    assert E.store_info(tmp_path / "f.zarr")["seed"] == 4


def test_cli_repairs_a_damaged_store_and_forces_a_changed_input(tmp_path):
    csv = tmp_path / "cam.csv"
    csv.write_text("2.4e8\n" * 20)
    cfg = tmp_path / "run.toml"
    cfg.write_text('[random."pad.stiffness_z"]\ndistribution = "normal"\ncv = 0.2\n'
                   '[track]\ncam.stiffness_z = "cam.csv"\n')
    out = tmp_path / "cli.zarr"
    args = [str(cfg), "-n", "8", "--batch", "4", "-o", str(out), "--length", str(LENGTH),
            "--kind", "static", "--no-progress"]
    cli = CliRunner()
    assert cli.invoke(group, args).exit_code == 0
    shutil.copytree(out, tmp_path / "reference.zarr")
    (out / "pad_force_z_max" / "1").unlink()  # samples 4-7
    res = cli.invoke(group, args + ["--resume"])
    assert isinstance(res.exception, E.StoreDamaged) and "4-7" in str(res.exception)
    res = cli.invoke(group, args + ["--resume", "--repair"])
    assert res.exit_code == 0 and "repaired 4" in res.output, res.output
    with xr.open_zarr(out) as a, xr.open_zarr(tmp_path / "reference.zarr") as b:
        np.testing.assert_array_equal(a["pad_force_z_max"].values, b["pad_force_z_max"].values)
    csv.write_text("1.2e8\n" * 20)
    res = cli.invoke(group, args + ["--resume"])
    assert isinstance(res.exception, VtcdError) and "cam.csv changed" in str(res.exception)
    assert cli.invoke(group, args + ["--resume", "--force"]).exit_code == 0
    for flag in ("--repair", "--force"):
        res = cli.invoke(group, args + [flag])
        assert res.exit_code == 2 and "--resume" in res.output


@pytest.mark.parametrize("flag", ["--repair", "--force"])
def test_library_refuses_repair_or_force_without_resume(flag, tmp_path):
    runner = E.StaticRunner({"random": {"pad.stiffness_z": {"cv": 0.2}}}, length=LENGTH)
    spec = E.EnsembleSpec.from_config({"random": {"pad.stiffness_z": {"cv": 0.2}}}, 2)
    with pytest.raises(VtcdError, match="resume"):
        E.run_ensemble(runner, spec, tmp_path / "x.zarr", progress=False,
                       **{flag.strip("-"): True})
