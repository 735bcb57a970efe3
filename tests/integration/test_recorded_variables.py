"""The recorded-variable table against real runs: every variable described once, derived
indices with one sign convention, and the run summary consistent with the stored result."""

import numpy as np
import pytest

from vtcd import indices
from vtcd.coupled.quasistatic import wheelset_contact
from vtcd.coupled.simulation import RunSettings, Simulation
from vtcd.coupled.system import RailIrregularity
from vtcd.coupled.variables import CONTACT_OUTPUTS, O, OUT, VARIABLES


@pytest.fixture(scope="module")
def smooth(vehicle, tables, track_params):
    sim = Simulation(vehicle, track_params, tables, None,
                     RunSettings(length=30.0, run_in=15.0, record_every=5, probes=(40.0,)))
    return sim.run().isel(sample=0)


@pytest.fixture(scope="module")
def kinked(vehicle, tables, track_params):
    """Both rails kinked 3 mm to the right over 10 m: an asymmetric lateral response."""
    x = np.arange(0.0, 200.0, 0.1)
    a = np.where((x > 40) & (x < 50), 0.003 * np.sin(np.pi * (x - 40) / 10) ** 2, 0.0)
    irr = RailIrregularity(0.0, 0.1, np.zeros((2, x.size)), np.stack([a, a]))
    sim = Simulation(vehicle, track_params, tables, irr,
                     RunSettings(length=40.0, run_in=0.0, record_every=5))
    return sim.run().isel(sample=0)


def test_every_recorded_variable_is_in_the_table_with_its_attributes(smooth):
    table_vars = [v for v in smooth.data_vars if v in VARIABLES]
    others = set(smooth.data_vars) - set(table_vars)
    assert others <= {"pad_stiffness_z", "pad_stiffness_y", "cam_stiffness_z"}
    for name in table_vars:
        v = VARIABLES[name]
        assert smooth[name].dims[1:] == v.dims or smooth[name].dims == v.dims, name
        assert smooth[name].attrs["units"] == v.units
        assert smooth[name].attrs["long_name"] == v.long_name
    assert "field side" in smooth["wheel_rail_force_y"].attrs["sign_convention"]
    assert len(OUT) == len(CONTACT_OUTPUTS) == len(set(OUT))
    assert [O[n] for n in OUT] == list(range(len(OUT)))


def test_summary_wheelset_force_vanishes_on_a_smooth_symmetric_track(smooth):
    """Each rail sees the same outward Q (a few hundred N from the contact angle and spin), so
    the net wheelset force is zero: stored and summarised alike."""
    Q = smooth["wheel_rail_force_y"].values
    assert np.abs(Q).min() > 100.0
    assert np.abs(smooth["wheelset_lateral_force"].values).max() < 1e-2
    s = indices.summary_table(smooth)
    assert s["max_wheelset_lateral_force"]["value"] < 1e-2
    assert s["max_wheel_rail_force_y"]["value"] == pytest.approx(np.abs(Q).max())


def test_summary_agrees_with_the_stored_derived_variables(kinked, vehicle):
    ds = kinked
    P, Q = ds["wheel_rail_force_z"].values, ds["wheel_rail_force_y"].values
    p = vehicle.params  # the static wheel load is Table 1's (M_c/8 + M_t/4 + M_w/2) g
    static = (p["carbody.mass"] / 8 + p["bogie.mass"] / 4 + p["wheelset.mass"] / 2) * 9.81
    np.testing.assert_allclose(ds["static_wheel_load"].values, static, rtol=1e-6)
    H = ds["wheelset_lateral_force"].values
    assert np.abs(H).max() > 1e3  # the kink loads the track laterally
    np.testing.assert_allclose(H, Q[..., 1] - Q[..., 0], rtol=1e-6, atol=1e-3)
    np.testing.assert_allclose(ds["derailment_coefficient"].values, Q / P, rtol=1e-6)
    np.testing.assert_allclose(ds["wheel_unloading_rate"].values, (static - P) / static,
                               rtol=1e-5, atol=1e-6)
    s = indices.summary_table(ds)
    assert s["max_wheelset_lateral_force"]["value"] == pytest.approx(np.abs(H).max(), rel=1e-6)
    assert s["max_derailment_coefficient"]["value"] == pytest.approx(np.abs(Q / P).max(),
                                                                     rel=1e-6)


def test_wheelset_lateral_force_is_the_force_on_the_track(vehicle, tables, track_params):
    """H from the rail forces equals minus the lateral contact force on the wheelset (its
    generalised force, a separate path through the model), for a wheelset displaced right."""
    sim = Simulation(vehicle, track_params, tables, None, RunSettings(length=5.0, run_in=1.0))
    load = float(vehicle.static_equilibrium().wheel_loads[0].sum())
    c = wheelset_contact(sim.system, 3e-3, load, x_car=sim.x_start)
    H = indices.wheelset_lateral_force(c.rail_lateral_force[0], c.rail_lateral_force[1])
    assert c.lateral_force < -1e3  # pushed back to the left (gravitational stiffness)
    assert float(H) == pytest.approx(-c.lateral_force, rel=1e-9)
