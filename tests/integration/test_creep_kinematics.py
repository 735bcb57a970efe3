"""Creep forces of the coupled model against a frame-free reference: the rigid slip field of the
wheel on the rail, from the rigid-body motion of the wheelset in space, integrated over the Hertz
patch with Kalker's simplified theory (``vtcd.contact.slip_field``). Every creepage source is
checked on its own: pure rolling on the inclined contacts (spin), yaw angle, lateral
displacement (rolling-radius difference), lateral, vertical, roll, yaw and pitch velocities and a
moving rail; per wheel the creep force vector in space and the spin moment, for the compiled
kernel and the NumPy reference.
"""

import numpy as np
import pytest

from vtcd.contact.creep import she_saturate
from vtcd.contact.slip_field import PatchFlexibilities, simplified_theory_forces
from vtcd.contact.wheelrail import F as TF
from vtcd.coupled.kernels import CompiledStepper
from vtcd.coupled.simulation import RunSettings, Simulation
from vtcd.coupled.system import O

SPEED = 300 / 3.6
# (label, wheelset state y, yaw, vy, vz, vroll, vyaw, vpitch, rail lateral velocity)
CASES = {
    "pure rolling (spin)": dict(),
    "yaw angle": dict(yaw=2e-3),
    "lateral displacement": dict(y=3e-3),
    "lateral velocity": dict(vy=0.05),
    "vertical velocity": dict(vz=0.05),
    "roll velocity": dict(vroll=0.05),
    "yaw velocity": dict(vyaw=0.05),
    "pitch velocity": dict(vpitch=0.2),
    "rail lateral velocity": dict(v_rail=0.03),
    "combined": dict(y=-2e-3, yaw=-1e-3, vy=0.02, vyaw=-0.03, vpitch=0.1),
}


@pytest.fixture(scope="module")
def model(vehicle, tables, track_params):
    sim = Simulation(vehicle, track_params, tables, None,
                     RunSettings(speed=SPEED, length=5.0, run_in=1.0))
    return sim


def _states(sim):
    """Batch of states, one column per case; wheelset 1 in contact with ~70 kN per wheel."""
    sysm, tb = sim.system, sim.tables
    iy, iz, iroll, iyaw, ipitch = sysm.ws_dofs[0]
    X = np.zeros((sysm.n, len(CASES)))
    V = np.zeros_like(X)
    for s, case in enumerate(CASES.values()):
        y = case.get("y", 0.0)
        row = tb.at(1, y)
        X[iy, s], X[iyaw, s] = y, case.get("yaw", 0.0)
        X[iroll, s] = row[TF["ROLL"]]  # the rigid-contact roll: both wheels touch equally
        X[iz, s] = 7.0e-5 - row[TF["VERT"]]
        V[iy, s], V[iz, s], V[iroll, s] = case.get("vy", 0.0), case.get("vz", 0.0), \
            case.get("vroll", 0.0)
        V[iyaw, s], V[ipitch, s] = case.get("vyaw", 0.0), case.get("vpitch", 0.0)
        V[sim.op.rail_dofs[:, :, 2].ravel(), s] = case.get("v_rail", 0.0)
    return X, V


def _rot_z(a):
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def _rot_x(a):
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def _reference(sim, X, V, out, s, side):
    """Creep force vector (N, track axes) and spin moment (N m) on one wheel of wheelset 1."""
    sysm, tb = sim.system, sim.tables
    iy, iz, iroll, iyaw, ipitch = sysm.ws_dofs[0]
    case = list(CASES.values())[s]
    d = X[iy, s]
    row = tb.at(side, d)
    normal_force = out[0, side, O["N"], s]
    cbrt = np.cbrt(normal_force)
    a, b = row[TF["A1"]] * cbrt, row[TF["B1"]] * cbrt
    flex = PatchFlexibilities.kalker(a, b, tb.material.shear_modulus,
                                     *(row[TF[k]] for k in ("C11", "C22", "C23", "C33")))
    # contact normal: the rail surface leans towards the track centre by the contact angle
    # (flanges inside), pointing into the wheel (up, z down)
    inward = 1.0 if side == 0 else -1.0
    delta = row[TF["ANGLE"]]
    normal = np.array([0.0, inward * np.sin(delta), -np.cos(delta)])
    # the wheelset in space: centre velocity, angular velocity (spin about its yawed and
    # rolled axle at V / r0 less the pitch rate), contact point below the axle
    yaw, roll = X[iyaw, s], X[iroll, s]
    rotation = _rot_z(yaw) @ _rot_x(roll)
    axle = rotation @ np.array([0.0, 1.0, 0.0])
    omega = -(SPEED / sysm.r0 - V[ipitch, s]) * axle + np.array([V[iroll, s], 0.0, V[iyaw, s]])
    centre_velocity = np.array([SPEED, V[iy, s], V[iz, s]])
    # the contact point lies at the rolling radius from the axle; the table gives its lateral
    # offset in track axes, yc = eta cos(roll) - r sin(roll) for axle coordinate eta
    radius = row[TF["RADIUS"]]
    eta = (row[TF["YC"]] + radius * np.sin(roll)) / np.cos(roll)
    arm = rotation @ np.array([0.0, eta, radius])
    rail_velocity = np.array([0.0, case.get("v_rail", 0.0), 0.0])

    def slip(points):
        return centre_velocity + np.cross(omega, points) - rail_velocity

    force, moment = simplified_theory_forces(arm, normal, [1.0, 0.0, 0.0], SPEED, a, b, flex,
                                             slip)
    # Shen-Hedrick-Elkins saturation: one factor on all components (as in the model)
    mag = np.linalg.norm(force)
    sat = she_saturate(mag, 0.0, moment, normal_force, tb.material.friction)
    factor = sat[0] / mag if mag > 0 else 1.0
    return force * factor, moment * factor, normal


def _kernel_creep(out, s, side, normal):
    """Creep force vector on the wheel from the model's outputs in track axes: (FX, f_y, f_z)
    less the normal force along the normal."""
    outward = -1.0 if side == 0 else 1.0
    f = np.array([out[0, side, O["FX"], s], -outward * out[0, side, O["Q"], s],
                  -out[0, side, O["P"], s]])
    return f - out[0, side, O["N"], s] * normal


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_every_creep_term_matches_the_frame_free_slip_integral(model, backend):
    sim = model
    X, V = _states(sim)
    stations = sim.window_stations(sim.line_stations(None, X.shape[1]), 0)
    x_car = sim.x_start
    if backend == "numba":
        _, out = CompiledStepper(sim).forces(X, V, stations, x_car, 0.0)
    else:
        _, out = sim.system.contact_forces(X, V, x_car, 0.0)
    for s, label in enumerate(CASES):
        for side in (0, 1):
            assert 3e4 < out[0, side, O["N"], s] < 1.2e5, label
            ref_f, ref_m, normal = _reference(sim, X, V, out, s, side)
            got = _kernel_creep(out, s, side, normal)
            scale = np.linalg.norm(ref_f)
            assert np.linalg.norm(got - ref_f) < 0.01 * scale + 1.0, (label, side, got, ref_f)
            m = out[0, side, O["MZ"], s]
            assert abs(m - ref_m) < 0.01 * abs(ref_m) + 0.05, (label, side, m, ref_m)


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
