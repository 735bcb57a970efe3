"""Flange contact: the refined contact table against the geometry it tabulates, the two-point
contact's forces, and a flanging wheel at full creep saturation against Nadal's limit."""

import numpy as np
import pytest

from vtcd.contact.builtin_profiles import builtin_profile
from vtcd.contact.geometry import WheelsetGeometry, contact_table
from vtcd.contact.wheelrail import ANGLE_TOL, NO_POINT, build_tables
from vtcd.contact.wheelrail import F as TF
from vtcd.coupled.simulation import RunSettings, Simulation
from vtcd.coupled.variables import O
from vtcd.errors import ModelError, VtcdError


def _geometry_angle(d):
    """Right wheel's contact angle straight from the geometry at relative displacement d."""
    tab = contact_table(builtin_profile("s1002", "wheel"), builtin_profile("chn60", "rail"),
                        -np.sort(np.atleast_1d(d))[::-1], WheelsetGeometry(nominal_radius=0.43))
    return tab.contact_angle[1][::-1]


def _touching(tables, name, d=None):
    """Field ``name`` of the point that touches (gap 0) in the rigid configuration."""
    rows = tables.data[1] if d is None else tables.at(1, d)
    return np.where(rows[TF["GAP"]] == 0.0, rows[TF[name]], rows[TF[name + "2"]])


def test_refined_table_follows_the_flange_root_where_the_uniform_one_cuts_across(tables):
    d = np.linspace(6.31e-3, 6.49e-3, 7)  # on the flange flank, just past the root
    exact = _geometry_angle(d)
    assert np.all(exact > 1.2)
    np.testing.assert_allclose(_touching(tables, "ANGLE", d), exact, atol=0.01)
    coarse = build_tables(refine_to=None)  # 0.25 mm: the flank falls on one node
    assert np.max(np.abs(_touching(coarse, "ANGLE", d) - exact)) > 0.3


def test_refinement_leaves_no_angle_jump_wider_than_its_step(tables):
    nodes = tables.nodes
    jump = np.abs(np.diff(_touching(tables, "ANGLE"))) > ANGLE_TOL
    assert jump.sum() >= 2  # tread to throat, and the flange root
    assert np.all(np.diff(nodes)[jump] <= 1e-6 + 1e-15)
    assert np.all(np.diff(nodes) > 0)
    # the uniform grid's nodes are all kept
    grid = np.linspace(-0.012, 0.012, 97)
    assert np.all(np.min(np.abs(nodes[:, None] - grid[None]), axis=0) < 1e-12)
    with pytest.raises(VtcdError, match="refine_to"):
        build_tables(refine_to=1e-3)


def test_each_point_keeps_its_geometry_through_the_tread_to_throat_jump(tables):
    """Where the touching point jumps from the tread to the throat, the table holds both, each
    in its own column set with its own contact angle: the throat's gap falls to zero at the
    jump, the tread's rises from zero after it, so that the load passes from one patch to the
    other without a jump in the force law."""
    data = tables.data[1]
    both = (data[TF["GAP"]] < NO_POINT) & (data[TF["GAP2"]] < NO_POINT)
    assert both.sum() >= 4
    tread, throat = data[TF["ANGLE"]][both], data[TF["ANGLE2"]][both]
    assert np.all(tread < 0.2) and np.all(throat > 0.25)
    g0, g1 = data[TF["GAP"]][both], data[TF["GAP2"]][both]
    k = int(np.argmax(g0 > 0))  # first node past the jump
    assert np.all(g0[:k] == 0) and np.all(np.diff(g0[k - 1:]) > 0)
    assert np.all(g1[k:] == 0) and np.all(np.diff(g1[:k + 1]) < 0)


@pytest.fixture(scope="module")
def model(vehicle, tables, track_params):
    return Simulation(vehicle, track_params, tables, None, RunSettings(length=5.0, run_in=1.0))


def _wheelset_state(sim, d):
    from vtcd.coupled.flange_check import flanging_state

    return flanging_state(sim, d)


def test_flanging_wheel_at_full_saturation_meets_nadal(model):
    """Right wheel on its flange (d = 6.5 mm, one contact point), rolling at a yaw angle so
    large that the creep force saturates at mu N, with no longitudinal creep: the creep force
    lies along the flank, up it for a positive yaw (Nadal's flange-climb limit), down it for a
    negative one (see ``vtcd.coupled.flange_check``); NumPy reference and kernel alike."""
    from vtcd.coupled.flange_check import nadal_rows

    rows = nadal_rows(model)
    assert len(rows) == 4
    for r in rows:
        assert r.second_normal == 0.0 and r.angle > 1.2
        assert abs(r.longitudinal) < 1e-6
        assert r.y_over_q == pytest.approx(r.nadal, rel=1e-6), r
    climb = [r.nadal for r in rows if r.case.startswith("up")]
    assert 0.9 < climb[0] < 1.8  # (2.7 - 0.3) / (1 + 0.81) at delta = 1.22 rad


def test_two_point_contact_carries_the_load_on_both_patches(model):
    """Between tread and throat (d = 5.35 mm, both gaps near zero) the wheel's vertical force
    is the sum of the two Hertz patches, each with its own contact angle; moving the wheel
    across the jump changes the total force continuously."""
    sysm = model.system
    # the wheel over a rail node: the undeformed rail does not roll under it (no element
    # interior), so the wheel sits at the table's d
    x_car = float(model.track.layout.rail_x[40] - sysm.ws_x[0])
    P, Q = [], []
    for d in np.linspace(5.3515e-3, 5.3545e-3, 31):  # across the jump at 5.353 mm
        X, V = _wheelset_state(model, d)
        o = sysm.contact_forces(X, V, x_car, 0.0)[1][0, 1, :, 0]
        assert o[O["D"]] == pytest.approx(d, abs=1e-12)
        assert o[O["N"]] > 1e4 and o[O["N2"]] > 1e4
        assert abs(o[O["ANGLE"]] - o[O["ANGLE2"]]) > 0.15
        P.append(o[O["P"]])
        Q.append(o[O["Q"]])
    assert np.max(np.abs(np.diff(P))) < 0.01 * np.mean(P)
    assert np.max(np.abs(np.diff(Q))) < 0.05 * np.mean(np.abs(Q))


@pytest.mark.parametrize("s", [0.1, 0.25, 0.5])
def test_flange_contact_inside_an_element_meets_its_series_compliance(model, s):
    """A right wheel on its flange (d = 6.4 mm, 0.3 mm vertical approach) between two rail
    nodes of the undeformed rail: the rail rolls inside its element by phi = gt N m_n under the
    normal force's moment (gt the clamped bar's s (1 - s) h / GJ, m_n = ey cos + hc sin), which
    moves the contact point by (hc, ey) phi and takes m_n (ey + S hc) cos phi off the normal
    approach (S the model's approach of the point per unit d at the wheelset's roll, about
    tan(angle): one wheel over its rail, `WheelRailTables.approach`). Linearised, N is a Hertz
    spring in series with g cos^2 + gt m_n (ey + S hc) cos; the model's nonlinear root (NumPy
    reference and kernel alike) meets it. Plain fixed-point passes alternate between 76 kN and
    0 here."""
    from vtcd.contact.wheelrail import T_NP
    from vtcd.coupled.flange_check import flanging_state
    from vtcd.coupled.kernels import CompiledStepper
    from vtcd.coupled.system import hertz_in_series

    sysm, tb = model.system, model.system.tables
    d, approach = 6.4e-3, 3e-4
    x = float(model.track.layout.rail_x[40] + s * sysm.track.rail_h)
    _, _, g, _, _ = sysm.rail_interp(x)
    _, _, gt = sysm.rail_roll_interp(x)
    X, V = flanging_state(model, d, approach=approach)
    o = T_NP
    r = tb.at(1, d)
    ca, sa, ey, hc, yc = (r[TF[k] + o] for k in ("COS", "SIN", "EY", "HC", "YC"))

    def rise(dd):
        return tb.approach(1, dd, 0.0, X[sysm.ws_dofs[0, 2], 0])[1]

    S = (rise(d + 5e-6) - rise(d - 5e-6)) / 1e-5
    assert S == pytest.approx(np.tan(r[TF["ANGLE"] + o]), rel=0.01)
    m_n = ey * ca + hc * sa
    expected = hertz_in_series(np.array([approach * ca]), r[TF["GH"] + o],
                               g[1] * ca**2 + gt[1] * m_n * (ey + S * hc) * ca)[0]
    gw = model.window_stations(model.line_stations(None, 1), 0)
    for out in (sysm.contact_forces(X, V, x - sysm.ws_x[0], 0.0)[1],
                CompiledStepper(model).forces(X, V, gw, x - sysm.ws_x[0], 0.0)[1]):
        p = out[0, 1, :, 0]
        assert p[O["ANGLE"]] > 1.2 and p[O["N2"]] == 0.0
        assert p[O["N"]] == pytest.approx(expected, rel=0.01)
        # m_n read at the shifted point: within 1e-3 of its value at d
        assert p[O["ROLL"]] == pytest.approx(gt[1] * p[O["N"]] * m_n, rel=1e-3)
    # the roll inside the element takes more than half the force off (at a node: 79 kN)
    at_node = float(model.track.layout.rail_x[40] - sysm.ws_x[0])
    assert expected < 0.5 * sysm.contact_forces(X, V, at_node, 0.0)[1][0, 1, O["N"], 0]


def test_kernel_matches_reference_with_one_rail_shifted_under_a_flanging_wheelset(
        model, kernel_forces_match):
    """The leading wheelset on its right flange (d = 6.4 and 6.5 mm) or tread (3 mm), its
    wheels inside rail elements, one rail shifted laterally on its own (0.1 mm right or left,
    0.05 mm the other way): each wheel reads the tables at its own position over its own rail
    (the outputs' d differ by the shift), and the kernel's generalised forces and contact
    outputs equal the NumPy reference's."""
    from vtcd.coupled.flange_check import flanging_state

    sysm = model.system
    lateral = sysm.track.rail_dofs[:, :, 2]  # (side, node) rail lateral displacements
    x_car = float(model.track.layout.rail_x[40] + 0.3 * sysm.track.rail_h - sysm.ws_x[0])
    cases = ((6.4e-3, 1, 1e-4), (6.5e-3, 1, -5e-5), (6.4e-3, 0, 1e-4), (3e-3, 1, -1e-4))
    X = np.concatenate([flanging_state(model, d, approach=1e-4)[0] for d, _, _ in cases], 1)
    for s, (_, side, u) in enumerate(cases):
        X[lateral[side], s] = u
    ref_out = kernel_forces_match(model, X, np.zeros_like(X), x_car)
    d_out = ref_out[0, :, O["D"]]  # (side, sample), the rail roll's shift hc phi included
    assert d_out[1, 0] - d_out[0, 0] == pytest.approx(-1e-4, abs=2e-5)
    # the shifted rail's wheel off its flange by u tan(angle): N falls from the unshifted case
    assert ref_out[0, 1, O["N"], 0] < ref_out[0, 1, O["N"], 2]


@pytest.mark.slow
def test_flange_impact_peaks_converge_at_the_default_step(vehicle, tables, track_params):
    """The flange benchmark (benchmarks/flange_table_convergence.py --dt-study: a 10 mm
    alignment step at 300 km/h throws the leading wheelset onto throat and flange) at the
    default dt = 5e-5 s against dt = 1.25e-5 s, both read every 5e-5 s: the peak wheel loads
    and lateral forces of both wheels agree within 0.5 % (measured 0.1 % and 0.2 %; 0.16 %
    against 6.25e-6 s), the largest contact angle (the flange flank) and displacements within
    1 %. Read at its every step, the finer run peaks 1.9 % higher: the transient is shorter
    than 5e-5 s."""
    from vtcd.coupled.flange_check import flange_step_run

    coarse = flange_step_run(vehicle, track_params, tables, dt=5e-5)
    fine = flange_step_run(vehicle, track_params, tables, dt=1.25e-5, sample_dt=5e-5)
    every_step = flange_step_run(vehicle, track_params, tables, dt=1.25e-5)
    assert fine.angle > 1.2 and fine.P.max() > 200.0 and fine.Y.max() > 100.0
    np.testing.assert_allclose(coarse.P, fine.P, rtol=0.005)
    np.testing.assert_allclose(coarse.Y, fine.Y, rtol=0.005)
    for name in ("angle", "wheel_y", "rail_y", "rail_roll"):
        assert getattr(coarse, name) == pytest.approx(getattr(fine, name), rel=0.01), name
    assert every_step.P.max() > 1.01 * fine.P.max()


@pytest.mark.slow
def test_sub_stepped_flange_impact_is_the_same_in_the_numpy_reference(vehicle, tables,
                                                                     track_params):
    """The alignment step that throws the leading wheelset onto its flange (sub-steps on)
    gives the same recorded forces with the NumPy reference stepper as with the compiled one
    (the sub-step rule and the hand-over of Zhai's history are the reference's too)."""
    from vtcd.coupled.flange_check import alignment_step

    runs = []
    for backend in ("numba", "numpy"):
        settings = RunSettings(speed=300 / 3.6, length=6.0, run_in=1.0, record_every=1,
                               backend=backend)
        probe = Simulation(vehicle, track_params, tables, None, settings)
        runs.append(Simulation(vehicle, track_params, tables, alignment_step(probe),
                               settings).run())
    P = runs[0]["wheel_rail_force_z"].values
    assert np.nanmax(P) > 2e5   # the flange is hit
    for name in ("wheel_rail_force_z", "wheel_rail_force_y", "rail_roll"):
        a, b = runs[0][name].values, runs[1][name].values
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-6 * np.nanmax(np.abs(a)), err_msg=name)


@pytest.mark.parametrize("share", [0.0, 1.0])
def test_rail_roll_rate_enters_the_lateral_creepage_through_the_lever_arms(model, monkeypatch,
                                                                          share):
    """A wheelset rolling freely on a centred, resting track except for the right rail, which
    rolls at a known rate w under the wheel: a section rolling about +x at its shear centre
    moves the head point at lever arms (ey, hc) with (hc w, ey w) (w e_x x r, z down, the head
    hc above the centre), so the wheel slips on it at -(hc, ey) w, and the lateral creepage on
    Kalker's lateral axis (-cos, sin) is w (hc cos - ey sin) / V; with the default share 0 the
    creepages leave the roll rate out (NumPy reference)."""
    from vtcd.coupled import system

    monkeypatch.setattr(system, "RAIL_ROLL_RATE_IN_CREEP", share)
    sysm = model.system
    x_car = float(model.track.layout.rail_x[40] + 0.3 * sysm.track.rail_h - sysm.ws_x[0])
    X, V = _wheelset_state(model, 0.0)
    X[sysm.ws_dofs[0, 1]] = 1e-4 - sysm.tables.at(1, 0.0)[TF["VERT"]]
    _, dr, _ = sysm.rail_roll_interp(x_car + sysm.ws_x[0])
    rate = 0.5  # rad/s
    V[dr[1]] = rate
    o = sysm.contact_forces(X, V, x_car, 0.0)[1][0, 1, :, 0]
    r = sysm.tables.at(1, o[O["D"]])
    hc, ey, ang = r[TF["HC"]], r[TF["EY"]], o[O["ANGLE"]]
    assert o[O["N"]] > 1e4 and abs(hc) > 0.1
    expected = share * rate * (hc * np.cos(ang) - ey * np.sin(ang)) / sysm.speed
    assert o[O["ETA"]] == pytest.approx(expected, rel=1e-6, abs=1e-12)
    left = sysm.contact_forces(X, V, x_car, 0.0)[1][0, 0, :, 0]
    assert left[O["ETA"]] == pytest.approx(0.0, abs=1e-12)  # the left rail does not roll


def test_flange_peaks_read_at_instants_that_are_steps():
    from vtcd.coupled.flange_check import flange_step_run

    with pytest.raises(ModelError, match="not a multiple of dt"):
        flange_step_run(None, None, None, dt=1.25e-5, sample_dt=3e-5)
