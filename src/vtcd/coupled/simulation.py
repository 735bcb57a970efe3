"""Build once, run many: the coupled vehicle-slab-track simulation over a line.

``Simulation(...)`` builds the track window, the vehicle, the contact tables and the
irregularity once; ``run(fields)`` advances a batch of samples (one column each) through
static initialisation, the run-in and the recorded length, and returns an xarray Dataset.

The track is a cyclic moving window (the paper's "cyclic calculation method", Xu 2022): a few
slabs around the vehicle; each time the vehicle has advanced one slab pitch, the rear slab's
DOFs are dropped, the state shifts by one slab block and a fresh slab enters at the front with
the next slab's pad and CAM values. ``window="full"`` keeps the whole line in memory (checks).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from vtcd.contact.wheelrail import F as TF
from vtcd.contact.wheelrail import WheelRailTables
from vtcd.errors import ModelError, StaticStallError
from vtcd.coupled.integrators import Zhai, check_dt, stable_dt
from vtcd.coupled.results import PROBE_FIELDS
from vtcd.params import ParameterSet
from vtcd.coupled.system import O, OUT, CoupledSystem, RailIrregularity
from vtcd.coupled.variables import FIELD_SIDE
from vtcd.track import SlabTrack, TrackLayout, TrackMesh
from vtcd.track.fields import FieldResolver
from vtcd.track.operator import STATION_KEYS, TrackOperator
from vtcd.vehicle.model import Vehicle


@dataclass(frozen=True)
class RunSettings:
    speed: float = 300 / 3.6          # m/s
    dt: float = 5.0e-5                # s
    length: float = 500.0             # m recorded after the run-in
    run_in: float = 30.0              # m run before recording starts
    window: str = "cyclic"            # "cyclic" or "full"
    window_slabs: int = 8             # 52 m; see benchmarks/window_convergence.py
    rail_elements_per_bay: int = 2    # rail beam elements per pad spacing (track mesh)
    record_every: int = 10            # keep every n-th step
    probes: tuple[float, ...] = ()    # line positions (m) for rail / slab responses
    backend: str = "numba"            # "numba" (compiled) or "numpy" (reference)
    zhai: Zhai = field(default_factory=Zhai)
    max_speed: float = 150.0          # m/s; the hunting scan runs beyond service speeds

    def __post_init__(self):
        if not 1.0 <= self.speed <= self.max_speed:
            raise ModelError(f"speed = {self.speed:g} m/s is outside [1, {self.max_speed:g}] "
                             "m/s")
        if self.length <= 0 or self.run_in < 0:
            raise ModelError(f"length = {self.length:g} m must be positive and run_in = "
                             f"{self.run_in:g} m non-negative")
        if self.window not in ("cyclic", "full"):
            raise ModelError(f"window = {self.window!r}; use 'cyclic' or 'full'")
        if not 4 <= self.window_slabs <= 60:
            raise ModelError(f"window_slabs = {self.window_slabs}; use 4 to 60 slabs")
        if not (isinstance(self.rail_elements_per_bay, int)
                and 1 <= self.rail_elements_per_bay <= 16):
            raise ModelError(f"rail_elements_per_bay = {self.rail_elements_per_bay!r}; give an "
                             "integer from 1 to 16")
        if not (isinstance(self.record_every, int) and self.record_every >= 1):
            raise ModelError(f"record_every = {self.record_every!r}; give a positive integer")
        if self.backend not in ("numba", "numpy"):
            raise ModelError(f"backend = {self.backend!r}; use 'numba' or 'numpy'")


# relative residual of the static initialisation accepted when Newton's method stalls (a step
# that lowers the residual by less than 0.1 %; measured stalls: 1e-7 of the weight on the
# default case, 1.2e-5 with friction on a 4-per-bay Euler rail, 1.7e-5 on the Section 4.2
# samples); otherwise Newton goes on to 1e-8. After SLOW_AFTER steps a step that does not halve
# the residual counts as a stall too (measured: a linear rate of 0.8 per step on a random-pad
# sample whose tangent misses part of the contact's stiffness)
STATIC_STALL_TOL = 1e-4
SLOW_AFTER = 15
# a start without any descent direction (a kink of the two-point contact law under the rolled
# rail head; measured 2.0e-3 of the weight at one wheelset on a 1 km random-pad sample) is
# handed to the run-in when below this share of the weight
STATIC_SETTLE_TOL = 5e-3
# the static Newton iterations' contact tangent: "difference" (central differences of the
# contact forces, every dependence in it) or "hertz" (the vertical Hertz springs alone, kept
# to time against); the difference step (m for displacements, rad for rolls) is 1e-3 of the
# Hertz approach under a wheel load (about 1e-4 m), so the truncation error is near 1e-6 of
# the tangent and the round-off (1e-16 of 1e5 N over 2e-7) far below it
STATIC_TANGENT = "difference"
CONTACT_DIFFERENCE_STEP = 1e-7
# the cyclic window shifts once the car is within this distance (m) of the shift position: the
# running sum of the position's steps strays from the exact multiple by round-off (1e-11 m
# over 1e5 steps), so that a run whose car lands on the shift position shifts there whatever
# the round-off; the steps to the next shift are counted with the same tolerance (counted
# with another, a start 1e-11 m short of such a position shifted a step later: 2e-5 of the
# wheel load and 2e-3 of the rail acceleration, benchmarks/start_position_sensitivity.py)
WINDOW_SHIFT_TOL = 1e-9
# the compiled stepper records the probes inside its step loop (False: it returns to Python at
# each record while a probe is in the window, as the NumPy stepper does; kept to time against)
COMPILED_PROBES = True


def _backtrack(x, dx, norm, residual, K, free):
    """The Newton step x - s dx with the largest s = 2^-k (k < 20) that lowers the residual's
    norm below ``norm`` (else the last tried): (x, R, out, gain in the norm)."""
    step = 1.0
    for _ in range(20):  # Hertz springs stiffen and lift off
        trial = x.copy()
        trial[free] -= step * dx
        R_t, out_t = residual(trial, K)
        if np.linalg.norm(R_t[free]) < norm:
            break
        step *= 0.5
    return trial, R_t, out_t, np.linalg.norm(R_t[free]) / norm


class Simulation:
    """The coupled model of one vehicle on one line, ready to run batches of samples."""

    def __init__(self, vehicle: Vehicle, track_params: ParameterSet, tables: WheelRailTables,
                 irregularity: RailIrregularity | None, settings: RunSettings = RunSettings()):
        self.vehicle, self.params, self.tables, self.settings = vehicle, track_params, tables, settings
        s = settings
        pitch = track_params["slab.length"] + track_params["slab.gap"]
        self.pitch = pitch
        half_vehicle = float(np.max(np.abs([vehicle.body(w).position[0]
                                            for w in vehicle.wheelsets])))
        window_length = s.window_slabs * pitch
        if window_length < 2 * half_vehicle + 4 * pitch:
            raise ModelError(f"a {s.window_slabs}-slab window ({window_length:g} m) is too short "
                             f"for a {2 * half_vehicle:g} m vehicle; use at least "
                             f"{int(np.ceil(2 * half_vehicle / pitch)) + 4} slabs")
        self.x_start = start_position(s.window_slabs, pitch)  # car centre at t = 0
        self.travel = s.run_in + s.length
        self.n_line_slabs = s.window_slabs + int(np.ceil(self.travel / pitch)) + 1
        mesh = TrackMesh(rail_elements_per_bay=s.rail_elements_per_bay)
        self.line_layout = TrackLayout(track_params, self.n_line_slabs, mesh)
        # functions of position are given in the user's line coordinates: x = 0 where the
        # recording starts
        self.x_origin = self.x_start + s.run_in
        self.line_resolver = FieldResolver(track_params, self.line_layout, self.x_origin)
        if s.window == "cyclic":
            self._check_uniform_for_cyclic()
            n_window = s.window_slabs
        else:
            n_window = self.n_line_slabs
        self.track = SlabTrack(track_params, n_window, mesh, x_origin=self.x_origin)
        self.op = TrackOperator(self.track)
        irr = irregularity if irregularity is not None else RailIrregularity.none(
            self.n_line_slabs * pitch)
        self.system = CoupledSystem(vehicle, self.op, tables, irr, s.speed)
        self.n_steps = int(np.ceil(self.travel / s.speed / s.dt))
        self.n_run_in = int(np.floor(s.run_in / s.speed / s.dt))

    # ------------------------------------------------------------------ fields
    def _check_uniform_for_cyclic(self):
        for key, value in self.params.values.items():
            if key in STATION_KEYS or key.startswith(("track.", "pad.spacing", "slab.length",
                                                    "slab.width", "slab.gap", "rail.beam")):
                continue
            if callable(value) or np.ndim(value) > 0:
                raise ModelError(f"{key} varies along the line; with the cyclic window only pad "
                                 f"and CAM keys may vary ({', '.join(STATION_KEYS)}); run with "
                                 "window = 'full' for a varying rail or slab")

    @property
    def n_line_pads(self) -> int:
        return self.line_layout.n_pads

    @property
    def line_pad_x(self) -> np.ndarray:
        return self.line_layout.pad_x

    def line_stations(self, fields: dict | None, n_samples: int) -> dict[str, np.ndarray]:
        """Per-(pad, side) values along the whole line for every station key: (n_stations, S).

        ``fields[key]`` overrides a key per sample: (S, n_pads) or (S, n_pads, 2) in SI."""
        out = {}
        fields = fields or {}
        unknown = [k for k in fields if k not in STATION_KEYS]
        if unknown:
            raise ModelError(f"{', '.join(unknown)} cannot vary per sample; per-sample keys are "
                             f"{', '.join(STATION_KEYS)}")
        n = self.n_line_pads
        for key in STATION_KEYS:
            if key in fields:
                arr = np.asarray(fields[key], dtype=float)
                if arr.ndim == 2:
                    arr = np.repeat(arr[:, :, None], 2, axis=2)
                if arr.shape != (n_samples, n, 2):
                    raise ModelError(f"field {key} has shape {arr.shape}; this line needs "
                                     f"({n_samples}, {n}) or ({n_samples}, {n}, 2) values "
                                     "(samples, pads[, rail])")
                self.params.spec(key).check_array(arr)
                out[key] = np.ascontiguousarray(arr.reshape(n_samples, 2 * n).T)
            else:
                base = self.line_resolver.pad(key).reshape(-1)
                out[key] = np.repeat(base[:, None], n_samples, axis=1)
        return out

    def window_stations(self, line_stations, first_slab: int) -> dict[str, np.ndarray]:
        g0 = 2 * first_slab * self.line_layout.pads_per_slab
        n = self.op.n_stations
        return {k: np.ascontiguousarray(v[g0:g0 + n]) for k, v in line_stations.items()}

    # ------------------------------------------------------------------ statics
    def static_state(self, stations: dict[str, np.ndarray], x_car: float, x_w0: float):
        """Static equilibrium under gravity with the nonlinear Hertz springs, per sample.

        Newton iterations on the vertical problem: track DOFs except the rails' and slabs'
        lateral ones, and the vehicle's vertical, roll and pitch DOFs (wheelset spin, lateral
        and yaw have no static stiffness). The lateral contact forces then act from t = 0 and
        their small transient dies out in the run-in (S1002 on a 1:40 rail has a contact jump
        near the centre, so a lateral static equilibrium need not exist)."""
        sysm, veh = self.system, self.vehicle
        S = next(iter(stations.values())).shape[1]
        X = np.zeros((sysm.n, S))
        keep = [i for i, name in enumerate(veh.names)
                if name.split(".")[1] in ("z", "roll")
                or (name.split(".")[1] == "pitch" and not name.startswith("wheelset"))]
        lay = self.track.layout
        lateral = np.concatenate([lay.rail_dof(np.arange(lay.n_rail_nodes), side, c)
                                  for side in (0, 1) for c in ("v", "v_x")]
                                 + [lay.slab_lateral_dof(np.arange(lay.n_slabs), c) for c in (0, 1)])
        free = np.r_[np.setdiff1d(np.arange(sysm.n_t), lateral), sysm.n_t + np.array(keep)]
        # start: vehicle on rigid wheels, lowered by the Hertz approach under its static
        # load and following the rail irregularity under each wheelset
        st = veh.static_equilibrium()
        X[sysm.n_t:] = st.x[:, None]
        gh = float(self.tables.at(0, 0.0)[TF["GH"]])
        b = veh.contact_semi_span
        for w in range(4):
            zi = sysm.irr.at(x_w0 + x_car + sysm.ws_x[w])[0]
            X[sysm.ws_dofs[w, 1]] += gh * float(np.mean(st.wheel_loads)) ** (2 / 3) + zi.mean()
            X[sysm.ws_dofs[w, 2]] += (zi[1] - zi[0]) / (2 * b)
        weight = float(np.sum(veh.gravity()))
        zero = np.zeros((sysm.n, 1))
        free_mask = np.zeros(sysm.n, bool)
        free_mask[free] = True
        columns = self._contact_columns(x_car, x_w0)
        self.last_static_steps, self.last_static_residuals = [], []  # per sample

        def residual(x, K):
            if STATIC_TANGENT == "difference":  # the forces the stepper integrates
                return K @ x - columns(x[:, None])[:, 0] - sysm.f_ext, None
            fc, out = sysm.contact_forces(x[:, None], zero, x_car, x_w0)
            return K @ x - fc[:, 0] - sysm.f_ext, out

        failed = {}  # sample -> message: the other samples of the batch still run
        for s in range(S):
            gs = {k: v[:, s] for k, v in stations.items()}
            K = sp.block_diag([self.op.stiffness(gs), sp.csr_matrix(veh.K)]).tocsr()
            x = X[:, s].copy()
            R, out = residual(x, K)
            try:
                x, R, it = self._static_newton(x, R, out, K, residual, weight, free,
                                               free_mask, x_car, columns)
            except ModelError as exc:
                failed[s] = str(exc)
                continue
            X[:, s] = x
            self.last_static_steps.append(it)
            self.last_static_residuals.append(float(np.linalg.norm(R[free])) / weight)
        if failed:
            first = next(iter(failed))
            where = f" (sample {', '.join(map(str, failed))} of {S})" if S > 1 else ""
            raise StaticStallError(failed[first] + where, list(failed))
        return X

    def _static_newton(self, x, R, out, K, residual, weight, free, free_mask, x_car,
                       columns):
        """Newton iterations with backtracking of one sample's static problem; returns
        (x, R, iterations) or raises ModelError."""
        def tangent(x, out):
            if STATIC_TANGENT == "difference":
                J = K + self._contact_tangent(x, x_car, free_mask, columns)
            else:
                J = K + self._hertz_tangent(x, out, x_car)
            return J[free][:, free].tocsc()

        for it in range(60):
            norm = np.linalg.norm(R[free])
            if norm < 1e-8 * weight:
                break
            dx = spl.spsolve(tangent(x, out), R[free])
            trial, R_t, out_t, gain = _backtrack(x, dx, norm, residual, K, free)
            if not gain < 1.0:
                # no descent: x lies beside a kink of the contact law (a table node where the
                # contact point moves fast: the near-conformal jump), and the root lies past
                # it, where the tangent differs; the step is taken again with the tangent
                # where the full step lands (measured: a default line, run.seed = 19, stalled
                # at 7.2e-3 of the weight and now reaches 1e-8)
                landed = x.copy()
                landed[free] -= dx
                out_l = residual(landed, K)[1] if STATIC_TANGENT == "hertz" else None
                dx = spl.spsolve(tangent(landed, out_l), R[free])
                trial, R_t, out_t, gain = _backtrack(x, dx, norm, residual, K, free)
            # no descent left, or only linear convergence after SLOW_AFTER steps: the
            # tangent leaves out the creep forces and the table's kinks (the contact point
            # on the rolled rail head); within STATIC_STALL_TOL of the weight the rest
            # settles in the run-in
            stalled = not gain < 1 - 1e-3 or (it >= SLOW_AFTER and not gain < 0.5)
            if stalled and norm < STATIC_STALL_TOL * weight:
                break
            if not gain < 1.0:  # no descent at all: the contact law has a kink here
                if norm < STATIC_SETTLE_TOL * weight:
                    break  # a small imbalance that the run-in settles
                raise ModelError(f"static initialisation stalled at a residual of "
                                 f"{norm / weight:.1e} of the weight: no Newton step lowers "
                                 "it (a wheel at a kink of the contact table, or loads the "
                                 "track cannot carry: check the wheel loads and the track "
                                 "supports)")
            x, R, out = trial, R_t, out_t
        else:
            raise ModelError("static initialisation did not converge (60 Newton steps); "
                             "check the wheel loads and the track supports")
        return x, R, it

    def _contact_columns(self, x_car: float, x_w0: float):
        """The contact forces (n, m) at rest of m states (n, m): the compiled sweep, or with
        the NumPy backend the reference."""
        sysm = self.system
        if self.settings.backend == "numba":
            from vtcd.coupled.kernels import _constants, contact_forces

            const = _constants(sysm)
            return lambda X: contact_forces(sysm, X, x_car, x_w0, const)
        return lambda X: sysm.contact_forces(X, np.zeros_like(X), x_car, x_w0)[0]

    def _contact_tangent(self, x, x_car: float, free_mask, columns):
        """-d f_c / d x of the contact forces at x (n,) by central differences over the free
        DOFs each wheelset's contact reads (its vertical and roll DOFs, the rail's vertical
        and roll DOFs of the elements under its wheels), for the static Newton iterations:
        every dependence of the two-point contact (the lever arms about the shear centre,
        the second point, the rail roll inside the element) is in it. Wheelsets whose DOFs
        are disjoint are perturbed in the same columns."""
        sysm = self.system
        acting, perturbed = [], []
        for w in range(4):
            xw = x_car + sysm.ws_x[w]
            _, _, _, dz, dy = sysm.rail_interp(xw)
            dr = sysm.rail_roll_interp(xw)[1]
            dofs = np.unique(np.r_[sysm.ws_dofs[w], dz.ravel(), dy.ravel(), dr.ravel()])
            acting.append(dofs)
            perturbed.append(dofs[free_mask[dofs]])
        every = np.concatenate(acting)
        groups = [list(range(4))] if np.unique(every).size == every.size else \
            [[w] for w in range(4)]  # shared DOFs: one wheelset at a time
        h = CONTACT_DIFFERENCE_STEP
        rows, cols, vals = [], [], []
        for group in groups:
            m = max(perturbed[w].size for w in group)
            Xp = np.repeat(x[:, None], 2 * m, axis=1)
            for w in group:
                j = np.arange(perturbed[w].size)
                Xp[perturbed[w], 2 * j] += h
                Xp[perturbed[w], 2 * j + 1] -= h
            F = columns(Xp)
            dF = (F[:, 0::2] - F[:, 1::2]) / (2 * h)
            for w in group:
                for j, d in enumerate(perturbed[w]):
                    rows.append(acting[w])
                    cols.append(np.full(acting[w].size, d))
                    vals.append(-dF[acting[w], j])
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(sysm.n, sysm.n))

    def _hertz_tangent(self, x, out, x_car):
        """Vertical Hertz tangent of the contact forces (the static Newton iterations with
        STATIC_TANGENT = "hertz"): leaves out the lever arms about the rail's shear centre and
        the second contact point, so that Newton converges linearly."""
        sysm = self.system
        rows, cols, vals = [], [], []
        for w in range(4):
            Nz, _, comp, dz_dofs, _ = sysm.rail_interp(x_car + sysm.ws_x[w])
            Nr, dr_dofs, _ = sysm.rail_roll_interp(x_car + sysm.ws_x[w])
            iz, iroll = sysm.ws_dofs[w][1], sysm.ws_dofs[w][2]
            for side in (0, 1):
                o = out[w, side, :, 0]
                ang = o[O["ANGLE"]]
                row = sysm.tables.at(side, o[O["D"]])
                dn = max(o[O["DZ"]] * np.cos(ang), 0.0)
                gh = row[TF["GH"]]
                k = 1.5 * np.sqrt(dn) / gh**1.5 if dn > 0 else 1e6
                k = 1.0 / (1.0 / k + comp[side] * np.cos(ang) ** 2)  # in series with the rail
                k *= np.cos(ang) ** 2
                yc = row[TF["YC"]]
                dofs = np.r_[iz, iroll, dz_dofs[side], dr_dofs[side]]
                # the roll moves the contact point by ey vertically and hc laterally, the
                # latter seen vertically through the contact angle's slope
                arm = row[TF["EY"]] + row[TF["HC"]] * FIELD_SIDE[side] * np.tan(ang)
                g = np.r_[1.0, yc, -Nz[side], -arm * Nr]
                rows.append(np.repeat(dofs, dofs.size))
                cols.append(np.tile(dofs, dofs.size))
                vals.append(k * np.outer(g, g).ravel())
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(sysm.n, sysm.n))

    # ------------------------------------------------------------------ stability
    def stability_limit(self, line_stations, dt: float | None = None) -> tuple[float, int]:
        """Stability limit (s) of the explicit step over every track window the run will see,
        and the first line slab of the window that sets it.

        Each window is taken at the largest value over the batch's samples of every pad and CAM
        stiffness: the track's eigenvalues grow with each of them (the unit matrices are
        positive semi-definite), so that window bounds every sample's. With ``dt``, one
        eigenvalue problem first bounds all windows at once (each station at its largest value
        over the windows); when dt is below that bound it is returned (window -1), else every
        window is solved and the lowest limit returned."""
        extra = self._contact_omega()
        stiff = [k for k in STATION_KEYS if STATION_KEYS[k][1] == "K"]
        firsts = self.window_firsts()
        windows = [{k: v.max(axis=1) for k, v in self.window_stations(line_stations, f).items()}
                   for f in firsts]
        if dt is not None and len(windows) > 1:
            bound = {k: np.max([w[k] for w in windows], axis=0) for k in windows[0]}
            limit = stable_dt(self.op.stiffness(bound), self.op.m_lumped, extra_omega=extra)
            if dt <= limit:
                return limit, -1
        best, at, seen = np.inf, 0, {}
        for first, g in zip(firsts, windows):
            key = b"".join(g[k].tobytes() for k in stiff)
            if key not in seen:
                seen[key] = stable_dt(self.op.stiffness(g), self.op.m_lumped, extra_omega=extra)
            if seen[key] < best:
                best, at = seen[key], first
        return best, at

    def stable_dt(self, line_stations) -> float:
        """The stability limit (s) over every window of the run (see ``stability_limit``)."""
        return self.stability_limit(line_stations)[0]

    def _contact_omega(self) -> float:
        """A wheel on its rail node through the linearised Hertz spring (rad/s)."""
        gh = float(self.tables.at(0, 0.0)[TF["GH"]])
        p = 3.0 * 7e4  # a generous wheel load for the Hertz tangent
        k_h = 1.5 * p ** (1 / 3) / gh
        m_node = self.params["rail.mass_per_length"] * self.op.rail_h / 2
        m_wheel = self.vehicle.body(self.vehicle.wheelsets[0]).mass / 2
        return float(np.sqrt(k_h * (1 / m_node + 1 / m_wheel)))

    def window_firsts(self) -> range:
        """First line slab of each track window the run steps through (one for the full line):
        the cyclic window shifts each time the car passes half the window plus a pitch."""
        if self.settings.window != "cyclic":
            return range(1)
        s = self.settings
        travel = self.n_steps * s.speed * s.dt
        half_window = s.window_slabs * self.pitch / 2
        shifts = int(np.floor((self.x_start + travel - half_window + WINDOW_SHIFT_TOL)
                              / self.pitch))
        return range(min(max(shifts, 0), self.n_line_slabs - s.window_slabs) + 1)

    def window_origin(self, first_slab: int) -> float:
        """User line coordinate (m, 0 where recording starts) of a window's first slab."""
        return first_slab * self.pitch - self.x_origin

    # ------------------------------------------------------------------ time loop
    def run(self, fields: dict | None = None, n_samples: int | None = None,
            progress: bool = False, sample_ids=None):
        """Run a batch: ``fields[key]`` (S, n_pads[, 2]) per sample; returns an xr.Dataset with
        a leading ``sample`` dimension."""
        import time

        from vtcd.coupled.results import Recorder

        clock = {"static": 0.0, "stepping": 0.0, "recording": 0.0, "shifts": 0.0}
        t0 = time.perf_counter()
        s = self.settings
        S = _batch_size(fields, n_samples)
        lg = self.line_stations(fields, S)
        self.system.partition({k: float(v.flat[0]) for k, v in lg.items() if np.all(v == v.flat[0])})
        first_slab = 0
        gw = self.window_stations(lg, first_slab)
        limit, worst = self.stability_limit(lg, s.dt)
        self.last_stability_limit = limit
        check_dt(s.dt, limit, where=self._window_text(worst))
        sysm, n_t = self.system, self.system.n_t
        x_car, x_w0 = self.x_start, 0.0
        X = self.static_state(gw, x_car, x_w0)
        clock["static"] = time.perf_counter() - t0
        V = self.start_velocity(X)
        sysm.yaw_force = None  # the yaw dampers start unloaded
        A, out = sysm.accelerations(X, V, gw, x_car, x_w0)
        Ap = A.copy()
        rec = Recorder(self, S, lg)
        block = self.track.layout.block
        half_window = s.window_slabs * self.pitch / 2
        stepper = self._stepper()
        # the compiled stepper records the probes itself; the NumPy one hands back the state
        fused = s.backend == "numba" and COMPILED_PROBES
        bufs = _buffers(self, S, 2048)
        bar = _progress(progress, self.n_steps)
        step_x = s.speed * s.dt
        n = 0
        while n < self.n_steps:
            k = self.n_steps - n
            if s.window == "cyclic":  # stop at the next window shift
                k = min(k, steps_to_shift(half_window + self.pitch - x_car, step_x))
            probes = rec.probes_inside(x_w0)
            first_rec = self.n_run_in + max(0, -((self.n_run_in - n - 1) // s.record_every)) \
                * s.record_every if n + 1 > self.n_run_in else self.n_run_in
            if probes and not fused and first_rec > n:  # the full state at each record
                k = min(k, first_rec - n)
            k = min(k, (bufs[0].shape[0] - 1) * s.record_every + 1)
            t1 = time.perf_counter()
            extra = {"probes": self.probe_plan(x_w0, gw, S)} if fused else {}
            X, V, A, Ap, out, r, x_car = stepper(X, V, A, Ap, gw, x_car, x_w0, k,
                                                 first=(n == 0), n0=n - self.n_run_in,
                                                 every=s.record_every, bufs=bufs, **extra)
            t2 = time.perf_counter()
            clock["stepping"] += t2 - t1
            if r:
                steps = self._record_offsets(n, k)
                rec.record_rows(steps * s.dt, self.x_start + steps * step_x,
                                *(b[:r] for b in bufs[:3]))
                if fused:
                    rec.record_probe_rows(bufs[3][:r])
                else:
                    rec.record_probes(X, V, A, gw, x_w0, count=r)
            n += k
            clock["recording"] += time.perf_counter() - t2
            if s.window == "cyclic" and x_car >= half_window + self.pitch - WINDOW_SHIFT_TOL:
                for arr in (X, V, A, Ap):
                    arr[: n_t - block] = arr[block:n_t]
                    arr[n_t - block:n_t] = 0.0
                x_car -= self.pitch
                x_w0 += self.pitch
                first_slab += 1
                gw = self.window_stations(lg, first_slab)
            bad = ~np.all(np.isfinite(X), axis=0)
            if np.any(bad & (rec.status == 0)):
                rec.diverged(bad, n * s.dt, x_w0 + x_car - self.x_origin)
            if np.all(bad):  # the samples that stay finite run on
                break
            bar.advance(k)
        bar.close()
        t3 = time.perf_counter()
        ds = rec.dataset(sample_ids)
        # the limit over every window, or (when the step is inside it) a lower bound of it
        ds.attrs["stability_limit_dt_s"] = limit
        ds.attrs["stability_limit_is_bound"] = int(worst < 0)
        clock["dataset"] = time.perf_counter() - t3
        clock["total"] = time.perf_counter() - t0
        clock["shifts"] = clock["total"] - sum(v for k, v in clock.items() if k != "total")
        self.last_timing = clock  # where the time went (s), for benchmarks
        self.last_state = (X, V)  # the final state (window coordinates), for continuations
        return ds

    def start_velocity(self, X: np.ndarray) -> np.ndarray:
        """The velocities at the start of a run: at rest on the static state."""
        return np.zeros_like(X)

    def _window_text(self, first_slab: int) -> str:
        if self.settings.window != "cyclic":
            return "the full line at its stiffest sample's pads"
        return (f"the {self.settings.window_slabs}-slab track window from line x = "
                f"{self.window_origin(first_slab):.6g} m at its stiffest sample's pads")

    def _record_offsets(self, n: int, k: int) -> np.ndarray:
        """Record step numbers in (n, n + k]."""
        steps = np.arange(n + 1, n + k + 1)
        return steps[(steps >= self.n_run_in) & ((steps - self.n_run_in)
                                                 % self.settings.record_every == 0)]

    def probe_plan(self, x_w0: float, stations: dict[str, np.ndarray], S: int):
        """What the compiled stepper reads to record the probes while the window starts at
        line x_w0 (as ``Recorder._record_probes``): per probe and side the rail DOFs of the
        element under it and their shape functions, the nearest pad's seat and rail DOFs, the
        pad's vertical stiffness and damping per sample, and whether the probe is inside."""
        from vtcd.coupled.kernels import no_probes

        probes = np.asarray(self.settings.probes, dtype=float)
        if not probes.size:
            return no_probes(S)
        last = getattr(self, "_plan", None)  # the same window and stations: the same plan
        if last is not None and last[0] == (x_w0, S) and last[1] is stations:
            return last[2]
        sysm, lay = self.system, self.track.layout
        dofs = np.zeros((probes.size, 2, 10), np.int64)
        weights = np.zeros((probes.size, 2, 8))
        inside = np.zeros(probes.size, np.bool_)
        kc = np.zeros((probes.size, 2, 2, S))
        for i, xp in enumerate(probes - x_w0):
            if not (self.op.rail_x0 <= xp <= lay.rail_x[-1]):
                continue
            inside[i] = True
            Nz, Ny, _, dz, dy = sysm.rail_interp(xp)
            pad = int(np.argmin(np.abs(lay.pad_x - xp)))
            for side in (0, 1):
                dofs[i, side] = np.r_[dz[side], dy[side], lay.pad_seat_dof(side, 0)[pad],
                                      lay.rail_dof(lay.pad_rail_node[pad], side, "w")]
                weights[i, side] = np.r_[Nz[side], Ny[side]]
                g = 2 * pad + side
                kc[i, side, 0] = stations["pad.stiffness_z"][g]
                kc[i, side, 1] = stations["pad.damping_z"][g]
        plan = (dofs, weights, inside, kc)
        self._plan = ((x_w0, S), stations, plan)
        return plan

    def record_dofs(self) -> list[int]:
        """State DOFs kept at each record: car-body z, y, pitch, yaw, then the wheelsets' y."""
        n_t, veh = self.system.n_t, self.vehicle
        return [n_t + veh.dof_index("carbody", d) for d in ("z", "y", "pitch", "yaw")] + \
            list(self.system.ws_dofs[:, 0])

    def record_steps(self) -> np.ndarray:
        """Step numbers at which a run records (after the run-in, every ``record_every``)."""
        return np.arange(self.n_run_in, self.n_steps + 1, self.settings.record_every)

    def record_times(self) -> np.ndarray:
        """Times (s) of the records of a run; the ``time`` coordinate of its Dataset."""
        return self.record_steps() * self.settings.dt

    def _stepper(self):
        if self.settings.backend == "numba":
            from vtcd.coupled.kernels import CompiledStepper

            return CompiledStepper(self)
        return self._numpy_steps

    def _numpy_steps(self, X, V, A, Ap, gw, x_car, x_w0, k, first=False, n0=-1, every=1,
                     bufs=None):
        """k Zhai steps with the NumPy reference accelerations (same interface as the
        compiled stepper; x_car advances by one addition of speed dt per step, as there).
        While a wheel is on its throat or flange a step is taken in sub-steps, with the same
        rule and the same hand-over of Zhai's history as the compiled step
        (``kernels.contact_substeps``)."""
        from vtcd.coupled.kernels import contact_substeps, rail_under_wheels, substeps_held

        s, sysm = self.settings, self.system
        dofs = self.record_dofs()
        rail_dofs = sysm.track.rail_dofs.astype(np.int64)
        out, r = (None if first else getattr(self, "_numpy_out", None)), 0
        last, hold, a_sub = 1, 0, None  # as the compiled step: per call
        if first:
            sysm.yaw_force = None
        for i in range(k):
            start = first and i == 0
            sub = 1 if start or out is None else contact_substeps(out, s.dt)
            sub, hold = substeps_held(sub, last, hold)
            Ap = _substep_history(A, Ap, a_sub, sub, last)
            a_sub = A.copy() if sub > 1 else a_sub
            last, h, x0 = sub, s.dt / sub, x_car
            for j in range(sub):
                Xn, Vn = s.zhai.predict(X, V, A, Ap, h, first=start)
                x_car = x0 + s.speed * s.dt if j == sub - 1 else x0 + s.speed * h * (j + 1)
                sysm.advance_yaw_dampers(Vn, h)
                An, out = sysm.accelerations(Xn, Vn, gw, x_car, x_w0)
                X, V, Ap, A = Xn, Vn, A, An
            m = n0 + i + 1
            if bufs is not None and m >= 0 and m % every == 0 and r < bufs[0].shape[0]:
                bufs[0][r] = out
                rail_under_wheels(X, A, x_car, sysm.ws_x, sysm.track.rail_x0, sysm.track.rail_h,
                                  rail_dofs, sysm.track.rail_phi, np.ones(sysm.n), bufs[1][r])
                bufs[2][r, 0] = X[dofs]
                bufs[2][r, 1] = A[dofs]
                r += 1
        if last > 1:  # the next call starts with whole steps
            Ap = a_sub
        self._numpy_out = out
        return X, V, A, Ap, out, r, x_car


def _substep_history(A, Ap, a_sub, sub: int, last: int):
    """Zhai's previous accelerations for a step of dt / sub after one of dt / last (A: a_n,
    Ap: the accelerations one step of the last size before): interpolated into sub-steps,
    a_sub (those at the start of the last sub-stepped step, one whole step before) back to
    whole steps, unchanged at an unchanged size."""
    if sub == last:
        return Ap
    if sub == 1:
        return a_sub
    return A - (A - Ap) * last / sub


def _buffers(sim, S: int, n: int):
    """Record buffers of the compiled stepper: contact outputs, rail accelerations, DOFs."""

    nd = len(sim.record_dofs())
    n_p = len(sim.settings.probes)
    return (np.zeros((n, 4, 2, len(OUT), S)), np.zeros((n, 4, 2, 2, S)),
            np.zeros((n, 2, nd, S)), np.zeros((n if n_p else 0, len(PROBE_FIELDS), n_p, 2, S)))


def steps_to_shift(distance: float, step: float) -> int:
    """Whole steps (at least one) until the car, ``distance`` m short of the window's shift
    position, is within WINDOW_SHIFT_TOL of it, at ``step`` m per step."""
    return max(1, int(np.ceil((distance - WINDOW_SHIFT_TOL) / step)))


def start_position(window_slabs: int, pitch: float) -> float:
    """Line position of the car-body centre at t = 0: a slab joint near the window's middle,
    so that the slab joints sit at the same user coordinates whatever the window length."""
    return float(np.ceil(window_slabs / 2)) * pitch


def _batch_size(fields, n_samples):
    sizes = {np.shape(v)[0] for v in (fields or {}).values()}
    if n_samples is not None:
        sizes.add(int(n_samples))
    if len(sizes) > 1:
        raise ModelError(f"fields and n_samples disagree on the number of samples: {sorted(sizes)}")
    return sizes.pop() if sizes else 1


class _progress:
    """A rich progress bar over time steps (a no-op when disabled)."""

    def __init__(self, enabled: bool, total: int):
        self.bar = None
        if enabled:
            from rich.progress import (BarColumn, Progress, TextColumn, TimeElapsedColumn,
                                       TimeRemainingColumn)

            self.bar = Progress(TextColumn("simulating"), BarColumn(),
                                TextColumn("{task.percentage:>5.1f} %"), TimeElapsedColumn(),
                                TextColumn("eta"), TimeRemainingColumn(), transient=True)
            self.bar.start()
            self.task = self.bar.add_task("run", total=total)

    def advance(self, k):
        if self.bar is not None:
            self.bar.advance(self.task, k)

    def close(self):
        if self.bar is not None:
            self.bar.stop()
