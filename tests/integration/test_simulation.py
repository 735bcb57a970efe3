"""The coupled simulation against answers known independently of it."""

import numpy as np
import pytest

from vtcd.errors import ModelError, ParameterError
from vtcd.coupled.integrators import zhai_integrate
from vtcd.coupled.simulation import RunSettings, Simulation
from vtcd.coupled.system import RailIrregularity
from vtcd.track import SlabTrack
from vtcd.track.analyses import WheelLoad, load_vector, solve_static
from vtcd.track.operator import TrackOperator

G = 9.81


def static_wheel_load(vehicle):
    """(M_c/8 + M_t/4 + M_w/2) g from Table 1's masses (symmetric car, 8 wheels)."""
    p = vehicle.params
    return (p["carbody.mass"] / 8 + p["bogie.mass"] / 4 + p["wheelset.mass"] / 2) * G


def irregular(length, seed=3, scale=1.0):
    from vtcd.irregularity import synthesize

    irr = synthesize("tbt3352", length=length, dx=0.1, seed=seed)
    z, y = irr.rails()
    return RailIrregularity(irr.x0, irr.dx, scale * z, scale * y)


@pytest.fixture(scope="module")
def smooth_run(vehicle, tables, track_params):
    sim = Simulation(vehicle, track_params, tables, None,
                     RunSettings(length=40.0, run_in=20.0, record_every=5))
    return sim.run()


def test_mean_wheel_load_equals_static_load_on_smooth_uniform_track(smooth_run, vehicle):
    P = smooth_run["wheel_rail_force_z"].values[0]
    assert np.all(np.abs(P.mean(axis=0) / static_wheel_load(vehicle) - 1) < 2e-3)


def test_lateral_responses_vanish_by_symmetry(smooth_run):
    Q = smooth_run["wheel_rail_force_y"].values[0]
    # both rails see the same outward force: no net lateral force, no wheelset motion
    assert np.abs(Q[:, :, 0] - Q[:, :, 1]).max() < 1e-6 * np.abs(Q).max() + 1e-3
    assert np.abs(smooth_run["wheelset_lateral_force"].values).max() < 1e-2
    assert np.abs(smooth_run["wheelset_displacement_y"].values).max() < 1e-10
    assert np.abs(smooth_run["carbody_acceleration_y"].values).max() < 1e-8


def test_slowly_moving_load_reproduces_static_deflection(track_params):
    """A constant 70 kN load moving at 2 m/s along the rail (Zhai, lumped mass, dt = 5e-5 s):
    the rail deflection under the load equals the static deflection at the same position."""
    track = SlabTrack(track_params, 3)
    op = TrackOperator(track)
    K = op.stiffness(op.station_values())
    C = op.damping(op.station_values())
    m = op.m_lumped
    x0, speed, P, dt = track.layout.pad_x[12], 2.0, 7e4, 5e-5

    def load(t):
        return load_vector(track, [WheelLoad(x0 + speed * t, 0, P)])

    u0 = solve_static(track, load(0.0))
    n = int(0.65 / speed / dt)  # one pad bay
    hist = zhai_integrate(lambda u, v, t: (load(t) - K @ u - C @ v) / m, u0, 0 * u0, dt, n)
    for i in (n // 3, 2 * n // 3, n):
        x = x0 + speed * i * dt
        dyn = float((track.rail_probe(x, 0) @ hist[i])[0])
        stat = float((track.rail_probe(x, 0) @ solve_static(track, load(i * dt)))[0])
        assert abs(dyn / stat - 1) < 0.01


def test_halving_dt_changes_peak_forces_by_under_one_percent(vehicle, tables, track_params):
    irr = irregular(200.0)
    peaks = []
    for dt in (5e-5, 2.5e-5):
        sim = Simulation(vehicle, track_params, tables, irr,
                         RunSettings(dt=dt, length=40.0, run_in=20.0,
                                     record_every=int(round(2.5e-4 / dt))))
        P = sim.run()["wheel_rail_force_z"].values[0]
        peaks.append(P.max(axis=0))
    assert np.all(np.abs(peaks[1] / peaks[0] - 1) < 0.01), peaks


def test_cyclic_window_agrees_with_full_line(vehicle, tables, track_params):
    irr = irregular(300.0)
    rng = np.random.default_rng(5)
    res, kz = {}, None
    for window in ("cyclic", "full"):
        sim = Simulation(vehicle, track_params, tables, irr,
                         RunSettings(length=60.0, run_in=20.0, window=window))
        if kz is None:  # the same pads for both models
            kz = 4e7 * (1 + 0.2 * rng.standard_normal((1, sim.n_line_pads)))
        res[window] = sim.run({"pad.stiffness_z": kz})["wheel_rail_force_z"].values[0]
    a, b = res["cyclic"], res["full"]
    rms = lambda p: np.sqrt(((p - p.mean(axis=0)) ** 2).mean(axis=0))  # noqa: E731
    assert np.all(np.abs(rms(a) / rms(b) - 1) < 0.01)
    assert np.all(np.abs(a.max(axis=0) / b.max(axis=0) - 1) < 0.01)


def _random_station_fields(sim, rng, n_samples):
    """Every per-sample (pad, rail) key drawn independently, around the track set's values."""
    from vtcd.track.operator import STATION_KEYS

    n = sim.n_line_pads
    return {key: float(np.mean(sim.line_resolver.pad(key)))
            * (1 + 0.2 * rng.uniform(-1, 1, (n_samples, n, 2))) for key in STATION_KEYS}


def test_compiled_kernel_matches_numpy_reference(vehicle, tables, track_params):
    """Every per-sample key varying, every recorded variable compared."""
    irr = irregular(200.0)
    rng = np.random.default_rng(2)
    out, fields = {}, None
    for backend in ("numba", "numpy"):
        sim = Simulation(vehicle, track_params, tables, irr,
                         RunSettings(length=3.0, run_in=1.0, backend=backend, probes=(6.0,)))
        if fields is None:
            fields = _random_station_fields(sim, rng, 2)
        out[backend] = sim.run(fields)
    a, b = out["numba"], out["numpy"]
    assert set(a.data_vars) == set(b.data_vars)
    for var in a.data_vars:
        x, y = np.asarray(a[var].values, float), np.asarray(b[var].values, float)
        scale = np.nanmax(np.abs(y)) if np.any(np.isfinite(y)) else 1.0
        np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-5 * scale, err_msg=var)


def test_compiled_forces_match_the_reference_at_any_state(vehicle, tables, track_params):
    """One force evaluation at a random state (track and vehicle displaced and moving, every
    per-sample key varying): all generalised forces and every contact output agree."""
    from vtcd.coupled.kernels import CompiledStepper
    from vtcd.coupled.variables import OUT

    sim = Simulation(vehicle, track_params, tables, irregular(200.0),
                     RunSettings(length=8.0, run_in=4.0))
    rng = np.random.default_rng(5)
    S = 3
    fields = _random_station_fields(sim, rng, S)
    lg = sim.line_stations(fields, S)
    sim.system.partition({})
    gw = sim.window_stations(lg, 2)
    X = sim.static_state(gw, sim.x_start, 0.0)
    X = X + 2e-5 * rng.standard_normal(X.shape)
    V = 1e-2 * rng.standard_normal(X.shape)
    ref_A, ref_out = sim.system.accelerations(X, V, gw, sim.x_start, 0.0)
    F, got_out = CompiledStepper(sim).forces(X, V, gw, sim.x_start, 0.0)
    got_A = F * sim.system.m_inv[:, None]
    np.testing.assert_allclose(got_A, ref_A, rtol=1e-8, atol=1e-8 * np.abs(ref_A).max())
    assert got_out.shape == ref_out.shape == (4, 2, len(OUT), S)
    for i, name in enumerate(OUT):
        scale = np.abs(ref_out[:, :, i]).max() + 1e-30
        np.testing.assert_allclose(got_out[:, :, i], ref_out[:, :, i], rtol=1e-8,
                                   atol=1e-10 * scale, err_msg=name)


def test_sample_in_a_batch_equals_the_sample_alone(vehicle, tables, track_params):
    sim = Simulation(vehicle, track_params, tables, irregular(200.0),
                     RunSettings(length=8.0, run_in=4.0))
    rng = np.random.default_rng(9)
    kz = 4e7 * (1 + 0.2 * rng.standard_normal((4, sim.n_line_pads)))
    batch = sim.run({"pad.stiffness_z": kz})["wheel_rail_force_z"].values
    alone = sim.run({"pad.stiffness_z": kz[2:3]})["wheel_rail_force_z"].values
    assert np.allclose(batch[2], alone[0], rtol=1e-9, atol=1e-6)


def test_two_samples_stepped_one_at_a_time_equal_the_batched_step(vehicle, tables, track_params,
                                                                  monkeypatch):
    """A batch of two runs each sample with the one-sample track product
    (``kernels.ONE_AT_A_TIME``); the batched product gives the same records to round-off."""
    from vtcd.coupled import kernels

    assert 2 in kernels.ONE_AT_A_TIME
    sim = Simulation(vehicle, track_params, tables, irregular(200.0),
                     RunSettings(length=8.0, run_in=4.0, probes=(6.0,)))
    rng = np.random.default_rng(11)
    kz = 4e7 * (1 + 0.2 * rng.standard_normal((2, sim.n_line_pads)))
    split = sim.run({"pad.stiffness_z": kz})
    monkeypatch.setattr(kernels, "ONE_AT_A_TIME", ())
    batched = sim.run({"pad.stiffness_z": kz})
    for var in batched.data_vars:
        x, y = np.asarray(split[var].values, float), np.asarray(batched[var].values, float)
        scale = np.nanmax(np.abs(y)) if np.any(np.isfinite(y)) else 1.0
        # time series are stored as float32: a sum in another order may round one value to
        # the neighbouring float32 (1.2e-7 of it)
        rtol = 3e-7 if split[var].dtype == np.float32 else 1e-9
        np.testing.assert_allclose(x, y, rtol=rtol, atol=1e-9 * scale, err_msg=var)


def test_bad_inputs_give_one_line_errors(vehicle, tables, track_params):
    sim = Simulation(vehicle, track_params, tables, None, RunSettings(length=5.0, run_in=1.0))
    kz = np.full((1, sim.n_line_pads), 4e7)
    kz[0, 3] = np.nan
    with pytest.raises(ParameterError, match="pad.stiffness_z"):
        sim.run({"pad.stiffness_z": kz})
    with pytest.raises(ModelError, match="needs"):
        sim.run({"pad.stiffness_z": np.full((1, 7), 4e7)})
    euler = track_params.with_values({"rail.beam": "euler"})
    with pytest.raises(ModelError, match="stability limit"):
        Simulation(vehicle, euler, tables, None, RunSettings(length=5.0, run_in=1.0)).run()


def test_zhai_and_newmark_agree_on_a_moving_load(track_params):
    """A 70 kN load crossing the track at 83 m/s: Zhai's explicit method (lumped mass) and
    Newmark's average acceleration (same mass) give the same rail deflection under the load
    within 1 % of its peak."""
    from vtcd.coupled.integrators import newmark_linear

    track = SlabTrack(track_params, 3)
    op = TrackOperator(track)
    g = op.station_values()
    K, C, m = op.stiffness(g), op.damping(g), op.m_lumped
    x0, speed, P, dt = track.layout.pad_x[8], 83.0, 7e4, 5e-5

    def load(t):
        return load_vector(track, [WheelLoad(x0 + speed * t, 0, P)])

    u0 = solve_static(track, load(0.0))
    n = int(4.0 / speed / dt)
    zh = zhai_integrate(lambda u, v, t: (load(t) - K @ u - C @ v) / m, u0, 0 * u0, dt, n)
    nm = newmark_linear(np.diag(m), C, K, load, u0, 0 * u0, dt, n)
    w = lambda h, i: float((track.rail_probe(x0 + speed * i * dt, 0) @ h[i])[0])  # noqa: E731
    a = np.array([w(zh, i) for i in range(0, n, 10)])
    b = np.array([w(nm, i) for i in range(0, n, 10)])
    assert np.abs(a - b).max() < 0.01 * np.abs(b).max()


def test_wheelsets_follow_an_alignment_bump_and_settle(vehicle, tables, track_params):
    """A 3 mm, 10 m lateral kink of both rails at 300 km/h: the wheelsets are steered along
    it (creep forces restore, Kalker's signs) and the motion dies out, as a vehicle running
    below its critical speed must (`vtcd vehicle stability`)."""
    x = np.arange(0.0, 300.0, 0.1)
    a = np.where((x > 45) & (x < 55), 0.003 * np.sin(np.pi * (x - 45) / 10) ** 2, 0.0)
    irr = RailIrregularity(0.0, 0.1, np.zeros((2, x.size)), np.stack([a, a]))
    sim = Simulation(vehicle, track_params, tables, irr,
                     RunSettings(length=200.0, run_in=0.0, record_every=20))
    ds = sim.run()
    y = np.abs(ds["wheelset_displacement_y"].values[0])
    pos = ds["vehicle_position"].values[0] - sim.x_start
    assert 0.5e-3 < y.max() < 5e-3                     # it follows the kink
    assert y[pos > 160].max() < 0.05 * y.max()         # and settles,
    envelope = np.array([y[(pos >= lo) & (pos < lo + 20)].max() for lo in range(40, 200, 20)])
    # decaying all the way down to a few um, where the motion meets the contact tables' 1 um
    # vertical tolerance (measured: 1.94 mm, 0.58, 0.12, 0.05, 0.017 mm, 3.3, 3.3, 1.9 um)
    assert np.all((np.diff(envelope) < 0) | (envelope[1:] < 5e-6))
