"""Ensembles: reproducible fields, identical results on any executor, resume, recorded failures,
a self-describing Zarr store, and a physically sane static runner."""

import json
import os

import numpy as np
import pytest
import xarray as xr
from scipy import stats as sstats

from vtcd import ensemble as E
from vtcd.errors import VtcdError
from vtcd.fields import field_from_spec
from vtcd.stats import response_statistics
from vtcd.track import SlabTrack
from vtcd.track.analyses import WheelLoad, static_response

LENGTH = 13.0  # two slabs: 20 pad stations, about 25 ms per static sample
N, BATCH, SEED = 24, 4, 11
CFG = {"random": {
    "pad.stiffness_z": {"distribution": "lognormal", "cv": 0.2, "correlation_length": 1.3},
    "cam.stiffness_z": {"distribution": "normal", "cv": 0.1},
}}


def make_spec(cfg=CFG, n=N, seed=SEED, batch=BATCH, assignments=()):
    return E.EnsembleSpec.from_config(cfg, n, seed, batch, assignments)


def make_runner(cls=E.StaticRunner, cfg=CFG, **kw):
    return cls(cfg, length=LENGTH, **kw)


class CountingRunner(E.StaticRunner):
    """The static runner, recording which samples it computed (in this process)."""

    def __init__(self, *args, interrupt_on_call=None, **kw):
        super().__init__(*args, **kw)
        self.calls = []
        self.interrupt_on_call = interrupt_on_call

    def __call__(self, sample_indices, fields):
        if len(self.calls) + 1 == self.interrupt_on_call:
            raise KeyboardInterrupt  # as if Ctrl-C arrived during this batch
        self.calls.append([int(i) for i in sample_indices])
        return super().__call__(sample_indices, fields)


class CrashingRunner(E.StaticRunner):
    """Kills its worker process (no clean-up, no exception) on the batch holding `crash_at`."""

    crash_at = 17

    def __call__(self, sample_indices, fields):
        if self.crash_at in list(sample_indices):
            os._exit(3)
        return super().__call__(sample_indices, fields)


class FaultyRunner(E.StaticRunner):
    """Sample 5 gets an impossible pad stiffness; the batch holding sample 13 raises."""

    def __call__(self, sample_indices, fields):
        if 13 in list(sample_indices):
            raise RuntimeError("solver blew up")
        fields = {k: v.copy() for k, v in fields.items()}
        for j, i in enumerate(sample_indices):
            if i == 5:
                fields["pad.stiffness_z"][j, 3] = -1.0
        return super().__call__(sample_indices, fields)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted serial run of the whole ensemble."""
    path = tmp_path_factory.mktemp("ens") / "reference.zarr"
    summary = E.run_ensemble(make_runner(), make_spec(), path, progress=False)
    assert summary.n_ok == N and summary.computed == tuple(range(N))
    return path


# -------------------------------------------------------------------------------- fields


def test_draw_fields_do_not_depend_on_batching_and_match_the_fields_module():
    spec = make_spec()
    full = E.draw_fields(spec, 20, 0.65, range(10))
    parts = [E.draw_fields(spec, 20, 0.65, idx) for idx in ([0, 1, 2], [3], range(4, 10))]
    backwards = E.draw_fields(spec, 20, 0.65, range(9, -1, -1))
    for key in ("pad.stiffness_z", "cam.stiffness_z"):
        assert full[key].shape == (10, 20)
        np.testing.assert_array_equal(np.concatenate([p[key] for p in parts]), full[key])
        np.testing.assert_array_equal(backwards[key][::-1], full[key])
    # one key alone: exactly RandomField.sample with the integer seed (sample i <- stream i);
    # appending a key after it leaves it unchanged
    alone = make_spec({"random": {"pad.stiffness_z": CFG["random"]["pad.stiffness_z"]}})
    own = E.draw_fields(alone, 20, 0.65, range(10))["pad.stiffness_z"]
    np.testing.assert_array_equal(own, full["pad.stiffness_z"])
    fld = field_from_spec(CFG["random"]["pad.stiffness_z"], 4.0e7, 0.65)
    np.testing.assert_array_equal(own, fld.sample(20, rng=SEED, n_samples=10))
    other = E.draw_fields(make_spec(seed=SEED + 1), 20, 0.65, range(10))
    assert not np.allclose(other["pad.stiffness_z"], full["pad.stiffness_z"])
    # the means come from the track parameter set (Table 2: pad 4.0e7 N/m, CAM 2.4e8 N/m)
    assert [k.mean for k in spec.keys] == [4.0e7, 2.4e8]
    assert abs(full["cam.stiffness_z"].mean() / 2.4e8 - 1) < 0.05


# -------------------------------------------------------------------------------- the store


def test_store_holds_inputs_outputs_status_and_describes_itself(reference):
    spec, runner = make_spec(), make_runner()
    ds = xr.open_zarr(reference)
    assert ds.sizes["sample"] == N and ds.sizes["pad"] == 20
    np.testing.assert_array_equal(ds["sample"].values, np.arange(N))
    np.testing.assert_array_equal(ds["run_status"].values, np.zeros(N))
    want = E.draw_fields(spec, 20, 0.65, range(N))
    np.testing.assert_array_equal(ds["pad_stiffness_z"].values, want["pad.stiffness_z"])
    np.testing.assert_array_equal(ds["cam_stiffness_z"].values, want["cam.stiffness_z"])
    assert ds["pad_stiffness_z"].dims == ("sample", "pad")
    assert ds["pad_force_z"].dims == ("sample", "pad", "side")
    np.testing.assert_allclose(ds["x_pad"].values, runner.field_points("pad.stiffness_z").x)
    for name, var in ds.data_vars.items():
        assert "long_name" in var.attrs, name
        if name != "run_message":
            assert "units" in var.attrs, name
    assert ds["pad_stiffness_z"].attrs["units"] == "N/m"
    assert ds["rail_displacement_z"].attrs["units"] == "m"
    a = ds.attrs
    assert a["seed"] == SEED and a["n_samples"] == N and a["vtcd_version"]
    from vtcd.config import RunConfig, as_config
    assert RunConfig.from_text(a["config_text"]) == as_config(CFG)  # the effective TOML
    assert [k["key"] for k in json.loads(a["random_keys"])] == list(CFG["random"])
    assert json.loads(a["runner"]) == json.loads(json.dumps(runner.describe()))
    assert E.store_info(reference)["n_ok"] == N
    # per-sample statistics straight from the store (vtcd.stats)
    res = response_statistics(ds, "rail_displacement_z", select={"side": "left"})
    assert res.sizes["sample"] == N and res.attrs["n_excluded"] == 0
    assert np.all(np.isfinite(res["entropy"].values))
    # no pickle anywhere in the store
    files = [f for _, _, fs in os.walk(reference) for f in fs]
    assert not any(f.endswith((".pkl", ".pickle")) for f in files)


def test_static_runner_is_physically_sane(reference, track_params):
    ds = xr.open_zarr(reference).load()
    total = 2 * 70e3  # one wheel load per rail
    # equilibrium: the CAM reaction and the sum of the pad forces equal the applied load
    np.testing.assert_allclose(ds["support_reaction_z"].values, total, rtol=1e-9)
    np.testing.assert_allclose(ds["pad_force_z"].sum(["pad", "side"]).values, total, rtol=1e-9)
    # softer pads near the load -> larger deflection under it, sample by sample
    x_load = ds.attrs["load_x"]
    near = np.argsort(abs(ds["x_pad"].values - x_load))[:3]
    compliance = (1.0 / ds["pad_stiffness_z"].values[:, near]).mean(axis=1)
    rho = sstats.spearmanr(compliance, ds["rail_displacement_z_under_load"].values)[0]
    assert rho > 0.8
    # the ensemble mean deflection grows when the mean pad stiffness halves
    soft = make_spec(n=8, assignments=["pad.stiffness_z=2.0e7"])
    assert soft.keys[0].mean == 2.0e7
    runner = make_runner(assignments=["pad.stiffness_z=2.0e7"])
    out = runner(np.arange(8), E.draw_fields(soft, 20, 0.65, range(8)))
    assert np.all(out["run_status"].values == 0)
    assert float(out["rail_displacement_z_under_load"].mean()) > \
        1.3 * float(ds["rail_displacement_z_under_load"].mean())
    # vanishing CV: every sample is the deterministic static response of the nominal track
    tiny = make_spec({"random": {"pad.stiffness_z": {"distribution": "normal", "cv": 1e-9}}},
                     n=2)
    res = make_runner()(np.arange(2), E.draw_fields(tiny, 20, 0.65, range(2)))
    track = SlabTrack(track_params, 2)
    det = static_response(track, [WheelLoad(x_load, s, 70e3) for s in (0, 1)])
    for name in ("rail_displacement_z", "pad_force_z", "rail_displacement_z_under_load"):
        np.testing.assert_allclose(res[name].values[1], det[name].values, rtol=1e-6,
                                   atol=1e-12, err_msg=name)


@pytest.mark.parametrize("key, dim, n", [("rail.youngs_modulus", "rail_element", 39),
                                         ("slab.youngs_modulus", "slab", 2),
                                         ("cam.stiffness_y", "pad", 20)])
def test_static_runner_takes_fields_of_other_track_keys(key, dim, n, tmp_path):
    cfg = {"random": {key: {"distribution": "uniform", "cv": 0.1}}}
    runner = make_runner(cfg=cfg)
    fp = runner.field_points(key)
    assert (fp.dim, fp.n_points) == (dim, n)
    path = tmp_path / "other.zarr"
    summary = E.run_ensemble(runner, make_spec(cfg, n=3, batch=3), path, progress=False)
    assert summary.n_ok == 3
    with xr.open_zarr(path) as ds:
        assert ds[key.replace(".", "_")].dims == ("sample", dim)
        np.testing.assert_allclose(ds["support_reaction_z"].values, 140e3, rtol=1e-9)
    # overwrite replaces the store with a new one
    again = E.run_ensemble(runner, make_spec(cfg, n=2, batch=2, seed=3), path, overwrite=True,
                           progress=False)
    assert again.n_samples == 2 and E.store_info(path)["seed"] == 3


# -------------------------------------------------------------------------------- executors


@pytest.mark.integration
def test_two_worker_processes_give_the_same_values(reference, tmp_path, assert_same_store):
    path = tmp_path / "pool.zarr"
    summary = E.run_ensemble(make_runner(), make_spec(), path, workers=2, progress=False)
    assert summary.n_ok == N and "2 local worker processes" in summary.executor
    assert_same_store(reference, path)


@pytest.mark.integration
def test_dask_local_cluster_gives_the_same_values(reference, tmp_path, assert_same_store):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=40) as cluster:
        path = tmp_path / "dask.zarr"
        summary = E.run_ensemble(make_runner(), make_spec(), path,
                                 scheduler_address=cluster.scheduler_address, progress=False)
    assert summary.n_ok == N and "Dask" in summary.executor
    assert_same_store(reference, path)


# -------------------------------------------------------------------------------- resume


def test_interrupted_run_resumes_without_recomputing_finished_samples(
        reference, tmp_path, assert_same_store):
    path = tmp_path / "interrupted.zarr"
    first = make_runner(CountingRunner, interrupt_on_call=3)
    with pytest.raises(KeyboardInterrupt):
        E.run_ensemble(first, make_spec(), path, progress=False)
    done = [i for c in first.calls for i in c]
    assert done == list(range(2 * BATCH))
    status = xr.open_zarr(path)["run_status"].values
    np.testing.assert_array_equal(status[:2 * BATCH], 0)
    np.testing.assert_array_equal(status[2 * BATCH:], E.STATUS_NOT_RUN)
    with xr.open_zarr(path) as ds:  # the not-run samples hold NaN, their fields are there
        assert np.isnan(ds["pad_force_z_max"].values[2 * BATCH:]).all()
        assert np.isfinite(ds["pad_stiffness_z"].values).all()
    second = make_runner(CountingRunner)
    summary = E.run_ensemble(second, make_spec(), path, resume=True, progress=False)
    again = [i for c in second.calls for i in c]
    assert again == list(range(2 * BATCH, N)) == list(summary.computed)
    assert_same_store(reference, path)
    # a complete store: resume computes nothing
    third = make_runner(CountingRunner)
    assert E.run_ensemble(third, make_spec(), path, resume=True, progress=False).computed == ()
    assert third.calls == []


@pytest.mark.integration
def test_a_dead_worker_process_loses_only_its_batches_and_resume_completes(
        reference, tmp_path, assert_same_store):
    path = tmp_path / "crashed.zarr"
    with pytest.raises(E.EnsembleIncomplete, match="resume") as info:
        E.run_ensemble(make_runner(CrashingRunner), make_spec(), path, workers=2,
                       progress=False)
    s = info.value.summary
    status = xr.open_zarr(path)["run_status"].values
    assert s.n_not_run == (status == -1).sum() >= BATCH and s.n_failed == 0
    assert (status[16:20] == -1).all() and s.n_ok >= BATCH  # the crash and what it took along
    finished = np.flatnonzero(status == 0)
    runner = make_runner(CountingRunner)
    summary = E.run_ensemble(runner, make_spec(), path, resume=True, progress=False)
    again = sorted(i for c in runner.calls for i in c)
    assert again == sorted(set(range(N)) - set(finished.tolist()))
    assert summary.n_ok == N
    assert_same_store(reference, path)


def test_resume_refuses_other_inputs_and_existing_stores_are_kept(reference, tmp_path):
    with pytest.raises(VtcdError, match="already exists"):
        E.run_ensemble(make_runner(), make_spec(), reference, progress=False)
    with pytest.raises(VtcdError, match="seed"):
        E.run_ensemble(make_runner(), make_spec(seed=SEED + 1), reference, resume=True,
                       progress=False)
    with pytest.raises(VtcdError, match="runner"):
        E.run_ensemble(E.StaticRunner(CFG, length=2 * LENGTH), make_spec(), reference,
                       resume=True, progress=False)
    assert E.store_info(reference)["n_ok"] == N


# -------------------------------------------------------------------------------- failures


def test_failures_are_recorded_per_sample_and_per_batch(tmp_path):
    path = tmp_path / "faulty.zarr"
    spec = make_spec(n=16)
    summary = E.run_ensemble(make_runner(FaultyRunner), spec, path, progress=False)
    assert (summary.n_ok, summary.n_failed, summary.n_not_run) == (11, 5, 0)
    ds = xr.open_zarr(path).load()
    status = ds["run_status"].values
    assert status[5] == E.STATUS_SAMPLE_ERROR
    assert "pad.stiffness_z" in str(ds["run_message"].values[5])
    np.testing.assert_array_equal(status[12:16], E.STATUS_BATCH_ERROR)
    assert "solver blew up" in str(ds["run_message"].values[13])
    ok = np.flatnonzero(status == 0)
    assert ok.size == 11 and np.isfinite(ds["pad_force_z"].values[ok]).all()
    assert np.isnan(ds["pad_force_z"].values[[5, 12, 13, 14, 15]]).all()
    # the healthy samples are those of a clean run
    clean = make_runner()(np.arange(4, 8), E.draw_fields(spec, 20, 0.65, range(4, 8)))
    np.testing.assert_array_equal(ds["pad_force_z"].values[[4, 6, 7]],
                                  clean["pad_force_z"].values[[0, 2, 3]])
    # statistics skip the failed samples and say so
    res = response_statistics(ds, "pad_force_z", select={"side": "right"})
    assert res.attrs["n_excluded"] == 5 and res.sizes["sample"] == 11
    assert "5, 12, 13, 14, 15" in res.attrs["excluded_samples"]
    # a retry recomputes only the failed ones
    counting = make_runner(CountingRunner)
    again = E.run_ensemble(counting, spec, path, resume=True, retry_failed=True, progress=False)
    assert sorted(again.computed) == [5, 12, 13, 14, 15] and again.n_ok == 16


# -------------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("cfg, match", [
    ({"random": {}}, "no \\[random"),
    ({"random": {"pad.stifness_z": {"cv": 0.2}}}, "did you mean pad.stiffness_z"),
    ({"random": {"pad.spacing": {"cv": 0.2}}}, "cannot vary along the line"),
    ({"random": {"pad.stiffness_z": {"cv": 0.2, "corelation_length": 1.0}}},
     "no key 'corelation_length'"),
    ({"random": {"pad.stiffness_z": {"cv": 0.9}}}, "cv=0.9 must satisfy"),
    ({"random": {"pad.stiffness_z": {"distribution": "weibul"}}}, "scipy.stats"),
])
def test_bad_configurations_are_one_line_errors(cfg, match):
    with pytest.raises(VtcdError, match=match) as info:
        make_spec(cfg)
    assert "\n" not in str(info.value)


def test_bad_arguments_are_one_line_errors(tmp_path):
    with pytest.raises(VtcdError, match="n_samples=0"):
        make_spec(n=0)
    with pytest.raises(VtcdError, match="seed=-1"):
        make_spec(seed=-1)
    with pytest.raises(VtcdError, match="workers=0"):
        E.run_ensemble(make_runner(), make_spec(), tmp_path / "x.zarr", workers=0)
    with pytest.raises(VtcdError, match="not both"):
        E.run_ensemble(make_runner(), make_spec(), tmp_path / "x.zarr", workers=2,
                       scheduler_address="tcp://127.0.0.1:1")
    with pytest.raises(VtcdError, match="plain mapping"):
        E.make_runner("dynamic", CFG)
    with pytest.raises(VtcdError, match="unknown ensemble kind"):
        E.make_runner("quasi-static", CFG)
    with pytest.raises(VtcdError, match="not an ensemble Runner"):
        E.run_ensemble(lambda idx, fields: None, make_spec(), tmp_path / "x.zarr")
    with pytest.raises(VtcdError, match="load=-1"):
        E.StaticRunner(CFG, load=-1.0)
    (tmp_path / "notes").mkdir()
    with pytest.raises(VtcdError, match="not a Zarr store"):
        E.run_ensemble(make_runner(), make_spec(), tmp_path / "notes", progress=False)
    assert not (tmp_path / "x.zarr").exists()

