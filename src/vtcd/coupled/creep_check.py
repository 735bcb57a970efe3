"""The coupled model's creep forces against the frame-free reference of
``vtcd.contact.slip_field``: per wheel of wheelset 1, the rigid slip field of the wheel on the
rail from the wheelset's rigid-body motion in space, integrated over the Hertz patch with
Kalker's simplified theory, for each creepage source on its own (pure rolling on the inclined
contacts: spin; yaw angle; lateral displacement: rolling-radius difference; lateral, vertical,
roll, yaw and pitch velocities; a moving rail) and all together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtcd.contact.creep import she_saturate
from vtcd.contact.slip_field import PatchFlexibilities, simplified_theory_forces
from vtcd.contact.wheelrail import F as TF
from vtcd.coupled.variables import O

SPEED = 300 / 3.6
# label -> wheelset 1 state (y, yaw; velocities vy, vz, vroll, vyaw, vpitch) and the rail's lateral
# velocity v_rail; what is not given is 0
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


def check_states(sim):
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


def frame_free_creep(sim, X, V, out, s, side):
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


def model_creep(out, s, side, normal):
    """Creep force vector on the wheel from the model's outputs in track axes: (FX, f_y, f_z)
    less the normal force along the normal."""
    outward = -1.0 if side == 0 else 1.0
    f = np.array([out[0, side, O["FX"], s], -outward * out[0, side, O["Q"], s],
                  -out[0, side, O["P"], s]])
    return f - out[0, side, O["N"], s] * normal



@dataclass(frozen=True)
class CreepDeviation:
    case: str
    side: int
    normal_force: float      # N
    force_error: float       # N, |model - reference| of the creep force vector
    force_scale: float       # N, |reference|
    moment_error: float      # N m
    moment_scale: float      # N m


def creep_check(sim, backend: str = "numba") -> list[CreepDeviation]:
    """Every case and wheel of wheelset 1 with the compiled kernel or the NumPy reference."""
    from vtcd.coupled.kernels import CompiledStepper

    X, V = check_states(sim)
    stations = sim.window_stations(sim.line_stations(None, X.shape[1]), 0)
    x_car = sim.x_start
    if backend == "numba":
        _, out = CompiledStepper(sim).forces(X, V, stations, x_car, 0.0)
    else:
        _, out = sim.system.contact_forces(X, V, x_car, 0.0)
    rows = []
    for s, label in enumerate(CASES):
        for side in (0, 1):
            ref_f, ref_m, normal = frame_free_creep(sim, X, V, out, s, side)
            got = model_creep(out, s, side, normal)
            m = out[0, side, O["MZ"], s]
            rows.append(CreepDeviation(label, side, float(out[0, side, O["N"], s]),
                                       float(np.linalg.norm(got - ref_f)),
                                       float(np.linalg.norm(ref_f)), float(abs(m - ref_m)),
                                       float(abs(ref_m))))
    return rows
