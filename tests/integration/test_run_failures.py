"""Failures of a coupled run are reported, not returned as results: a diverged run is marked,
says when and where, and makes `vtcd run` exit non-zero with the partial result kept; the
explicit stability limit is deterministic and covers every track window of the run."""

import numpy as np
import pytest
import xarray as xr

from vtcd.cli import main
from vtcd.coupled.integrators import check_dt, highest_frequency
from vtcd.coupled.results import RunDiverged, raise_if_diverged
from vtcd.coupled.simulation import RunSettings, Simulation
from vtcd.errors import ModelError
from vtcd.status import STATUS_CODES, STATUS_NONFINITE, STATUS_OK
from vtcd.track import SlabTrack
from vtcd.track.operator import TrackOperator


def _unstable(monkeypatch):
    """Let a run take a step twice the stability limit (the check is what is bypassed)."""
    monkeypatch.setattr(Simulation, "stability_limit", lambda self, lg, dt=None: (1.0, 0))


def test_highest_frequency_is_the_same_in_every_call(track_params):
    op = TrackOperator(SlabTrack(track_params, 4))
    K = op.stiffness(op.station_values())
    w = [highest_frequency(K, op.m_lumped) for _ in range(4)]
    assert len(set(w)) == 1
    # and it is the largest eigenvalue: dense check
    s = np.diag(1 / np.sqrt(op.m_lumped))
    lam = np.linalg.eigvalsh(s @ K.toarray() @ s)
    assert w[0] == pytest.approx(np.sqrt(lam[-1]), rel=1e-9)


def test_limit_messages_tell_the_two_numbers_apart():
    with pytest.raises(ModelError) as err:
        check_dt(6.3000004e-05, 6.3e-05)
    msg = str(err.value)
    assert "6.3000004e-05 s exceeds the stability limit 6.3e-05 s" in msg
    assert "use dt <= 6.3e-05 s" in msg


def test_stiff_pads_beyond_the_first_window_set_the_limit(vehicle, tables, track_params):
    sim = Simulation(vehicle, track_params, tables, None, RunSettings(length=60.0, run_in=5.0))
    n = sim.n_line_pads
    soft = np.full((1, n), 4e7)
    stiff_end = soft.copy()
    stiff_end[0, -40:] = 5e10  # far along the line, past the first window
    lg_soft = sim.line_stations({"pad.stiffness_z": soft}, 1)
    lg_stiff = sim.line_stations({"pad.stiffness_z": stiff_end}, 1)
    first_only = sim.window_stations(lg_stiff, 0)
    assert np.all(first_only["pad.stiffness_z"] == 4e7)  # the first window sees soft pads
    limit_soft, _ = sim.stability_limit(lg_soft)
    limit_stiff, at = sim.stability_limit(lg_stiff)
    assert limit_stiff < 0.9 * limit_soft
    assert at > 0
    # the one-problem bound over all windows lies below every window's limit
    bound, where = sim.stability_limit(lg_stiff, dt=1e-7)
    assert where == -1 and bound <= limit_stiff * (1 + 1e-9)
    dt = 0.5 * (limit_soft + limit_stiff)
    sim_dt = Simulation(vehicle, track_params, tables, None,
                        RunSettings(length=60.0, run_in=5.0, dt=dt))
    with pytest.raises(ModelError, match="track window from line x ="):
        sim_dt.run({"pad.stiffness_z": stiff_end})


def test_window_firsts_are_the_windows_the_run_steps_through(vehicle, tables, track_params):
    sim = Simulation(vehicle, track_params, tables, None,
                     RunSettings(length=20.0, run_in=5.0, record_every=50))
    seen = []
    original = sim.window_stations

    def spy(line_stations, first_slab):
        seen.append(first_slab)
        return original(line_stations, first_slab)

    sim.window_stations = spy
    sim.run()
    stepped = sorted(set(seen))
    assert stepped == list(sim.window_firsts())


def test_diverged_run_is_marked_with_time_and_place(monkeypatch, vehicle, tables, track_params):
    _unstable(monkeypatch)
    dt = 1.3e-4  # twice the limit of the default track
    sim = Simulation(vehicle, track_params, tables, None,
                     RunSettings(length=20.0, run_in=5.0, dt=dt))
    ds = sim.run()
    assert int(ds["run_status"].values[0]) == 1
    # the same code table as an ensemble store's run_status
    assert ds["run_status"].attrs["flag_values"] == [STATUS_OK, STATUS_NONFINITE]
    assert ds["run_status"].attrs["flag_meanings"].split() == [
        STATUS_CODES[c].replace(" ", "_") for c in (STATUS_OK, STATUS_NONFINITE)]
    t, x = float(ds["diverged_time"].values[0]), float(ds["diverged_position"].values[0])
    assert 0.0 < t < sim.n_steps * dt
    assert -5.0 - 1.0 < x < 20.0 + 1.0
    with pytest.raises(RunDiverged, match=r"diverged .* at t = [0-9.e-]+ s with the car body "
                                          r"at x = [-0-9.e]+ m.*partial result is in r.nc"):
        raise_if_diverged(ds, "r.nc")


def test_diverged_sample_does_not_stop_the_others(monkeypatch, vehicle, tables, track_params):
    """One sample of a batch diverges (its pads far too stiff for the step); the other runs to
    the end and equals the same sample run alone."""
    base = Simulation(vehicle, track_params, tables, None, RunSettings(length=15.0, run_in=5.0))
    n = base.n_line_pads
    kz = np.full((2, n), 4e7)
    kz[1, 30:] = 5e11
    _unstable(monkeypatch)
    ds = base.run({"pad.stiffness_z": kz})
    assert list(ds["run_status"].values) == [0, 1]
    alone = base.run({"pad.stiffness_z": kz[:1]})
    assert ds.sizes["time"] == alone.sizes["time"] == base.record_times().size
    np.testing.assert_array_equal(ds["wheel_rail_force_z"].values[0],
                                  alone["wheel_rail_force_z"].values[0])
    assert np.isnan(float(ds["diverged_time"].values[0]))


def test_vtcd_run_exits_nonzero_on_divergence_and_keeps_the_result(monkeypatch, capsys,
                                                                   tmp_path):
    _unstable(monkeypatch)
    nc = tmp_path / "r.nc"
    for quiet in ((), ("--quiet",)):
        if nc.exists():
            nc.unlink()
        code = main(["run", "-o", str(nc), "--set", "line.length=20", "--set", "run.dt=1.3e-4",
                     "--set", "random=none", *quiet])
        err = capsys.readouterr().err
        assert code != 0
        assert "diverged" in err and "t = " in err and "x = " in err and str(nc) in err
        assert err.count("\n") == 1  # one line
        with xr.open_dataset(nc) as ds:
            assert int(ds["run_status"]) == 1
            assert np.isfinite(float(ds["diverged_time"]))
