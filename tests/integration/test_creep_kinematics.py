"""Creep forces of the coupled model against a frame-free reference (see
``vtcd.coupled.creep_check``): the rigid slip field of the wheel on the rail, from the
rigid-body motion of the wheelset in space, integrated over the Hertz patch with Kalker's
simplified theory; every creepage source on its own, per wheel the creep force vector in space
and the spin moment, for the compiled kernel and the NumPy reference.
"""

import pytest

from vtcd.contact.wheelrail import F as TF
from vtcd.coupled.creep_check import SPEED, creep_check
from vtcd.coupled.simulation import RunSettings, Simulation


@pytest.fixture(scope="module")
def model(vehicle, tables, track_params):
    return Simulation(vehicle, track_params, tables, None,
                      RunSettings(speed=SPEED, length=5.0, run_in=1.0))


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_every_creep_term_matches_the_frame_free_slip_integral(model, backend):
    for row in creep_check(model, backend):
        assert 3e4 < row.normal_force < 1.2e5, row.case
        assert row.force_error < 0.01 * row.force_scale + 1.0, row
        assert row.moment_error < 0.01 * row.moment_scale + 0.05, row


def test_spin_creep_opposes_gravitational_stiffness(model, vehicle):
    """Wickens (2003, Sec. 2.4): on a coned profile the spin creep force partly cancels the
    gravitational stiffness, so the net stiffness lies below the normal-force term alone."""
    from vtcd.coupled.quasistatic import wheelset_contact

    sysm = model.system
    load = float(vehicle.static_equilibrium().wheel_loads[0].sum())
    c = wheelset_contact(sysm, 3e-3, load, x_car=model.x_start)
    # the normal-force part alone: lateral components of N along each wheel's normal
    row = [sysm.tables.at(side, 3e-3) for side in (0, 1)]
    gravitational = sum(c.normal_force[side] * (1.0 if side == 0 else -1.0)
                        * row[side][TF["SIN"]] for side in (0, 1))
    assert gravitational < 0 and c.lateral_force < 0  # both restore the wheelset
    assert abs(c.lateral_force) < abs(gravitational)


def test_centred_wheelset_rail_force_closed_form(model, vehicle):
    """A centred wheelset rolling straight has only spin creep, phi = sin(delta) / r0 (its
    contact normal leans by delta): each rail receives Q = N sin(delta) - F cos(delta) towards
    its field side, with Kalker's spin force F = G c^3 C23 phi (saturated as the model)."""
    import numpy as np

    from vtcd.contact.creep import she_saturate
    from vtcd.coupled.quasistatic import wheelset_contact

    sysm = model.system
    load = float(vehicle.static_equilibrium().wheel_loads[0].sum())
    c = wheelset_contact(sysm, 0.0, load, x_car=model.x_start)
    for side in (0, 1):
        row = sysm.tables.at(side, 0.0)
        n = float(c.normal_force[side])
        delta = row[TF["ANGLE"]]
        ab = row[TF["A1"]] * row[TF["B1"]] * np.cbrt(n) ** 2
        spin = sysm.tables.material.shear_modulus * ab**1.5 * row[TF["C23"]] * np.sin(delta) \
            / sysm.r0
        spin = float(she_saturate(spin, 0.0, 0.0, n, sysm.tables.material.friction)[0])
        expected = n * np.sin(delta) - spin * np.cos(delta)
        assert c.rail_lateral_force[side] == pytest.approx(expected, rel=1e-6)
        assert 0 < expected < 0.5 * n * np.sin(delta)  # spin creep takes back over half
