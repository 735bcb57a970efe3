"""Half a car on one rail: an independent reduced model of the vertical vehicle-track dynamics.

Vertical, symmetric motion of the car of ``vtcd.vehicle`` (car body bounce and pitch, two
bogies' bounce and pitch, four wheels: half of each body, one side's springs) on one
Euler-Bernoulli rail on discrete pad spring-dampers on a rigid base. The rail is a simply
supported beam of length L described by its sine modes (the modal rail of Zhai's
vehicle-track model, Zhai 2020, *Vehicle-Track Coupled Dynamics*, ch. 2), the wheel-rail
contact Hertzian, P = (max(dz, 0) / G)^1.5, and the time integration a classical fourth-order
Runge-Kutta step. Nothing here calls the coupled solver's code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

G_ACC = 9.81


@dataclass(frozen=True)
class HalfCar:
    """Half of each body (one side) and one side's springs (SI)."""

    car_mass: float
    car_pitch: float
    bogie_mass: float
    bogie_pitch: float
    wheel_mass: float
    k_primary: float
    c_primary: float
    k_secondary: float
    c_secondary: float
    bogie_semi_spacing: float
    axle_semi_spacing: float

    @staticmethod
    def from_parameters(p) -> "HalfCar":
        """From a vehicle ParameterSet (per-element suspension values, as in Table 1)."""
        return HalfCar(p["carbody.mass"] / 2, p["carbody.pitch_inertia"] / 2,
                       p["bogie.mass"] / 2, p["bogie.pitch_inertia"] / 2,
                       p["wheelset.mass"] / 2, p["primary.stiffness_z"], p["primary.damping_z"],
                       p["secondary.stiffness_z"], p["secondary.damping_z"],
                       p["layout.bogie_semi_spacing"], p["layout.axle_semi_spacing"])

    def wheel_offsets(self) -> np.ndarray:
        lc, lt = self.bogie_semi_spacing, self.axle_semi_spacing
        return np.array([lc + lt, lc - lt, -lc + lt, -lc - lt])


@dataclass(frozen=True)
class ModalRail:
    """Simply supported rail of length L on pads at ``pads`` (m) on a rigid base."""

    length: float
    bending_stiffness: float   # EI, N m^2
    mass: float                # kg/m
    pads: np.ndarray
    k_pad: float
    c_pad: float
    n_modes: int

    def modes(self, x) -> np.ndarray:
        """Mass-normalised mode shapes sqrt(2 / (m L)) sin(n pi x / L): (len(x), n_modes)."""
        n = np.arange(1, self.n_modes + 1)
        x = np.atleast_1d(np.asarray(x, float))
        return np.sqrt(2 / (self.mass * self.length)) * np.sin(np.outer(x, n) * np.pi
                                                               / self.length)

    def omega2(self) -> np.ndarray:
        n = np.arange(1, self.n_modes + 1)
        return (n * np.pi / self.length) ** 4 * self.bending_stiffness / self.mass


def simulate(car: HalfCar, rail: ModalRail, hertz: float, speed: float, x_front: float,
             travel: float, dt: float, irregularity=None, record_every: int = 1):
    """Run the half car from its front wheel at ``x_front`` over ``travel`` metres; returns
    (times, front-wheel positions, wheel loads P (records, 4)). ``irregularity(x)`` gives the
    rail's vertical irregularity (m, positive down, i.e. a dip) at x."""
    irr = irregularity or (lambda x: np.zeros_like(x))
    offsets = car.wheel_offsets() - car.wheel_offsets()[0]  # from the front wheel
    phi_pad = rail.modes(rail.pads)                          # (n_pads, N)
    w2 = rail.omega2()
    state = _static_state(car, rail, hertz, x_front + offsets, phi_pad, w2, irr)
    n_steps = int(np.ceil(travel / speed / dt))

    def rates(t, y):
        x_w = x_front + speed * t + offsets
        return _rates(y, car, rail, hertz, x_w, phi_pad, w2, irr(x_w))

    times, xs, loads = [], [], []
    y = state
    for i in range(n_steps + 1):
        if i % record_every == 0:
            x_w = x_front + speed * i * dt + offsets
            times.append(i * dt)
            xs.append(x_w[0])
            loads.append(_wheel_loads(y, car, rail, hertz, x_w, irr(x_w)))
        if i == n_steps:
            break
        t = i * dt
        k1 = rates(t, y)
        k2 = rates(t + dt / 2, y + dt / 2 * k1)
        k3 = rates(t + dt / 2, y + dt / 2 * k2)
        k4 = rates(t + dt, y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(times), np.array(xs), np.array(loads)


# state: [q (N), car z, car pitch, bogie z (2), bogie pitch (2), wheel z (4)] then velocities
def _split(y, n):
    m = n + 10
    return y[:n], y[n:m], y[m:m + n], y[m + n:]


def _wheel_loads(y, car, rail, hertz, x_w, z_irr):
    n = rail.n_modes
    q, v, _, _ = _split(y, n)
    z_rail = rail.modes(x_w) @ q
    dz = v[6:10] - z_rail - z_irr
    return (np.maximum(dz, 0.0) / hertz) ** 1.5


def _vehicle_forces(v, vd, car):
    """Suspension and gravity forces on the vehicle coordinates (z down, pitch nose up+)."""
    zc, bc, zt, bt, zw = v[0], v[1], v[2:4], v[4:6], v[6:10]
    vzc, vbc, vzt, vbt, vzw = vd[0], vd[1], vd[2:4], vd[4:6], vd[6:10]
    lc, lt = car.bogie_semi_spacing, car.axle_semi_spacing
    xb = np.array([lc, -lc])
    # secondary: car point above each bogie (z = zc - bc x) against the bogie centre
    ds = (zc - bc * xb) - zt
    fs = car.k_secondary * ds + car.c_secondary * ((vzc - vbc * xb) - vzt)
    # primary: bogie point above each wheel against the wheel
    xa = np.array([lt, -lt, lt, -lt])
    b = np.array([0, 0, 1, 1])
    dp = (zt[b] - bt[b] * xa) - zw
    fp = car.k_primary * dp + car.c_primary * ((vzt[b] - vbt[b] * xa) - vzw)
    f = np.zeros(6)
    f[0] = -fs.sum() + car.car_mass * G_ACC
    f[1] = (fs * xb).sum()
    f[2:4] = fs - np.bincount(b, fp, 2) + car.bogie_mass * G_ACC
    f[4:6] = np.bincount(b, fp * xa, 2)
    wheel = fp + car.wheel_mass * G_ACC
    return f, wheel


def _rates(y, car, rail, hertz, x_w, phi_pad, w2, z_irr):
    n = rail.n_modes
    q, v, qd, vd = _split(y, n)
    phi_w = rail.modes(x_w)
    P = (np.maximum(v[6:10] - phi_w @ q - z_irr, 0.0) / hertz) ** 1.5
    pad = rail.k_pad * (phi_pad @ q) + rail.c_pad * (phi_pad @ qd)
    qdd = -w2 * q - phi_pad.T @ pad + phi_w.T @ P
    body, wheel = _vehicle_forces(v, vd, car)
    mass = np.array([car.car_mass, car.car_pitch, car.bogie_mass, car.bogie_mass,
                     car.bogie_pitch, car.bogie_pitch])
    vdd = np.concatenate([body / mass, (wheel - P) / car.wheel_mass])
    return np.concatenate([qd, vd, qdd, vdd])


def _static_state(car, rail, hertz, x_w, phi_pad, w2, irr):
    """Rail and vehicle in static equilibrium under the static wheel loads."""
    n = rail.n_modes
    p0 = (car.car_mass / 4 + car.bogie_mass / 2 + car.wheel_mass) * G_ACC
    phi_w = rail.modes(x_w)
    K = np.diag(w2) + rail.k_pad * phi_pad.T @ phi_pad
    q = np.linalg.solve(K, phi_w.T @ np.full(4, p0))
    zw = phi_w @ q + irr(x_w) + hertz * p0 ** (2 / 3)
    zt = np.array([zw[:2].mean(), zw[2:].mean()]) + (car.car_mass / 4 + car.bogie_mass / 2) \
        * G_ACC / car.k_primary
    zc = zt.mean() + car.car_mass * G_ACC / (2 * car.k_secondary)
    v = np.concatenate([[zc, 0.0], zt, [0.0, 0.0], zw])
    return np.concatenate([q, v, np.zeros(n), np.zeros(10)])
