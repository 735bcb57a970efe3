"""Time-domain hunting bifurcation scan with the coupled model.

At each speed of a list, the whole vehicle starts displaced laterally on a smooth, straight
slab track (irregularity none): a small and a large initial offset run as two samples of one
batch. Past the run-in the motion either dies out or settles on a limit cycle; its amplitude
(the largest wheelset lateral displacement over the last quarter of the run) and frequency
(zero crossings) are recorded against speed. The small offset gives the branch a vehicle
reaches from near-centred running (its onset is where the centred running loses stability,
to compare with the linear critical speed); the large offset starts on the large-amplitude
branch and keeps hunting down to the lower fold of a subcritical loop (the "nonlinear
critical speed"). A third branch continues the hunting motion downward: the highest speed starts
from the large offset, each lower speed from the vehicle's final lateral state (displacements and
velocities of every body's lateral, roll and yaw motion) at the speed above, as a numerical
continuation in speed does; the lowest speed at which it still hunts is the estimate of the
nonlinear critical speed (the fold of the loop). Both branches together show the loop (True, "Dynamics of railway vehicle
systems", in Iwnicki ed., Handbook of Railway Vehicle Dynamics, 2006, Ch. 9: the subcritical
Hopf bifurcation of hunting).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtcd.errors import VtcdError

HUNTING_AMPLITUDE = 0.5e-3   # m: a wheelset still moving this much at the end is hunting
DECAY_RATIO = 0.8            # and its last-eighth amplitude keeps this share of the one before


MAX_OFFSET = 0.009  # m: the largest initial lateral offset (the flange is reached near 6.5 mm)


@dataclass(frozen=True)
class ScanSettings:
    speeds: tuple[float, ...]                 # m/s
    offsets: tuple[float, float] = (0.5e-3, 6.0e-3)  # m: small, large initial offset
    length: float = 300.0                     # m run after the run-in
    run_in: float = 0.0                       # m
    dt: float = 5.0e-5                        # s
    record_every: int = 20

    def __post_init__(self):
        if not self.speeds or min(self.speeds) <= 0 or max(self.speeds) > 300.0:
            raise VtcdError(f"speeds {list(self.speeds)} m/s must be in (0, 300] m/s")
        if not 0 < self.offsets[0] < self.offsets[1] <= MAX_OFFSET * (1 + 1e-12):
            shown = ", ".join(f"{o * 1e3:g}" for o in self.offsets)
            raise VtcdError(f"offsets ({shown}) mm: give small < large in (0, "
                            f"{MAX_OFFSET * 1e3:g} mm]")
        if not 20.0 <= self.length <= 5000.0:
            raise VtcdError(f"length = {self.length:g} m must be in [20, 5000] m")


CARRIED_DOFS = {"wheelset": ("y", "yaw"), "other": ("y", "roll", "yaw")}  # continued motion
BRANCHES = ("small offset", "large offset", "continued from above")


def carried_dofs(sim) -> np.ndarray:
    """Global indices of the lateral-plane DOFs a continuation carries from speed to speed
    (the wheelsets' vertical and roll motion follows the contact and is not carried)."""
    veh, n_t = sim.vehicle, sim.system.n_t
    return np.array([n_t + veh.dof_index(b.name, d) for b in veh.bodies
                     for d in CARRIED_DOFS["wheelset" if b.name.startswith("wheelset")
                                       else "other"]])


class _ShiftedStart:
    """A Simulation whose start departs, per sample, from its static state at rest: the carried
    DOFs displaced by ``dx`` and moving with ``dv`` (both (n_carried, S)), each wheelset's
    height and roll moved with its lateral displacement along the contact tables' rigid
    configuration (a wheelset shifted at its centred roll would start up to 1 MN deep on its
    throat and be thrown off its rails)."""

    def __init__(self, sim, dx: np.ndarray, dv: np.ndarray):
        self.idx, self.base = carried_dofs(sim), None
        static = sim.static_state

        def shifted(stations, x_car, x_w0):
            X = static(stations, x_car, x_w0)
            self.base = X[self.idx].copy()
            before = _rigid_contact(sim, X)
            X[self.idx] += dx
            after = _rigid_contact(sim, X)
            iz, iroll = sim.system.ws_dofs[:, 1], sim.system.ws_dofs[:, 2]
            X[iz] -= after[0] - before[0]
            X[iroll] += after[1] - before[1]
            return X

        def moving(X):
            V = np.zeros_like(X)
            V[self.idx] = dv
            return V

        sim.static_state, sim.start_velocity = shifted, moving

    def final_departure(self, sim) -> tuple[np.ndarray, np.ndarray]:
        """The carried DOFs' displacement from the static state, and velocity, at the end."""
        X, V = sim.last_state
        return X[self.idx] - self.base, V[self.idx].copy()


def _rigid_contact(sim, X) -> tuple[np.ndarray, np.ndarray]:
    """The tables' rigid-contact rise VERT and roll ROLL (each (4 wheelsets, S)) at the
    wheelsets' lateral displacements in X."""
    from vtcd.contact.wheelrail import F

    row = sim.system.tables.at(1, X[sim.system.ws_dofs[:, 0]])
    return row[F["VERT"]], row[F["ROLL"]]


def limit_cycle(y: np.ndarray, t: np.ndarray) -> tuple[float, float, bool]:
    """Amplitude (m, over the last quarter), frequency (Hz, upward zero crossings over the last
    half) and hunting flag (amplitude above HUNTING_AMPLITUDE and the last eighth's amplitude
    at least DECAY_RATIO of the eighth before) of a lateral history y(t)."""
    n = y.size
    last, before = y[7 * n // 8:], y[3 * n // 4:7 * n // 8]
    amp = float(np.max(np.abs(y[3 * n // 4:])))
    tail = y[n // 2:] - np.mean(y[n // 2:])
    ts = t[n // 2:]
    up = np.flatnonzero((tail[:-1] < 0) & (tail[1:] >= 0))
    freq = float((up.size - 1) / (ts[up[-1]] - ts[up[0]])) if up.size > 2 else np.nan
    steady = np.max(np.abs(last)) >= DECAY_RATIO * np.max(np.abs(before))
    return amp, freq, bool(amp > HUNTING_AMPLITUDE and steady)


def run_speed(vehicle, track_params, tables, speed: float, settings: ScanSettings,
              carried: tuple[np.ndarray, np.ndarray] | None = None):
    """The small and the large offset at one speed, and (with ``carried``, the displacement
    and velocity of the carried DOFs) a third sample started from a moving state. Returns
    (amplitude, frequency, hunting) per sample, the histories of wheelset 1 (sample, time),
    and the final (displacement, velocity) of the carried DOFs per sample."""
    from vtcd.coupled.simulation import RunSettings, Simulation

    sim = Simulation(vehicle, track_params, tables, None,
                     RunSettings(speed=speed, dt=settings.dt, length=settings.length,
                                 run_in=settings.run_in, record_every=settings.record_every,
                                 max_speed=300.0))
    idx = carried_dofs(sim)
    S = 2 if carried is None else 3
    dx, dv = np.zeros((idx.size, S)), np.zeros((idx.size, S))
    lateral = np.array([vehicle.names[i - sim.system.n_t].endswith(".y") for i in idx])
    dx[lateral, 0], dx[lateral, 1] = settings.offsets
    if carried is not None:
        dx[:, 2], dv[:, 2] = carried
    start = _ShiftedStart(sim, dx, dv)
    ds = sim.run(n_samples=S)
    t = ds["time"].values
    y = ds["wheelset_displacement_y"].values   # (sample, time, wheelset)
    rows = []
    for s in range(S):
        per_ws = [limit_cycle(np.nan_to_num(y[s, :, w]), t) for w in range(y.shape[2])]
        rows.append(max(per_ws, key=lambda r: r[0]))
    return rows, y[:, :, 0], start.final_departure(sim)


def hunting_scan(vehicle, track_params, tables, settings: ScanSettings, progress=None):
    """The scan as an xarray Dataset: amplitude, frequency and hunting flag per (branch,
    speed), the onset speed of the two offset branches and the lowest hunting speed of the
    continued branch (NaN when none hunts). Speeds run from the highest down; the continued
    branch stops (NaN) below the first speed where its motion dies out."""
    import xarray as xr

    speeds = np.array(sorted(settings.speeds), float)
    amp = np.full((3, speeds.size), np.nan)
    freq = np.full_like(amp, np.nan)
    hunt = np.zeros(amp.shape, bool)
    carried = None
    for j, i in enumerate(range(speeds.size - 1, -1, -1)):
        rows, _, final = run_speed(vehicle, track_params, tables, float(speeds[i]), settings,
                                   carried)
        source = 1 if j == 0 else 2   # the top speed's large offset starts the branch
        continued = rows[source] if j == 0 or carried is not None else None
        for b, row in enumerate([*rows[:2], continued]):
            if row is not None:
                amp[b, i], freq[b, i], hunt[b, i] = row
        alive = continued is not None and continued[2]
        carried = (final[0][:, source], final[1][:, source]) if alive else None
        if progress is not None:
            progress(speeds[i], rows)
    ds = xr.Dataset(
        {"amplitude": (("branch", "speed"), amp, {"units": "m", "long_name":
                       "largest wheelset lateral displacement over the last quarter"}),
         "frequency": (("branch", "speed"), freq, {"units": "Hz", "long_name":
                       "frequency of the lateral motion over the last quarter"}),
         "hunting": (("branch", "speed"), hunt.astype(np.int8), {"units": "1", "long_name":
                     "1 where the motion settles on a limit cycle"})},
        coords={"speed": ("speed", speeds, {"units": "m/s"}),
                "branch": ("branch", list(BRANCHES)),
                "initial_offset": ("branch", np.array([*settings.offsets, np.nan]),
                                   {"units": "m", "long_name": "initial lateral offset "
                                    "(the continued branch starts from the state above)"})})
    for b, name in enumerate(("onset_small_offset", "onset_large_offset",
                              "nonlinear_critical_speed")):
        on = speeds[hunt[b]]
        ds.attrs[name + "_m_s"] = float(on.min()) if on.size else float("nan")
    ds.attrs.update(length_m=settings.length, dt_s=settings.dt,
                    hunting_amplitude_m=HUNTING_AMPLITUDE)
    return ds


def hunting_figure(ds, path, linear_speed: float | None = None,
                   lowest_linear: float | None = None):
    """Limit-cycle amplitude against speed, every branch; the linear critical speed at 3 mm
    (dashed) and the lowest over amplitudes (dotted) marked."""
    from vtcd.plotting import pyplot, save_figure

    plt = pyplot()
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True)
    v = ds["speed"].values * 3.6
    for b, (mark, name) in enumerate(zip("ov^", ds["branch"].values)):
        off = float(ds["initial_offset"].values[b]) * 1e3
        label = f"{name} ({off:g} mm)" if np.isfinite(off) else str(name)
        ax.plot(v, ds["amplitude"].values[b] * 1e3, mark + ("-" if b < 2 else "--"),
                label=label, ms=4 if b == 2 else 6)
        f = np.where(ds["hunting"].values[b] > 0, ds["frequency"].values[b], np.nan)
        bx.plot(v, f, mark + "-")
    for a in (ax, bx):
        for speed, style in ((linear_speed, "--"), (lowest_linear, ":")):
            if speed is not None and np.isfinite(speed):
                a.axvline(speed * 3.6, color="k", ls=style, lw=1)
        a.grid(alpha=0.3)
    ax.set_ylabel("wheelset lateral amplitude (mm)")
    bx.set_ylabel("hunting frequency (Hz)")
    bx.set_xlabel("speed (km/h)")
    ax.legend(title="initial offset; linear $V_c$: dashed at 3 mm, dotted lowest")
    return save_figure(fig, path)
