"""The coupled model against the independent half-car model (``half_vehicle``) on a case both
describe: vertical, symmetric (the same vertical irregularity under both rails, none lateral),
Euler-Bernoulli rails on pads on a base made rigid (very stiff CA mortar and slab)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtcd.contact.wheelrail import F as TF
from vtcd.coupled.simulation import RunSettings, Simulation
from vtcd.coupled.system import RailIrregularity
from vtcd.irregularity.grid import on_grid
from vtcd.reference.half_vehicle import HalfCar, ModalRail, simulate

RIGID_BASE = {"rail.beam": "euler", "cam.stiffness_z": 1e11, "slab.youngs_modulus": 1e12}


@dataclass(frozen=True)
class Comparison:
    std_coupled: np.ndarray     # N, per wheelset (front first)
    std_reduced: np.ndarray
    max_coupled: np.ndarray
    max_reduced: np.ndarray
    rms_difference: np.ndarray  # N, of the two force histories, per wheelset


def compare(vehicle, tables, track_params, speed: float = 300 / 3.6, length: float = 30.0,
            run_in: float = 20.0, irregularity_z=None, n_modes_per_m: float = 5.0,
            margin: float = 25.0) -> Comparison:
    """Both models over the same line; ``irregularity_z`` (x0, dx, z) on the line, or smooth."""
    params = track_params.with_values(RIGID_BASE)
    probe = Simulation(vehicle, params, tables, None, RunSettings(length=length, run_in=run_in,
                                                                  speed=speed))
    dt = min(2.5e-5, 0.95 * probe.stable_dt(probe.line_stations(None, 1)))
    every = max(1, int(round(1e-4 / dt)))
    irr = None
    if irregularity_z is not None:
        x0, dx, z = irregularity_z
        irr = RailIrregularity(x0, dx, np.stack([z, z]), np.zeros((2, z.size)))
    sim = Simulation(vehicle, params, tables, irr,
                     RunSettings(length=length, run_in=run_in, speed=speed, dt=dt,
                                 record_every=every))
    ds = sim.run().isel(sample=0)
    order = np.argsort(-sim.system.ws_x)  # front wheelset first
    P_c = ds["wheel_rail_force_z"].values[:, order, 0]
    t_c = ds["time"].values
    # the reduced model on the same pads, its rail from `margin` behind the last wheel to
    # `margin` ahead of the front wheel at the end
    ws_x = sim.system.ws_x[order]
    x_lo = sim.x_start + ws_x[-1] - margin
    x_hi = sim.x_start + ws_x[0] + speed * t_c[-1] + margin
    pads = sim.line_pad_x[(sim.line_pad_x > x_lo) & (sim.line_pad_x < x_hi)] - x_lo
    p = params
    rail = ModalRail(x_hi - x_lo, p["rail.youngs_modulus"] * p["rail.second_moment_y"],
                     p["rail.mass_per_length"], pads, p["pad.stiffness_z"], p["pad.damping_z"],
                     int(n_modes_per_m * (x_hi - x_lo)))
    row = tables.at(0, 0.0)
    hertz = row[TF["GH"]] / row[TF["COS"]] ** (5 / 3)  # vertical force P = cos(d) N
    if irr is None:
        z_of = None
    else:
        def z_of(xr):  # the interpolant the coupled model reads (vtcd.irregularity.grid)
            return on_grid(z, x0, dx, xr + x_lo)[0]
    dt_r = 2e-5
    t_r, _, P_r = simulate(HalfCar.from_parameters(vehicle.params), rail, hertz, speed,
                           sim.x_start + ws_x[0] - x_lo, speed * t_c[-1], dt_r,
                           irregularity=z_of, record_every=int(round(1e-4 / dt_r)))
    P_r_at = np.stack([np.interp(t_c, t_r, P_r[:, w]) for w in range(4)], axis=1)
    return Comparison(P_c.std(axis=0), P_r_at.std(axis=0), P_c.max(axis=0), P_r_at.max(axis=0),
                      np.sqrt(((P_c - P_r_at) ** 2).mean(axis=0)))
