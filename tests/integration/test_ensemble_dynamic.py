"""Dynamic ensembles: the coupled run per sample, reproducible on any executor, resumable after a
killed worker, sample 0 equal to `vtcd run`, statistics on the store, and stiffer pads
deflecting the rail less. Short lines (10 m after a 5 m run-in, about 0.3 s per sample)."""

import json
import os

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner
from scipy import stats as sstats

from vtcd import ensemble as E
from vtcd.cli import main
from vtcd.errors import VtcdError
from vtcd.stats import response_statistics

pytestmark = pytest.mark.integration

N, BATCH, SEED = 8, 2, 7
LINE = ["--set", "line.length=10", "--set", "line.run_in=5"]
SETS = ["line.length=10", "line.run_in=5", f"run.seed={SEED}"]  # what `--seed 7` adds
CONFIG = """\
[record]
probes = [2.0]
[random."pad.stiffness_z"]
distribution = "normal"
cv = 0.2
correlation_length = 30.0
"""


class CrashingDynamicRunner(E.DynamicRunner):
    """Kills its worker process (no clean-up, no exception) on the batch holding `crash_at`."""

    crash_at = N - 1

    def __call__(self, sample_indices, fields):
        if self.crash_at in list(sample_indices):
            os._exit(3)
        return super().__call__(sample_indices, fields)


def ensemble(*args):
    from vtcd.cli.ensemble import group

    res = CliRunner().invoke(group, [*args, *LINE, "--json"])
    assert res.exit_code == 0, (res.output, res.exception)
    return json.loads(res.output)


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    path = tmp_path_factory.mktemp("cfg") / "run.toml"
    path.write_text(CONFIG)
    return path


@pytest.fixture(scope="module")
def reference(config, tmp_path_factory):
    """`vtcd ensemble CONFIG --seed 7` in this process (the default kind: dynamic)."""
    path = tmp_path_factory.mktemp("ens") / "reference.zarr"
    doc = ensemble(str(config), "-n", str(N), "--batch", str(BATCH), "--seed", str(SEED),
                   "-o", str(path))
    assert doc["n_ok"] == N and doc["executor"] == "this process"
    return path


@pytest.fixture(scope="module")
def runner(config):
    return E.DynamicRunner(config, SETS)


def test_store_holds_fields_and_responses_in_line_coordinates(reference, runner):
    ds = xr.open_zarr(reference)
    assert ds.attrs["ensemble_kind"] == "dynamic" and ds.attrs["seed"] == SEED
    assert ds["wheel_rail_force_z"].dims == ("sample", "time", "wheelset", "side")
    assert ds["pad_stiffness_z"].dims == ("sample", "pad")
    assert ds["probe_rail_displacement_z"].dims == ("sample", "time", "probe", "side")
    for name, var in ds.data_vars.items():
        assert "long_name" in var.attrs, name
        if name != "run_message":
            assert "units" in var.attrs, name
    np.testing.assert_array_equal(ds["run_status"].values, 0)
    sim = runner.simulation
    np.testing.assert_array_equal(ds["time"].values, sim.record_times())
    x0 = runner._prepared().x_origin
    np.testing.assert_allclose(ds["x_pad"].values, sim.line_pad_x - x0)
    np.testing.assert_array_equal(ds["probe"].values, [2.0])
    pos = ds["vehicle_position"].values
    assert abs(pos[0, 0]) < 0.1 and abs(pos[0, -1] - 10.0) < 0.1  # x = 0 where recording starts
    f = ds["wheel_rail_force_z"].values
    assert np.isfinite(f).all() and 40e3 < f.mean() < 110e3
    assert np.isfinite(ds["probe_rail_displacement_z"].values).any()
    kz = ds["pad_stiffness_z"].values
    assert kz.shape == (N, sim.n_line_pads) and not np.allclose(kz[0], kz[1])
    assert "line.length" not in ds.attrs["config_text"] and "length = 10" in ds.attrs["config"]


def assert_close_response(a, b, name):
    """Equal to rounding: a sample's columns of the compiled kernel (fastmath) may round
    differently in batches of another size; a batch of the same size is bit for bit."""
    scale = np.nanmax(np.abs(a)) if np.isfinite(a).any() else 1.0
    np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6 * scale, err_msg=name)


def test_single_run_equals_sample_0(reference, config, tmp_path, capsys):
    nc = tmp_path / "single.nc"
    code = main(["run", str(config), "-o", str(nc), *LINE, "--set", f"run.seed={SEED}",
                 "--quiet"])
    assert code == 0, capsys.readouterr().err
    one = xr.open_dataset(nc)
    alone = tmp_path / "alone.zarr"  # sample 0 in a batch of its own, as `vtcd run` runs it
    ensemble(str(config), "-n", "1", "--batch", "1", "--seed", str(SEED), "-o", str(alone))
    for store, exact in ((alone, True), (reference, False)):
        ens = xr.open_zarr(store).isel(sample=0).load()
        shared = [v for v in one.data_vars if v in ens]
        assert {"wheel_rail_force_z", "rail_displacement_z", "pad_stiffness_z",
                "probe_pad_force_z", "vehicle_position"} <= set(shared)
        assert set(one.data_vars) - set(shared) == set()
        for name in shared:
            assert one[name].dims == ens[name].dims, name
            a, b = one[name].values, ens[name].values
            if exact or name in ("pad_stiffness_z", "run_status", "vehicle_position"):
                np.testing.assert_array_equal(a, b, err_msg=f"{store.name}: {name}")
            else:  # sample 0 ran in a batch of 2 there
                assert_close_response(a, b, name)
            if name not in ("pad_stiffness_z", "run_status"):
                for key in ("units", "long_name"):
                    assert one[name].attrs[key] == ens[name].attrs[key], name
        for name in ("time", "x_pad", "probe", "wheelset", "side"):
            np.testing.assert_array_equal(one[name].values, ens[name].values, err_msg=name)


def test_two_worker_processes_give_the_same_values(reference, config, tmp_path, assert_same_store):
    path = tmp_path / "pool.zarr"
    doc = ensemble(str(config), "-n", str(N), "--batch", str(BATCH), "--seed", str(SEED),
                   "-o", str(path), "--workers", "2")
    assert doc["n_ok"] == N and "2 local worker processes" in doc["executor"]
    assert_same_store(reference, path)


def test_a_killed_worker_loses_only_its_batches_and_resume_completes(reference, config,
                                                                     tmp_path, assert_same_store):
    path = tmp_path / "killed.zarr"
    runner = CrashingDynamicRunner(config, SETS)
    spec = runner.spec(N, batch_size=BATCH, config_text=config.read_text())
    with pytest.raises(E.EnsembleIncomplete, match="resume") as info:
        E.run_ensemble(runner, spec, path, workers=2, progress=False)
    s = info.value.summary
    with xr.open_zarr(path) as ds:
        status, before = ds["run_status"].values, ds["run_time"].values
    assert (status[N - BATCH:] == -1).all() and s.n_ok >= BATCH and s.n_failed == 0
    finished = status == 0
    # resume from the store alone (its configuration text, seed, size and kind)
    doc = ensemble("--resume", "-o", str(path))
    assert doc["n_computed"] == int((~finished).sum()) and doc["n_ok"] == N
    with xr.open_zarr(path) as ds:  # the finished samples were not rewritten
        np.testing.assert_array_equal(ds["run_time"].values[finished], before[finished])
    assert_same_store(reference, path)


def test_response_statistics_on_the_store(reference):
    res = response_statistics(xr.open_zarr(reference), "wheel_rail_force_z",
                              select={"wheelset": 1, "side": "left"})
    assert res.sizes["sample"] == N and res.attrs["n_excluded"] == 0
    assert np.isfinite(res["entropy"].values).all()
    assert res.sizes["n_samples"] == N and np.isfinite(res["running_mean_entropy"].values).all()
    pdf = res["mean_pdf"]
    dv = float(pdf["value"][1] - pdf["value"][0])
    assert abs(float(pdf.sum()) * dv - 1.0) < 0.05


def test_stiffer_pads_deflect_the_rail_less(reference):
    ds = xr.open_zarr(reference).load()
    x = ds["x_pad"].values
    under = (x > -12.0) & (x < 22.0)  # the pads the wheels pass over while recording
    k = ds["pad_stiffness_z"].values[:, under].mean(axis=1)
    z = ds["rail_displacement_z"].mean(("time", "wheelset", "side")).values
    assert (z > 0).all()  # down positive, under the wheel loads
    assert k.std() / k.mean() > 0.05  # correlated fields: the samples' mean stiffness differs
    rho = sstats.spearmanr(k, z).statistic
    assert rho < -0.9, (k, z)
    stiff, soft = np.argmax(k), np.argmin(k)
    assert z[stiff] < 0.95 * z[soft]


@pytest.mark.parametrize("flagged", [True, False])
def test_a_diverged_sample_fails_alone(reference, runner, monkeypatch, flagged):
    """The simulation stops the whole batch when a sample diverges: that sample fails (status
    1, NaN outputs), the others are run again and are those of the clean ensemble."""
    runner.template()  # made before the simulation learns to diverge
    sim = runner.simulation
    clean = sim.run

    def diverging(fields, n_samples, progress=False, sample_ids=None):
        ds = clean(fields, n_samples=n_samples, progress=progress, sample_ids=sample_ids)
        if 2 in list(sample_ids):
            ds = ds.isel(time=slice(0, ds.sizes["time"] // 2))
            if flagged:
                ds["run_status"] = ds["run_status"].where(ds["sample"] != 2, 1)
        return ds

    monkeypatch.setattr(sim, "run", diverging)
    idx = np.arange(1, 4)
    with xr.open_zarr(reference) as ref:
        ref = ref.isel(sample=slice(1, 4)).load()
    out = runner(idx, {"pad.stiffness_z": ref["pad_stiffness_z"].values})
    np.testing.assert_array_equal(out["run_status"].values, [0, E.STATUS_NONFINITE, 0])
    assert "diverged" in str(out["run_message"].values[1])
    assert np.isnan(out["wheel_rail_force_z"].values[1]).all()
    for j in (0, 2):  # run again without sample 2: those of the clean ensemble
        for name in ("wheel_rail_force_z", "rail_displacement_z", "carbody_acceleration_z"):
            assert_close_response(out[name].values[j], ref[name].values[j], name)


def test_dynamic_errors_are_one_line(runner, config, tmp_path):
    with pytest.raises(VtcdError, match="pad or CAM key") as info:
        runner.field_points("rail.youngs_modulus")
    assert "\n" not in str(info.value)
    with pytest.raises(VtcdError, match="plain mapping"):
        E.make_runner("dynamic", {"random": {}})
    from vtcd.cli.ensemble import group

    res = CliRunner().invoke(group, [str(config), "-n", "2", "-o", str(tmp_path / "x.zarr"),
                                     "--length", "20"])
    assert res.exit_code == 2 and "--kind static" in res.output
    assert not (tmp_path / "x.zarr").exists()


def test_fixed_per_pad_values_of_the_configuration_reach_every_sample(tmp_path):
    """A per-pad file in [track] is the same in every sample, beside the random key: the
    ensemble's sample 0 is the single run of the same configuration, value for value."""
    import vtcd

    cfg = tmp_path / "run.toml"
    cfg.write_text(CONFIG)
    x = vtcd.build(cfg, SETS).line_pad_x
    cam = np.where(np.arange(x.size) % 3 == 0, 1.2e8, 2.4e8)  # every third pad softer
    np.savetxt(tmp_path / "cam.csv", cam)
    cfg.write_text(CONFIG + '[track]\ncam.stiffness_z = "cam.csv"\n')
    store = tmp_path / "fixed.zarr"
    ensemble(str(cfg), "-n", "1", "--batch", "1", "--seed", str(SEED), "-o", str(store))
    with xr.open_zarr(store) as ds:
        ens = ds.isel(sample=0).load()
    np.testing.assert_array_equal(ens["cam_stiffness_z"].values, cam)
    one = vtcd.run(cfg, set=SETS)
    for name in ("wheel_rail_force_z", "pad_stiffness_z", "cam_stiffness_z"):
        np.testing.assert_array_equal(one[name].values, ens[name].values, err_msg=name)
