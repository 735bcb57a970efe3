"""The coupled model against the time step: one run at dt, dt/2, dt/4, ..., each recorded at
the same instants, the successive differences of the wheel-rail force histories and the
observed order of accuracy log2(e_k / e_k+1). Zhai's explicit method is second order (Zhai
1996, Int. J. Numer. Meth. Eng. 39, 4199-4214), so where the steps resolve the response the
observed order is 2 (measured: from dt = 6.25e-6 s down at 300 km/h); at coarser steps the
differences of the history are mostly at 3.8-4.1 kHz, the track's highest modes, not yet
resolved, while the force's standard deviation already converges at second order
(benchmarks/time_step_convergence.py), so it is reported at each step too."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtcd.coupled.integrators import zhai_integrate
from vtcd.coupled.simulation import RunSettings, Simulation
from vtcd.errors import ModelError


@dataclass(frozen=True)
class StepStudy:
    dts: tuple[float, ...]        # s, halving
    rms_diff: tuple[float, ...]   # N, rms over time and wheels of P(dts[k]) - P(dts[k + 1])
    orders: tuple[float, ...]     # log2(rms_diff[k] / rms_diff[k + 1])
    std: tuple[float, ...]        # N, the force's standard deviation (mean over the wheels)

    def order_below(self, dt: float) -> np.ndarray:
        """The observed orders from the differences whose coarser step is at most dt."""
        return np.array([o for d, o in zip(self.dts, self.orders) if d <= dt * (1 + 1e-9)])


def observed_orders(diffs) -> tuple[float, ...]:
    """log2 of the ratios of successive differences (each level's step half the last's)."""
    e = np.asarray(diffs, float)
    return tuple(float(v) for v in np.log2(e[:-1] / e[1:]))


def step_convergence(vehicle, tables, params, irregularity=None, dt0: float = 5e-5,
                     levels: int = 7, length: float = 2.5, speed: float = 300 / 3.6,
                     **settings) -> StepStudy:
    """Runs from the static state over ``length`` m at dt0 / 2^k, k < levels, recorded every
    dt0; the wheel-rail vertical force histories of the 8 wheels are compared level by level."""
    if levels < 3:
        raise ModelError(f"levels = {levels}; an order needs at least 3 time steps")
    dts = tuple(dt0 / 2**k for k in range(levels))
    forces = []
    for k, dt in enumerate(dts):
        sim = Simulation(vehicle, params, tables, irregularity,
                         RunSettings(dt=dt, speed=speed, record_every=2**k, length=length,
                                     run_in=0.0, **settings))
        ds = sim.run().isel(sample=0)
        forces.append(ds["wheel_rail_force_z"].values.reshape(ds.sizes["time"], -1)
                      .astype(float))
    n = min(f.shape[0] for f in forces)  # the finest runs may end one record later
    diffs = [float(np.sqrt(np.mean((a[:n] - b[:n]) ** 2))) for a, b in zip(forces, forces[1:])]
    return StepStudy(dts, tuple(diffs), observed_orders(diffs),
                     tuple(float(f[:n].std(axis=0).mean()) for f in forces))


def oscillator_orders(dts=(1 / 256, 1 / 512, 1 / 1024, 1 / 2048), zeta: float = 0.05,
                      f: float = 2.0, t_end: float = 1.125) -> tuple[float, ...]:
    """Observed orders of Zhai's method on x'' + 2 zeta w x' + w^2 x = 0, x(0) = 1, against the
    closed form at t_end (the halving steps ``dts`` must divide it)."""
    w = 2 * np.pi * f
    wd = w * np.sqrt(1 - zeta**2)
    errors = []
    for dt in dts:
        n = int(round(t_end / dt))
        hist = zhai_integrate(lambda x, v, t: -w * w * x - 2 * zeta * w * v, np.array([1.0]),
                              np.array([0.0]), dt, n)
        t = n * dt
        exact = np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta * w / wd * np.sin(wd * t))
        errors.append(abs(hist[-1, 0] - exact))
    return observed_orders(errors)
