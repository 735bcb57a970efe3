"""Flange contact of the coupled model against independent answers: a flanging wheel at full
creep saturation against Nadal's limit, and the contact table on the flange flank against the
geometry it tabulates.

Nadal (1896): a wheel on its flange at contact angle delta, its creep force saturated at mu N
along the flank, transmits Y/Q = (tan delta - mu) / (1 + mu tan delta) when the force points up
the flank (the flange-climb limit) and (tan delta + mu) / (1 - mu tan delta) when it points
down. The wheel is set at d = 6.5 mm (one contact point, on the flank), rolling at a yaw angle
large enough for full saturation, with the pitch rate that leaves it no longitudinal creep.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtcd.contact.builtin_profiles import builtin_profile
from vtcd.contact.geometry import WheelsetGeometry, contact_table
from vtcd.contact.wheelrail import F as TF
from vtcd.coupled.variables import O
from vtcd.errors import ModelError

FLANGE_D = 6.5e-3  # m, right wheel on its flange
YAWS = {"up the flank (flange climb)": 0.05, "down the flank": -0.05}


@dataclass(frozen=True)
class NadalRow:
    case: str
    backend: str
    angle: float       # contact angle of the flanging wheel (rad)
    y_over_q: float    # the model's lateral over vertical force on the rail
    nadal: float       # the closed form at that angle and the friction coefficient
    second_normal: float  # normal force at the wheel's other point (0: one-point contact)
    longitudinal: float   # longitudinal creep force over the normal force


def touching(tables, name, d):
    """Field ``name`` of the right wheel's point that touches (gap 0) at d."""
    rows = tables.at(1, d)
    return np.where(rows[TF["GAP"]] == 0.0, rows[TF[name]], rows[TF[name + "2"]])


def flanging_state(sim, d, yaw=0.0, approach=1e-4):
    """Wheelset 1 at d on its rigid-contact roll and height less ``approach``; the others
    clear of the rails."""
    sysm = sim.system
    X = np.zeros((sysm.n, 1))
    iy, iz, iroll, iyaw, _ = sysm.ws_dofs[0]
    row = sysm.tables.at(1, d)
    X[iy], X[iroll], X[iyaw] = d, row[TF["ROLL"]], yaw
    X[iz] = approach - row[TF["VERT"]]
    for w in range(1, 4):
        X[sysm.ws_dofs[w, 1]] = -0.01
    return X, np.zeros_like(X)


def nadal_rows(sim, backends=("numpy", "numba")) -> list[NadalRow]:
    from vtcd.coupled.kernels import CompiledStepper

    sysm = sim.system
    mu = sysm.tables.material.friction
    x_car = float(sim.track.layout.rail_x[40] - sysm.ws_x[0])  # the wheel over a rail node
    radius = float(touching(sysm.tables, "RADIUS", FLANGE_D))
    gw = sim.window_stations(sim.line_stations(None, 1), 0)
    rows = []
    for case, yaw in YAWS.items():
        X, V = flanging_state(sim, FLANGE_D, yaw)
        V[sysm.ws_dofs[0, 4]] = sysm.speed / sysm.r0 * (1 - sysm.r0 / radius)
        for backend in backends:
            if backend == "numpy":
                out = sysm.contact_forces(X, V, x_car, 0.0)[1]
            else:
                out = CompiledStepper(sim).forces(X, V, gw, x_car, 0.0)[1]
            o = out[0, 1, :, 0]
            t = np.tan(o[O["ANGLE"]])
            nadal = (t - mu) / (1 + mu * t) if yaw > 0 else (t + mu) / (1 - mu * t)
            rows.append(NadalRow(case, backend, float(o[O["ANGLE"]]),
                                 float(o[O["Q"]] / o[O["P"]]), float(nadal),
                                 float(o[O["N2"]]), float(o[O["FX"]] / o[O["N"]])))
    return rows


def flank_angle_error(tables, d=np.linspace(6.31e-3, 6.49e-3, 7)):
    """Largest difference (rad) between the table's contact angle on the flange flank and the
    geometry's at the same relative displacements."""
    geo = contact_table(builtin_profile("s1002", "wheel"), builtin_profile("chn60", "rail"),
                        -np.asarray(d)[::-1], WheelsetGeometry(nominal_radius=0.43))
    exact = geo.contact_angle[1][::-1]
    return float(np.max(np.abs(touching(tables, "ANGLE", d) - exact))), exact


# ---------------------------------------------------------------- flange impact against dt
STEP_AT, STEP_LENGTH, STEP_SIZE = 10.0, 0.5, 0.010  # m: where the alignment step starts (line
# x after the recording start; the leading wheelset is 8.75 m ahead of the car centre, so the
# step lies ahead of every wheelset), its ramp length and its size


def alignment_step(sim, at=STEP_AT, length=STEP_LENGTH, size=STEP_SIZE):
    """Both rails shifted right by ``size``, a linear ramp over ``length`` from line x ``at``."""
    from vtcd.coupled.system import RailIrregularity

    dx = 0.005
    n = int(np.ceil(sim.n_line_slabs * sim.pitch / dx)) + 2
    x = np.arange(n) * dx
    ramp = np.clip((x - sim.x_origin - at) / length, 0.0, 1.0) * size
    return RailIrregularity(0.0, dx, np.zeros((2, n)), np.vstack([ramp, ramp]))


@dataclass(frozen=True)
class FlangeRun:
    dt: float
    P: np.ndarray      # peak wheel loads (kN), leading wheelset [left, right]
    Y: np.ndarray      # peak |lateral force| (kN)
    angle: float       # largest contact angle of a loaded point of either wheel (rad)
    wheel_y: float     # largest |wheelset lateral displacement| (mm)
    rail_y: float      # largest |rail lateral displacement under a wheel| (mm)
    rail_roll: float   # largest |rail roll under a wheel| (mrad)
    seconds: float


def flange_step_run(vehicle, params, tables, dt=5e-5, length=12.0, run_in=1.0,
                    speed=300 / 3.6, sample_dt: float | None = None) -> FlangeRun:
    """The alignment step at ``speed``: peaks on the leading wheelset, from every step's
    contact outputs, or with ``sample_dt`` (a multiple of dt) from those at its multiples only,
    so that runs at several steps are compared at the same instants: on the flange the load
    jumps (measured at dt = 6.25e-6 s: 180 to 245 kN within one step) and falls by 20 kN in
    the next 50 us, so a peak read every 5e-5 s misses 2.5 % of the one read every 6.25e-6 s
    (benchmarks/flange_table_convergence.py --dt-study)."""
    import time

    from vtcd.coupled.simulation import RunSettings, Simulation

    every = 1 if sample_dt is None else int(round(sample_dt / dt))
    if every < 1 or abs(every * dt - (sample_dt or dt)) > 1e-9 * dt:
        raise ModelError(f"sample_dt = {sample_dt!r} s is not a multiple of dt = {dt:g} s")
    t0 = time.perf_counter()
    settings = RunSettings(speed=speed, length=length, run_in=run_in, dt=dt,
                           record_every=every)
    probe = Simulation(vehicle, params, tables, None, settings)
    sim = Simulation(vehicle, params, tables, alignment_step(probe), settings)
    angles = _record_contact_angles(sim)
    ds = sim.run()
    P = ds["wheel_rail_force_z"].values[0, :, 0]  # (time, side), leading wheelset
    Y = ds["wheel_rail_force_y"].values[0, :, 0]
    return FlangeRun(dt, np.nanmax(P, axis=0) / 1e3, np.nanmax(np.abs(Y), axis=0) / 1e3,
                     max(angles),
                     float(np.nanmax(np.abs(ds["wheelset_displacement_y"].values[0, :, 0]))) * 1e3,
                     float(np.nanmax(np.abs(ds["rail_displacement_y"].values[0, :, 0]))) * 1e3,
                     float(np.nanmax(np.abs(ds["rail_roll"].values[0, :, 0]))) * 1e3,
                     time.perf_counter() - t0)


def _record_contact_angles(sim) -> list[float]:
    """A list that the run fills with the largest contact angle of a loaded point of the
    leading wheelset at each block of recorded steps (read from the stepper's buffers)."""
    angles = [0.0]
    make = sim._stepper

    def stepper():
        step = make()

        def run(*args, **kw):
            result = step(*args, **kw)
            out = kw["bufs"][0][:result[5], 0]  # (records, side, OUT, S)
            for n, a in ((O["N"], O["ANGLE"]), (O["N2"], O["ANGLE2"])):
                loaded = out[:, :, n] > 0
                if np.any(loaded):
                    angles.append(float(out[:, :, a][loaded].max()))
            return result
        return run

    sim._stepper = stepper
    return angles
