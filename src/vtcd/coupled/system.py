"""The coupled vehicle-slab-track equations (paper eq. 9): what an integrator sees.

State per sample: X = [track DOFs (n_T), vehicle DOFs (35)], samples as columns (n, S).
``accelerations(X, V, ...)`` returns M^-1 (F_ext + F_contact - K X - C V) with the lumped track
mass and the (diagonal) vehicle mass; the contact forces at the 8 wheels are applied to the
rails through the rail elements' Hermite shape functions and read back the same way.

This module is the NumPy reference; ``vtcd.coupled.kernels`` holds the compiled step that must give the
same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from vtcd.contact.wheelrail import F as TF
from vtcd.contact.wheelrail import T_NP as TF_NP
from vtcd.contact.wheelrail import WheelRailTables
from vtcd.coupled.variables import FIELD_SIDE, O, OUT
from vtcd.irregularity import grid as irregularity_grid
from vtcd.track.operator import STATION_KEYS, TrackOperator
from vtcd.vehicle.model import Vehicle
from vtcd.vehicle.yaw_damper import damping_without, maxwell_dampers



@dataclass
class RailIrregularity:
    """Rail irregularities on a uniform grid along the line, dynamics frame (z down, y right):
    ``z`` and ``y`` (2 sides, n) in m, starting at x0 with spacing dx."""

    x0: float
    dx: float
    z: np.ndarray
    y: np.ndarray

    @staticmethod
    def none(length: float) -> "RailIrregularity":
        return RailIrregularity(0.0, max(length, 1.0), np.zeros((2, 2)), np.zeros((2, 2)))

    def at(self, x):
        """(z, y, dz/dx, dy/dx) at line positions x (any shape), per side: (2, ...); cubic
        between the grid points with a continuous slope (``vtcd.irregularity.grid``)."""
        z, dz = irregularity_grid.on_grid(self.z, self.x0, self.dx, x)
        y, dy = irregularity_grid.on_grid(self.y, self.x0, self.dx, x)
        return [z, y, dz, dy]


class CoupledSystem:
    """Vehicle + track operator + contact tables + irregularity at a constant speed."""

    def __init__(self, vehicle: Vehicle, track: TrackOperator, tables: WheelRailTables,
                 irregularity: RailIrregularity, speed: float):
        self.vehicle = vehicle
        self.track = track
        self.tables = rail_section_tables(tables, track.track.params)
        self.irr = irregularity
        self.speed = float(speed)
        self.n_t = track.n
        self.n_v = vehicle.n_dof
        self.n = self.n_t + self.n_v
        self.ws_dofs = vehicle.wheelset_indices() + self.n_t  # (4, 5) in the full state
        self.ws_x = np.array([vehicle.body(w).position[0] for w in vehicle.wheelsets])
        self.m_inv = 1.0 / np.concatenate([track.m_lumped, np.diag(vehicle.M)])
        self.f_ext = np.concatenate([np.zeros(self.n_t), vehicle.gravity()])
        # yaw dampers as Maxwell elements: their dashpots leave C_V for a force state
        self.yaw = maxwell_dampers(vehicle)
        self.yaw_force = None  # (n_dampers, S) tensions (N); None = unloaded
        self.KV, self.CV = vehicle.K, damping_without(vehicle, self.yaw)
        self.partition({})
        # creepages refer to the rolling radius of the centred wheelset, so that a centred
        # wheelset rolls free of longitudinal creep
        self.r0 = float(tables.at(0, 0.0)[TF["RADIUS"]])

    # ------------------------------------------------------------------ track forces
    def partition(self, constants: dict[str, float]):
        """Fold the station keys that are the same everywhere and in every sample into fixed
        sparse matrices; the others stay per-sample stations (``varying``)."""
        op = self.track
        n = self.n_t
        self.K_fix = op.K_fixed.copy()
        self.C_fix = sp.csr_matrix((n, n))
        for key, value in constants.items():
            struct, kind = STATION_KEYS[key]
            m = op.structures[struct].matrix(np.full(op.n_stations, value), n)
            if kind == "K":
                self.K_fix = self.K_fix + m
            else:
                self.C_fix = self.C_fix + m
        self.K_fix, self.C_fix = self.K_fix.tocsr(), self.C_fix.tocsr()
        self.varying = [k for k in STATION_KEYS if k not in constants]
        self._sum_rows = {}
        for key in self.varying:
            g = op.structures[STATION_KEYS[key][0]]
            self._sum_rows[key] = sp.csr_matrix(
                (np.ones(g.rows.size), (g.rows, np.arange(g.rows.size))), shape=(n, g.rows.size))

    def track_internal(self, X, V, stations: dict[str, np.ndarray]) -> np.ndarray:
        """-(K X + C V) on the track DOFs; ``stations[key]`` is (n_stations, S) per sample."""
        op = self.track
        XT, VT = X[: self.n_t], V[: self.n_t]
        f = -(self.K_fix @ XT) - self.C_fix @ VT
        for key in self.varying:
            struct, kind = STATION_KEYS[key]
            g = op.structures[struct]
            src = XT if kind == "K" else VT
            f -= self._sum_rows[key] @ (g.vals[:, None] * stations[key][g.gid] * src[g.cols])
        return f

    # ------------------------------------------------------------------ contact
    def rail_interp(self, x):
        """The rail element under x (window coordinates, scalar), per side: the exact static
        shape functions of its vertical and lateral deflection Nz, Ny (2, 4), the vertical
        deflection per unit force of a load at x with the element clamped at its nodes g (2,),
        and the DOFs of (w, w_x) and (v, v_x) at its two nodes (2, 4)."""
        op = self.track
        e = int((x - op.rail_x0) // op.rail_h)
        e = min(max(e, 0), op.rail_dofs.shape[1] - 2)
        s = (x - op.rail_x0 - e * op.rail_h) / op.rail_h
        h = op.rail_h
        phi, ei = op.rail_phi[:, e], op.rail_ei[:, e]  # (2 sides, 2 directions)
        Nz, Ny = _beam_shape(s, h, phi[:, 0]), _beam_shape(s, h, phi[:, 1])
        q = s * (1 - s)  # elements.clamped_point_compliance, written out for speed
        p = phi[:, 0]
        g = q * h**3 * (p**2 + p * (1 + q) + 4 * q**2) / (12 * ei[:, 0] * (1 + p))
        d = op.rail_dofs
        dz = np.stack([[d[si, e, 0], d[si, e, 1], d[si, e + 1, 0], d[si, e + 1, 1]]
                       for si in (0, 1)])
        dy = np.stack([[d[si, e, 2], d[si, e, 3], d[si, e + 1, 2], d[si, e + 1, 3]]
                       for si in (0, 1)])
        return Nz, Ny, g, dz, dy

    def rail_roll_interp(self, x):
        """Linear weights (2,) of the rail roll at x (window coordinates) between the nodes of
        its element (the two-node torsion element), the roll DOFs (2 sides, 2 nodes), and the
        roll per unit torque at x of the element clamped at its nodes, s (1 - s) h / GJ (2,)."""
        op = self.track
        e = int((x - op.rail_x0) // op.rail_h)
        e = min(max(e, 0), op.rail_dofs.shape[1] - 2)
        s = (x - op.rail_x0 - e * op.rail_h) / op.rail_h
        gt = s * (1 - s) * op.rail_h / op.rail_ei[:, e, 2]  # clamped bar under a torque
        return np.array([1.0 - s, s]), op.rail_dofs[:, e:e + 2, 4], gt

    def contact_forces(self, X, V, x_car: float, x_window0: float):
        """Contact forces for a batch. Returns (F (n, S) generalised forces on all DOFs,
        outputs (4, 2, len(OUT), S)). Each wheel touches its rail at up to two points (the
        table's primary and secondary, e.g. tread and flange), each with its own normal and
        creep forces; the outputs give the sums of P, Q and FX, the other fields of the point
        with the larger normal force, and N2, ANGLE2 of the other point."""
        S = X.shape[1]
        Fout = np.zeros_like(X)
        out = np.zeros((4, 2, len(OUT), S))
        for w in range(4):
            xw = x_car + self.ws_x[w]
            Nz, Ny, g, dz_dofs, dy_dofs = self.rail_interp(xw)
            Nr, dr_dofs, gt = self.rail_roll_interp(xw)
            irr = self.irr.at(x_window0 + xw)
            for side in (0, 1):
                rail = dict(zr=Nz[side] @ X[dz_dofs[side]], yr=Ny[side] @ X[dy_dofs[side]],
                            vzr=Nz[side] @ V[dz_dofs[side]], vyr=Ny[side] @ V[dy_dofs[side]],
                            pr=Nr @ X[dr_dofs[side]],  # rail roll about +x
                            vpr=RAIL_ROLL_RATE_IN_CREEP * (Nr @ V[dr_dofs[side]]),
                            g=g[side], gt=gt[side], zi=irr[0][side], yi=irr[1][side],
                            dzi=irr[2][side], dyi=irr[3][side])
                pts = [self._point(X, V, w, side, k, rail) for k in (0, 1)]
                for p in pts:
                    f_y, f_z = p["f_y"], p["f_z"]
                    # the rail receives the opposite force at the contact point
                    Fout[dz_dofs[side]] -= Nz[side][:, None] * f_z[None]
                    Fout[dy_dofs[side]] -= Ny[side][:, None] * f_y[None]
                    Fout[dr_dofs[side]] -= Nr[:, None] * (p["ey"] * f_z + p["hc"] * f_y)[None]
                    iy, iz, iroll, iyaw, ipitch = self.ws_dofs[w]
                    # generalised forces on the wheelset (vehicle.contact_forces convention)
                    Fout[iy] += f_y
                    Fout[iz] += f_z
                    Fout[iroll] += p["yc"] * f_z - p["rad"] * f_y
                    Fout[iyaw] += p["mn"] * p["nz"] - p["yc"] * p["fx"]
                    Fout[ipitch] += p["rad"] * p["fx"]
                _outputs(out[w, side], pts, FIELD_SIDE[side])
        return Fout, out

    def _point(self, X, V, w, side, k, rail):
        """Normal and creep forces of contact point k (0 primary, 1 secondary) of one wheel."""
        tb, mat = self.tables, self.tables.material
        G, mu, v0, r0 = mat.shear_modulus, mat.friction, self.speed, self.r0
        o = k * TF_NP  # the point's column offset in the table
        iy, iz, iroll, iyaw, ipitch = self.ws_dofs[w]
        yw, zw, rw = X[iy], X[iz], X[iroll]
        vy, vz, vroll, vyaw, vpitch = V[iy], V[iz], V[iroll], V[iyaw], V[ipitch]
        zr, yr, pr, g, gt = rail["zr"], rail["yr"], rail["pr"], rail["g"], rail["gt"]
        # the contact point on the head, lever arms (ey, hc) about the shear centre, moves by
        # (hc, ey) * roll; the arms are taken where the wheel is over the rail's shear centre,
        # and the forces use the same arms (virtual work). Every table read is at the wheel's
        # own position over its rail (d - RQ roll: `WheelRailTables.over_rail`)
        arms = tb.over_rail(side, yw - (yr + rail["yi"]), rw)
        ey, hc = arms[TF["EY"] + o], arms[TF["HC"] + o]
        sgn = FIELD_SIDE[side]  # left contact at y < 0
        # Hertz in series with the rail inside its element, clamped at its nodes: the vertical
        # deflection g under the normal force's vertical part, and the roll phi = gt N m_n
        # under its moment m_n about the shear centre, which moves the contact point by
        # (hc, ey) phi. phi is the root of r(phi) = phi - gt N(phi) m_n(phi) (r grows with phi
        # where the contact is stiff: the point moves off the load). The secant through 0 and
        # the first fixed-point pass ends the search where its residual is within
        # ROLL_TOLERANCE (the tread: 3 residuals a point where the bracket took 5); else the
        # root is bracketed and found by false position (the Illinois variant: Dowell &
        # Jarratt 1971, BIT 11, 168-174). Plain
        # fixed-point passes diverge on the flange flank inside an element, where their
        # factor gt k_n (hc sin)^2 is about 6: N alternates between 76 kN and 0 while the root
        # is 17 kN (benchmarks/flange_table_convergence.py --roll-root); on the tread three
        # passes left 0.2 % of the wheel load (a 60 m TB/T 3352 run against 30 passes).
        def residual(phi):
            d = yw - (yr + hc * (pr + phi) + rail["yi"])
            row = tb.over_rail(side, d, rw)
            ca, sa, yc = row[TF["COS"] + o], row[TF["SIN"] + o], row[TF["YC"] + o]
            # the approach beyond the rigid configuration at the wheel's own position
            # (vtcd.contact.wheelrail): its height, and its roll through the point's ARM
            dz = (zw + row[TF["VERT"]] - row[TF["GAP"] + o]
                  + row[TF["ARM"] + o] * (rw - row[TF["ROLL"]])
                  - zr - ey * (pr + phi) - rail["zi"])
            Nf = hertz_in_series(np.maximum(dz * ca, 0.0), row[TF["GH"] + o], g * ca * ca)
            return phi - gt * Nf * (ey * ca + hc * sgn * sa), (d, row, ca, sa, yc, dz, Nf)

        a = np.zeros_like(pr)
        r_a, at_a = residual(a)
        state = at_a
        phi_in = a
        active = (gt > 0.0) & (r_a != 0.0)
        if np.any(active):
            b = -r_a
            r_b, at_b = residual(b)
            state = _choose(active, at_b, state)
            phi_in = np.where(active, b, phi_in)
            # the secant through 0 and the first pass: on the tread (a contraction with a
            # small factor) it lands on the root to round-off, |r| <= ROLL_TOLERANCE
            sec = active & (r_b != 0.0) & (r_b != r_a)
            if np.any(sec):
                with np.errstate(divide="ignore", invalid="ignore"):
                    c = np.where(sec, b - r_b * (b - a) / (r_b - r_a), b)
                r_c, at_c = residual(c)
                inside = sec & ((r_b > 0.0) != (r_a > 0.0)) & ((r_c > 0.0) == (r_b > 0.0))
                r_a = np.where(inside, 0.5 * r_a, np.where(sec, r_b, r_a))  # Illinois inside
                a = np.where(sec & ~inside, b, a)
                b, r_b = np.where(sec, c, b), np.where(sec, r_c, r_b)
                state = _choose(sec, at_c, state)
                phi_in = np.where(sec, c, phi_in)
            active &= np.abs(r_b) > ROLL_TOLERANCE
            for _ in range(ROLL_BRACKET_EXPANSIONS):
                grow = active & ((r_b > 0.0) == (r_a > 0.0))
                if not np.any(grow):
                    break
                b_new = np.where(grow, b + 2.0 * (b - a), b)
                a, r_a = np.where(grow, b, a), np.where(grow, r_b, r_a)
                r_new, at_new = residual(b_new)
                b, r_b = b_new, np.where(grow, r_new, r_b)
                state = _choose(grow, at_new, state)
                phi_in = np.where(grow, b, phi_in)
            for _ in range(ROLL_ITERATIONS):
                going = active & (r_b != 0.0) & ((r_b > 0.0) != (r_a > 0.0))
                with np.errstate(divide="ignore", invalid="ignore"):
                    c = np.where(going, b - r_b * (b - a) / (r_b - r_a), b)
                going &= np.abs(c - b) > ROLL_TOLERANCE
                active = going
                if not np.any(going):
                    break
                r_c, at_c = residual(c)
                flip = going & ((r_c > 0.0) != (r_b > 0.0))
                a, r_a = np.where(flip, b, a), np.where(flip, r_b, np.where(going, 0.5 * r_a,
                                                                             r_a))
                b, r_b = np.where(going, c, b), np.where(going, r_c, r_b)
                state = _choose(going, at_c, state)
                phi_in = np.where(going, c, phi_in)
                active &= np.abs(r_b) > ROLL_TOLERANCE
        d, row, ca, sa, yc, dz, Nf = state
        dz = dz - g * ca * Nf
        rad = row[TF["RADIUS"] + o]
        # Kalker's contact frame (creep module notes): normal n from rail into wheel, lateral
        # axis t = n x e_x, so that (e_x, t, n) is right-handed
        ny, nz = -sgn * sa, -ca
        ty, tz = nz, -ny
        omega = v0 / r0 - vpitch
        xi = 1.0 - rad / r0 * (1.0 - vpitch * r0 / v0) - vyaw * yc / v0
        slip_y = (vy - v0 * X[iyaw] - vroll * rad - (rail["vyr"] + hc * rail["vpr"])
                  - v0 * rail["dyi"])
        slip_z = vz + vroll * yc - (rail["vzr"] + ey * rail["vpr"]) - v0 * rail["dzi"]
        eta = (slip_y * ty + slip_z * tz) / v0
        spin = (-omega * ny + vyaw * nz) / v0
        c = np.sqrt(row[TF["A1"] + o] * row[TF["B1"] + o]) * np.cbrt(Nf)
        fx = -G * c * c * row[TF["C11"] + o] * xi
        ft = -G * c * c * (row[TF["C22"] + o] * eta + c * row[TF["C23"] + o] * spin)
        mn = -G * c**3 * (-row[TF["C23"] + o] * eta + c * row[TF["C33"] + o] * spin)
        fx, ft, mn = shen_hedrick_elkins_scale(fx, ft, mn, Nf, mu)
        return dict(f_y=Nf * ny + ft * ty, f_z=Nf * nz + ft * tz, N=Nf, fx=fx, ft=ft, mn=mn,
                    nz=nz, ey=ey, hc=hc, yc=yc, rad=rad, dz=dz, ang=row[TF["ANGLE"] + o],
                    zr=zr + g * ca * Nf, yr=yr, d=d, xi=xi, eta=eta, spin=spin,
                    roll=pr + phi_in)

    def accelerations(self, X, V, stations, x_car, x_window0):
        f = np.zeros_like(X)
        f[: self.n_t] = self.track_internal(X, V, stations)
        XV, VV = X[self.n_t:], V[self.n_t:]
        f[self.n_t:] = -(self.KV @ XV + self.CV @ VV) + self.yaw_damper_forces(X.shape[1])
        fc, out = self.contact_forces(X, V, x_car, x_window0)
        f += fc + self.f_ext[:, None]
        return f * self.m_inv[:, None], out


    # ------------------------------------------------------------------ yaw dampers
    def advance_yaw_dampers(self, V, dt: float) -> None:
        """One step of the yaw dampers' tension state at the velocities V (exact exponential
        update, blow-off cap: ``vtcd.vehicle.yaw_damper``)."""
        if self.yaw is None:
            return
        rate = self.yaw.rows @ V[self.n_t:]
        if self.yaw_force is None or self.yaw_force.shape != rate.shape:
            self.yaw_force = np.zeros_like(rate)
        self.yaw_force = self.yaw.step(self.yaw_force, rate, dt)

    def yaw_damper_forces(self, n_samples: int):
        """Generalised forces (n_v, S) of the yaw dampers' tensions on the vehicle DOFs."""
        if self.yaw is None or self.yaw_force is None:
            return np.zeros((self.n_v, n_samples))
        return self.yaw.generalised(self.yaw_force)


_MAIN = {"N": "N", "FT": "ft", "DZ": "dz", "ANGLE": "ang", "ZR": "zr", "YR": "yr", "D": "d",
         "XI": "xi", "ETA": "eta", "SPIN": "spin", "MZ": "mn", "ROLL": "roll"}


def _outputs(o, pts, sgn):
    """One wheel's outputs from its two contact points (see CoupledSystem.contact_forces)."""
    first, second = pts
    main = second["N"] > first["N"]
    o[O["P"]] = -(first["f_z"] + second["f_z"])
    o[O["Q"]] = -sgn * (first["f_y"] + second["f_y"])  # on the rail, towards the field side
    o[O["FX"]] = first["fx"] + second["fx"]
    for name, key in _MAIN.items():
        o[O[name]] = np.where(main, second[key], first[key])
    o[O["N2"]] = np.where(main, first["N"], second["N"])
    o[O["ANGLE2"]] = np.where(main, first["ang"], second["ang"])


def rail_section_tables(tables: WheelRailTables, params) -> WheelRailTables:
    """The contact tables with the lever arms about the rail's shear centre from the track's
    rail section (rail.height, rail.shear_centre_height, track.rail_inclination)."""
    depth = params["rail.height"] - params["rail.shear_centre_height"]
    return tables.with_rail_section(depth, params["track.rail_inclination"])


def _beam_shape(s: float, h: float, p: np.ndarray) -> np.ndarray:
    """``elements.beam_shape`` at one point for shear parameters p (sides,): (sides, 4)."""
    d = 1.0 + p
    out = np.empty((p.size, 4))
    out[:, 0] = (2 * s**3 - 3 * s**2 - p * s + d) / d
    out[:, 1] = h * (s**3 - (2 + p / 2) * s**2 + (1 + p / 2) * s) / d
    out[:, 2] = (-2 * s**3 + 3 * s**2 + p * s) / d
    out[:, 3] = h * (s**3 - (1 - p / 2) * s**2 - p / 2 * s) / d
    return out


HERTZ_SERIES_ITERATIONS = 6
# The roll inside an element, which moves the contact point laterally (hc phi) and so the table
# row, by false position: at most this many passes after the bracket, stopping when a pass
# moves the roll by ROLL_TOLERANCE or less. 1e-15 rad moves the contact point by 1e-16 m (hc
# about 0.14 m), below round-off of the rail's displacement. A tolerance of 0 (to the last bit,
# where false position crawls) gave the same recorded forces and stepped a one-sample 200 m run
# at 39.1 and 41.4 us per step against 35.5 and 34.2 (alternating; at 8 samples no difference
# beyond the noise)
ROLL_ITERATIONS = 40
ROLL_TOLERANCE = 1e-15  # rad
ROLL_BRACKET_EXPANSIONS = 8  # doublings of the bracket where the torque grew on the way

# Share of the rail's roll rate in the creepages (the head's slip velocity hc * d(phi)/dt, ey *
# d(phi)/dt). The linear creep law makes the contact a lateral damper of about G c^2 C22 / V
# (7.6e4 N s/m at 70 kN and 300 km/h); through the arm hc (0.135 m) it acts on the roll DOF of a
# lumped rail node (0.048 kg m^2 at two elements per bay) with c hc^2 dt / I = 1.4 at
# dt = 5e-5 s, beyond what the explicit step resolves: measured on 40 m of TB/T 3352 track at
# 300 km/h, the mean rail roll at dt = 5e-5 s was a third of its value at dt <= 2.5e-5 s. With
# the share 0 the creepages see the rail section's motion only (the displacements, the normal
# approach and the forces keep the arms), and the roll converges at dt = 5e-5 s (0.3 %
# between 5e-5 and 2.5e-5 s); 1 is the complete kinematics for runs at dt <= 2.5e-5 s.
RAIL_ROLL_RATE_IN_CREEP = 0.0


def _choose(mask, new, old):
    """Per sample, the residual's state tuple ``new`` where mask, else ``old``."""
    out = []
    for n_, o_ in zip(new, old):
        m = mask if n_.ndim == 1 else mask[None]
        out.append(np.where(m, n_, o_))
    return tuple(out)


def hertz_in_series(approach, gh, compliance):
    """Normal force N of a Hertz contact (approach = GH N^(2/3)) in series with a linear
    compliance c: the root of GH N^(2/3) + c N = approach (>= 0), by Newton's method on
    t = N^(1/3), started at the Hertz-only root (the function is convex in t, so the iterates
    fall monotonically onto the root; six steps reach double precision)."""
    t = np.sqrt(np.maximum(approach, 0.0) / gh)
    for _ in range(HERTZ_SERIES_ITERATIONS):
        f = gh * t * t + compliance * t**3 - approach
        t = t - np.where(t > 0, f / np.where(t > 0, 2 * gh * t + 3 * compliance * t * t, 1.0),
                         0.0)
    return t**3


def shen_hedrick_elkins_scale(fx, fy, mz, normal, mu):
    """Scale linear creep forces by the Shen-Hedrick-Elkins (1983) saturation factor:
    F' = mu N (beta - beta^2/3 + beta^3/27) for beta = F / (mu N) <= 3, mu N beyond."""
    fres = np.hypot(fx, fy)
    lim = mu * normal
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.where(lim > 0, fres / lim, 0.0)
        sat = np.where(beta <= 3.0, lim * (beta - beta**2 / 3 + beta**3 / 27), lim)
        eps = np.where(fres > 0, sat / fres, 0.0)
    eps = np.where(lim > 0, eps, 0.0)
    return fx * eps, fy * eps, mz * eps


