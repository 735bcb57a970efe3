"""The coupled model is continuous in the car's position along the line: the contact forces
just before and just after a wheel crosses a point of the irregularity's grid are the same to
the size of the step, and a run whose irregularity lies a picometre further on gives the same
forces to round-off (an independent limit from both sides, not a comparison of two codes)."""

import numpy as np
import pytest

from vtcd.coupled import kernels
from vtcd.coupled.simulation import RunSettings, Simulation
from vtcd.coupled.system import RailIrregularity
from vtcd.coupled.variables import O


def tbt3352(length, shift=0.0):
    from vtcd.irregularity import synthesize

    irr = synthesize("tbt3352", length=length, dx=0.1, seed=3)
    z, y = irr.rails()
    return RailIrregularity(irr.x0 + shift, irr.dx, z, y)


def simulation(vehicle, tables, track_params, shift=0.0, length=1.0, backend="numba"):
    irr = tbt3352(200.0, shift)
    return Simulation(vehicle, track_params, tables, irr,
                      RunSettings(length=length, run_in=0.0, record_every=1, backend=backend))


def test_contact_forces_are_continuous_where_the_wheels_cross_irregularity_points(
        vehicle, tables, track_params):
    """At the start every wheel sits on a point of the 0.1 m grid (car at 26 m, wheelsets at
    +-7.5 and +-10 m); the creepages read the irregularity's slope (times the speed) there.
    From 1e-9 m either side, the wheel-rail forces differ by that distance's share."""
    sim = simulation(vehicle, tables, track_params)
    sysm, x = sim.system, sim.x_start
    on_point = (x + sysm.ws_x - sysm.irr.x0) / sysm.irr.dx
    assert np.allclose(on_point, np.round(on_point), rtol=0, atol=1e-9)
    lines = sim.line_stations(None, 1)
    gw = sim.window_stations(lines, 0)
    X = sim.static_state(gw, x, 0.0)
    V = np.zeros_like(X)
    eps = 1e-9
    stepper = kernels.CompiledStepper(sim)
    fields = [O[f] for f in ("P", "Q", "FX", "FT", "MZ")]
    for name, outputs in (("numpy", lambda xc: sysm.contact_forces(X, V, xc, 0.0)[1]),
                          ("compiled", lambda xc: stepper.forces(X, V, gw, xc, 0.0)[1])):
        below, above = outputs(x - eps)[:, :, fields], outputs(x + eps)[:, :, fields]
        # each force against its largest magnitude over the wheels
        scale = np.abs(below).max(axis=(0, 1))
        change = (np.abs(above - below) / scale).max(axis=(0, 1, 3))
        assert change.max() < 1e-6, (name, change)


def test_a_picometre_shift_of_the_line_changes_the_forces_by_round_off_only(
        vehicle, tables, track_params):
    """Two 1 m runs whose irregularities lie 1e-12 m apart: the wheels land on the
    irregularity's grid points every 24 steps (1/240 m per step at 300 km/h, dt = 5e-5 s), so a
    switch there would show at once; the recorded forces (float32) agree to their
    resolution."""
    runs = [simulation(vehicle, tables, track_params, shift).run().isel(sample=0)
            for shift in (0.0, 1e-12)]
    for name in ("wheel_rail_force_z", "wheel_rail_force_y"):
        a, b = (ds[name].values.astype(float) for ds in runs)
        assert np.abs(a - b).max() < 1e-6 * np.abs(a).max(), name


def test_a_start_just_short_of_the_window_shift_position_shifts_at_the_same_step(
        vehicle, tables, track_params):
    """The car starts at a slab joint and lands on the window's shift position after 1560
    steps; started 1e-10 m short of it, the run shifts its window at the same step, so the
    recorded responses through the shift agree to their resolution."""
    runs = []
    for shift in (0.0, -1e-10):
        sim = Simulation(vehicle, track_params, tables, tbt3352(200.0),
                         RunSettings(length=7.0, run_in=0.0, record_every=4))
        sim.x_start += shift
        assert len(sim.window_firsts()) == 2
        runs.append(sim.run().isel(sample=0))
    for name in ("wheel_rail_force_z", "wheel_rail_force_y", "rail_acceleration_z"):
        a, b = (ds[name].values.astype(float) for ds in runs)
        assert np.abs(a - b).max() < 1e-6 * np.abs(a).max(), name
