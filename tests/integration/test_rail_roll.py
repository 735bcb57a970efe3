"""The contact forces act at the contact point on the rail head: the rail rolls under the
load's eccentricity and the lateral force's lever arm as an infinite rail on discrete supports
does (closed forms in ``vtcd.coupled.rail_roll_check``), and the rail's roll moves the contact
point with the same lever arms, in both the NumPy reference and the compiled kernel."""

import numpy as np
import pytest

from vtcd.contact.wheelrail import F as TF
from vtcd.coupled.rail_roll_check import (beam_on_discrete_supports, roll_checks,
                                          smeared_closed_forms, torsion_on_discrete_supports)
from vtcd.coupled.simulation import RunSettings, Simulation
from vtcd.coupled.variables import O


@pytest.fixture(scope="module")
def checks(vehicle, track_params):
    return roll_checks(vehicle, track_params)


def test_rail_roll_and_lateral_deflection_match_the_discrete_support_solution(checks):
    for c in checks:
        assert abs(c.torque) > 200.0, c  # a load that rolls the rail
        assert c.roll == pytest.approx(c.roll_exact, rel=1e-4), c.case
        assert c.lateral == pytest.approx(c.lateral_exact, rel=1e-5), c.case
        # the smeared foundation is close at these long decay lengths, not exact
        assert 0.0 < c.roll_smeared / c.roll_exact - 1 < 0.05
        assert 0.0 < c.lateral_smeared / c.lateral_exact - 1 < 0.03


def test_the_two_lever_arms_roll_the_rail_each_way(checks):
    tread, flange = checks
    # on the tread the load sits 17 mm on the gauge side (inwards) of the shear centre; on the
    # flange the lateral force's arm dominates and rolls the head outwards (+x roll, right rail)
    assert tread.torque < 0 < flange.torque
    assert tread.roll < 0 < flange.roll


def test_closed_forms_reduce_to_the_textbook_limits():
    # soft supports: the discrete chain tends to the smeared bar and beam
    gj, ei, a = 1.7e5, 1.08e6, 0.65
    phi = torsion_on_discrete_supports(1.0, 1e2, gj, a)
    assert phi == pytest.approx(smeared_closed_forms(1.0, 1.0, 1e2, 1e2, ei, gj, a)[1], rel=1e-3)
    v = beam_on_discrete_supports(1.0, 1e3, ei, a)
    assert v == pytest.approx(smeared_closed_forms(1.0, 1.0, 1e3, 1e3, ei, gj, a)[0], rel=1e-3)
    # rigid bar: the loaded support alone carries the torque
    assert torsion_on_discrete_supports(1.0, 5e4, 1e-6, a) == pytest.approx(1 / 5e4, rel=1e-6)


@pytest.fixture(scope="module")
def model(vehicle, tables, track_params):
    return Simulation(vehicle, track_params, tables, None, RunSettings(length=5.0, run_in=1.0))


def _flanging_state(sim, d, roll, x_car):
    sysm = sim.system
    X = np.zeros((sysm.n, 1))
    iy, iz, iroll = sysm.ws_dofs[0, :3]
    row = sysm.tables.at(1, d)
    X[iy], X[iroll], X[iz] = d, row[TF["ROLL"]], 8e-5 - row[TF["VERT"]]
    X[sim.op.rail_dofs[1, :, 4]] = roll
    return X


def test_rail_roll_moves_the_contact_point_by_the_table_lever_arms(model):
    """At a rail node (no roll inside the element) a rail roll dphi shifts the wheel's position
    relative to the rail by -hc dphi and its vertical approach by -ey dphi plus the rigid-contact
    change of the table between the two positions (`WheelRailTables.approach`)."""
    sysm = model.system
    lay = model.track.layout
    x_car = float(lay.rail_x[40] - sysm.ws_x[0])
    d, dphi = 0.004, 2e-4
    outs = []
    for roll in (0.0, dphi):
        X = _flanging_state(model, d, roll, x_car)
        outs.append(sysm.contact_forces(X, np.zeros_like(X), x_car, 0.0)[1][0, 1, :, 0])
    arms = sysm.tables.at(1, d)
    ey, hc = arms[TF["EY"]], arms[TF["HC"]]
    assert outs[1][O["D"]] - outs[0][O["D"]] == pytest.approx(-hc * dphi, rel=1e-9)
    # the rigid-contact change: the wheel (at its roll) over its rail at the two positions
    roll_w = _flanging_state(model, d, 0.0, x_car)[sysm.ws_dofs[0, 2], 0]
    rigid = np.subtract(*(sysm.tables.approach(1, o[O["D"]], 0.0, roll_w)[0]
                          for o in outs[::-1]))
    assert outs[1][O["DZ"]] - outs[0][O["DZ"]] == pytest.approx(-ey * dphi + rigid, rel=1e-6)
    assert outs[1][O["ROLL"]] == pytest.approx(dphi, rel=1e-12)


def test_compiled_kernel_matches_reference_on_a_rolled_rail(model, kernel_forces_match):
    """Flange and tread contacts, the wheels inside rail elements, the rails rolled and
    moving: every generalised force and contact output of the kernel equals the reference."""
    sysm = model.system
    rng = np.random.default_rng(4)
    x_car = model.x_start + 0.1234
    X = np.concatenate([_flanging_state(model, d, r, x_car)
                        for d, r in ((0.0065, 3e-3), (0.004, -1e-3), (-0.006, 2e-3))], 1)
    X[: sysm.n_t] += 1e-6 * rng.standard_normal((sysm.n_t, 3))
    ref_out = kernel_forces_match(model, X, 1e-2 * rng.standard_normal(X.shape), x_car)
    assert np.abs(ref_out[0, :, O["ROLL"]]).max() > 1e-3  # the roll is in play
