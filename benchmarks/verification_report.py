"""Write docs/verification.md: the forward model against answers known independently of it.

Each check computes a quantity with vtcd and compares it with a closed form, a published table
or a reference computation that does not share vtcd's code path; the table lists the
reference, vtcd's value, the tolerance, the outcome and the test that enforces it.
Run (about three minutes): .venv/bin/python benchmarks/verification_report.py [-o docs/verification.md]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vtcd.contact.creep import kalker_coefficients, kalker_linear, she_saturate
from vtcd.contact.slip_field import PatchFlexibilities, simplified_theory_forces
from vtcd.contact.wheelrail import ContactMaterial, build_tables
from vtcd.contact.wheelrail import F as TF
from vtcd.coupled.simulation import RunSettings, Simulation
from vtcd.coupled.variables import O
from vtcd.params import load_set
from vtcd.track import elements as el
from vtcd.vehicle import build_vehicle


@dataclass
class Check:
    name: str
    quantity: str
    reference: str
    value: str
    tolerance: str
    passed: bool
    command: str


def kalker_table() -> Check:
    # Kalker (1990) Table E.3 entries (a/b, nu, coefficient index, value)
    entries = [(1.0, 0.25, 0, 4.12), (0.5, 0.0, 1, 2.88), (0.1, 0.25, 2, 0.473),
               (2.0, 0.5, 0, 6.11), (10.0, 0.0, 2, 12.2), (0.1, 0.25, 3, 8.28),
               (1.0, 0.25, 3, 1.19), (10.0, 0.25, 3, 0.526)]
    dev = max(abs(kalker_coefficients(g, nu)[i] / v - 1) for g, nu, i, v in entries)
    return Check("Kalker coefficients", "C11, C22, C23, C33 at 8 table entries (max rel. dev.)",
                 "Kalker 1990, Table E.3", f"{dev:.1e}", "1e-9", dev < 1e-9,
                 "pytest tests/unit/contact/test_creep.py")


def slip_integral() -> Check:
    a, b, g, nu, v = 6e-3, 4e-3, 8e10, 0.28, 80.0
    flex = PatchFlexibilities.kalker(a, b, g, *kalker_coefficients(a / b, nu))
    dev = 0.0
    for xi, eta, phi in [(1e-3, 0, 0), (0, 1e-3, 0), (0, 0, 0.05), (2e-4, -3e-4, 0.02)]:
        def slip(p, xi=xi, eta=eta, phi=phi):
            return np.array([xi * v, eta * v, 0.0]) + phi * v * np.cross([0, 0, 1.0], p)
        f, m = simplified_theory_forces([0, 0, 0], [0, 0, 1], [1, 0, 0], v, a, b, flex, slip,
                                        n_grid=200)
        fx, fy, mz = kalker_linear(a, b, g, nu, xi, eta, phi)
        dev = max(dev, np.hypot(f[0] - fx, f[1] - fy) / np.hypot(fx, fy),
                  abs(m - mz) / max(abs(mz), 1e-9) if abs(mz) > 1e-6 else 0.0)
    return Check("Simplified theory over the patch", "creep forces and spin moment, 4 creepage "
                 "sets (max rel. dev.)", "Kalker's linear theory (1967, 1990)", f"{dev:.1e}",
                 "1e-3", dev < 1e-3, "pytest tests/unit/contact/test_slip_field.py")


def frame_free_creep(sim) -> Check:
    from vtcd.coupled.creep_check import creep_check

    rows = creep_check(sim, "numba")
    dev = max(r.force_error / r.force_scale for r in rows)
    merr = max(r.moment_error for r in rows)
    ok = all(r.force_error < 0.01 * r.force_scale + 1.0
             and r.moment_error < 0.01 * r.moment_scale + 0.05 for r in rows)
    return Check("Creep kinematics and signs", f"creep force vector and spin moment of the "
                 f"coupled kernel, {len(rows)} wheel cases, every creepage source alone and "
                 "combined (max rel. dev. of the force; max moment error)",
                 "rigid slip field of the wheelset in space, simplified theory over the patch",
                 f"{dev:.1e}; {merr:.3f} N m", "1 % + 1 N; 1 % + 0.05 N m", ok,
                 "pytest tests/integration/test_creep_kinematics.py")


def centred_wheelset(sim, vehicle) -> Check:
    """Q = N sin(delta) - G c^3 C23 (sin(delta) / r0) cos(delta) (saturated as the model)."""
    from vtcd.coupled.quasistatic import wheelset_contact

    load = float(vehicle.static_equilibrium().wheel_loads[0].sum())
    c = wheelset_contact(sim.system, 0.0, load, x_car=sim.x_start)
    row = sim.tables.at(0, 0.0)
    n = float(c.normal_force[0])
    delta, r0 = row[TF["ANGLE"]], sim.system.r0
    a, b = row[TF["A1"]] * np.cbrt(n), row[TF["B1"]] * np.cbrt(n)
    g = sim.tables.material.shear_modulus
    f_spin = g * (a * b) ** 1.5 * row[TF["C23"]] * np.sin(delta) / r0
    f_spin = float(she_saturate(f_spin, 0.0, 0.0, n, sim.tables.material.friction)[0])
    ref = n * np.sin(delta) - f_spin * np.cos(delta)
    got = float(c.rail_lateral_force[0])
    dev = abs(got / ref - 1)
    return Check("Centred wheelset", "lateral force on each rail (N, field side)",
                 "N sin(d) - G c^3 C23 (sin(d)/r0) cos(d), Kalker's spin term",
                 f"{got:.1f} (ref. {ref:.1f})", "1e-6", dev < 1e-6,
                 "pytest tests/integration/test_creep_kinematics.py")


def point_compliance() -> Check:
    E, I, kga, L = 2.059e11, 3.217e-5, 0.4 * 7.92e10 * 7.745e-3, 0.65
    dev = 0.0
    for s in (0.1, 0.37, 0.5, 0.8):
        euler = el.clamped_point_compliance(s, L, E * I, 0.0)
        dev = max(dev, abs(euler / (s**3 * (1 - s) ** 3 * L**3 / (3 * E * I)) - 1))
        shear = el.clamped_point_compliance(s, L, 1e6 * E * I, 12e6 * E * I / (kga * L**2))
        dev = max(dev, abs(shear / (s * (1 - s) * L / kga) - 1) - 1e-5)
    return Check("Rail under a point load inside an element", "clamped-clamped deflection at "
                 "the load, Euler and pure-shear limits (max rel. dev.)",
                 "Roark, Table 8.1 case 1d; s(1-s)L/(kGA)", f"{max(dev, 0):.1e}", "1e-5",
                 dev < 1e-5, "pytest tests/unit/track/test_beam_elements.py")


def ss_beam_frequency() -> Check:
    """First frequency of a simply supported Euler beam: (pi/L)^2 sqrt(EI/m)."""
    E, I, m, L, n = 2.059e11, 3.217e-5, 60.64, 6.5, 20
    h = L / n
    ke = el.beam_stiffness(E, I, np.full(n, h), np.zeros(n))
    me = el.beam_consistent_mass(m, 0.0, np.full(n, h), np.zeros(n))
    K, M = np.zeros((2 * n + 2,) * 2), np.zeros((2 * n + 2,) * 2)
    for e in range(n):
        d = slice(2 * e, 2 * e + 4)
        K[d, d] += ke[e]
        M[d, d] += me[e]
    keep = [i for i in range(2 * n + 2) if i not in (0, 2 * n)]
    import scipy.linalg

    w = np.sqrt(scipy.linalg.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)],
                                  eigvals_only=True)[0])
    ref = (np.pi / L) ** 2 * np.sqrt(E * I / m)
    dev = abs(w / ref - 1)
    return Check("Rail beam element", "first bending frequency of a simply supported 6.5 m "
                 "span, 20 Euler elements (rad/s)", "(pi/L)^2 sqrt(EI/m)", f"{w:.2f} (ref. {ref:.2f})", "1e-6",
                 dev < 1e-6, "pytest tests/unit/track/test_beam_elements.py")


def static_mesh(vehicle, params) -> Check:
    tables = build_tables(material=ContactMaterial(friction=1e-6))
    zr = {}
    for n in (1, 2):
        sim = Simulation(vehicle, params, tables, None,
                         RunSettings(length=5.0, run_in=1.0, rail_elements_per_bay=n))
        lay, ws = sim.track.layout, sim.system.ws_x[0]
        pad = int(np.argmin(np.abs(lay.pad_x - (sim.x_start + ws))))
        x_car = float(lay.pad_x[pad] + lay.spacing / 2 - ws)
        st = sim.window_stations(sim.line_stations(None, 1), 0)
        X = sim.static_state(st, x_car, 0.0)
        zr[n] = sim.system.contact_forces(X, np.zeros_like(X), x_car, 0.0)[1][:, :, O["ZR"], 0]
    dev = float(np.abs(zr[1] / zr[2] - 1).max())
    return Check("Wheel between rail nodes (statics)", "rail deflection under the 8 wheels, "
                 "wheelset 1 mid-element (1 element per bay) against a node there (2 per bay), "
                 "Timoshenko rail (max rel. dev.)", "the exact element with a node at the load",
                 f"{dev:.1e}", "1e-7", dev < 1e-7,
                 "pytest tests/integration/test_rail_contact.py")


def rail_mesh(vehicle, params) -> Check:
    from vtcd.coupled.mesh_study import run_mesh

    tables = build_tables()
    runs = {n: run_mesh(vehicle, tables, params, None, n, 30.0, 15.0, 300 / 3.6) for n in (2, 8)}
    dev = abs(runs[2].lines[1] / runs[8].lines[1] - 1)
    return Check("Rail mesh convergence (dynamics)", "pad-passing line of the wheel-rail force, "
                 "smooth track, 300 km/h, 2 against 8 elements per bay (rel. dev.)",
                 "the 8-per-bay mesh", f"{dev:.1e} ({runs[2].lines[1]:.0f} N vs "
                 f"{runs[8].lines[1]:.0f} N)", "3e-2", dev < 3e-2,
                 "python benchmarks/rail_contact_convergence.py; pytest -m slow "
                 "tests/integration/test_rail_contact.py")


def reduced_model(vehicle, params) -> list[Check]:
    from vtcd.irregularity import synthesize
    from vtcd.reference.comparison import compare

    tables = build_tables()
    irr = synthesize("tbt3352", length=250.0, dx=0.1, seed=3)
    out = []
    for label, z in (("smooth track", None), ("TB/T 3352 track", (irr.x0, irr.dx,
                                                                  irr.rails()[0][0]))):
        c = compare(vehicle, tables, params, irregularity_z=z)
        dev_std = float(np.abs(c.std_coupled / c.std_reduced - 1).max())
        dev_max = float(np.abs(c.max_coupled / c.max_reduced - 1).max())
        rel_rms = float((c.rms_difference / c.std_reduced).max())
        out.append(Check(f"Coupled model vs independent reduced model, {label}",
                         "wheel-rail force of the 4 wheelsets, 300 km/h, Euler rail on pads on "
                         "a rigid base: std, peak (max rel. dev.), rms difference of the "
                         "histories / std",
                         "half car on a modal rail, own RK4 integrator "
                         "(vtcd.reference.half_vehicle)",
                         f"{dev_std:.1e}, {dev_max:.1e}, {rel_rms:.2f}", "1e-2, 1e-2, 0.15",
                         dev_std < 1e-2 and dev_max < 1e-2 and rel_rms < 0.15,
                         "pytest -m slow tests/integration/test_reduced_model.py"))
    return out


def _free_wheelset(x=0.0, name="wheelset1"):
    from vtcd.vehicle import Body

    return Body(name, 1780.0, (949.0, 118.0, 967.0), (x, -0.43))


def klingel_on_tables(vehicle) -> Check:
    """A free wheelset on the S1002/CHN60 tables at 3 m/s: 2 pi sqrt(r0 b / lambda_e)."""
    from vtcd.vehicle import Vehicle
    from vtcd.vehicle.linear_contact import linear_contact
    from vtcd.vehicle.stability import eigenvalues

    load = float(vehicle.static_equilibrium().wheel_loads[0].sum())
    ws = Vehicle([_free_wheelset()], [], ("wheelset1",), 0.43, 0.7465)
    dev, shown = 0.0, ""
    for a in (0.002, 0.003, 0.004):
        c = linear_contact(build_tables(), load, a)
        ev = eigenvalues(ws, 3.0, c)
        osc = ev[np.abs(ev.imag) > 1e-6]
        got = 2 * np.pi * 3.0 / abs(osc[np.argmax(osc.real)].imag)
        ref = 2 * np.pi * np.sqrt(c.rolling_radius * c.semi_span / c.conicity)
        dev = max(dev, abs(got / ref - 1))
        if a == 0.003:
            shown = f"{got:.3f} m (ref. {ref:.3f} m) at 3 mm"
    return Check("Free wheelset on the profile tables", "kinematic wavelength at 3 m/s, "
                 "amplitudes 2, 3, 4 mm (max rel. dev.)", "Klingel 2 pi sqrt(r0 b / lambda_e), "
                 "lambda_e of the tables' rolling-radius difference (EN 15302 harmonic)",
                 f"{dev:.1e}; {shown}", "2e-2", dev < 2e-2,
                 "pytest tests/unit/test_stability.py")


def rigid_bogie_wavelength() -> Check:
    from vtcd.vehicle import Body, Element, Vehicle
    from vtcd.vehicle.stability import conical_contact, eigenvalues

    lam, l, b, r0, v, k = 0.2, 1.25, 0.7465, 0.43, 2.0, 5e9
    bodies = [Body("bogie", 3300.0, (2673.0, 1807.0, 3300.0), (0.0, -0.6)),
              _free_wheelset(l, "wheelset1"), _free_wheelset(-l, "wheelset2")]
    els = [Element(f"{w}{d}{s}", "bogie", w, (x, s, 0.17), (0.0, s, 0.0), vec, k)
           for w, x in (("wheelset1", l), ("wheelset2", -l)) for s in (-1.0, 1.0)
           for d, vec in (("x", (1.0, 0.0, 0.0)), ("y", (0.0, 1.0, 0.0)))]
    ev = eigenvalues(Vehicle(bodies, els, ("wheelset1", "wheelset2"), r0, b), v,
                     conical_contact(lam, 1e7, 1e7, r0, b))
    slow = ev[(np.abs(ev.imag) > 1e-3) & (np.abs(ev) < 50.0)]
    got = 2 * np.pi * v / np.abs(slow.imag).min()
    ref = 2 * np.pi * np.sqrt(r0 * b / lam * (1 + (l / b) ** 2))
    dev = abs(got / ref - 1)
    return Check("Rigid bogie", "kinematic wavelength at 2 m/s, conical wheels 0.2 (m)",
                 "Wickens 2003: 2 pi sqrt(r0 b / lambda (1 + l^2 / b^2))",
                 f"{got:.3f} (ref. {ref:.3f})", "1e-2", dev < 1e-2,
                 "pytest tests/unit/test_stability.py")


def suspended_wheelset_critical_speed() -> Check:
    import scipy.optimize

    from vtcd.vehicle import Element, Vehicle
    from vtcd.vehicle.stability import conical_contact, critical_speed

    lam, f11, f22, ky, kpsi, m, iz, b, r0 = 0.2, 8e6, 7e6, 1.2e6, 2.0e6, 1780.0, 967.0, 0.7465, 0.43
    els = [Element("ky", None, "wheelset1", (0, 0, 0), (0, 0, 0), (0.0, 1.0, 0.0), ky),
           Element("kpsi", None, "wheelset1", (0, 0, 0), (0, 0, 0), (0.0, 0.0, 1.0), kpsi,
                   kind="rotation")]

    def hurwitz(v):
        a, c = 2 * f22 / v, 2 * f11 * b**2 / v
        a4, a3, a2 = m * iz, m * c + a * iz, m * kpsi + a * c + ky * iz
        a1, a0 = a * kpsi + c * ky, ky * kpsi + 4 * f11 * f22 * b * lam / r0
        return a3 * a2 * a1 - a1**2 * a4 - a3**2 * a0

    ref = scipy.optimize.brentq(hurwitz, 1.0, 400.0, xtol=1e-6)
    got = critical_speed(Vehicle([_free_wheelset()], els, ("wheelset1",), r0, b),
                         contacts=conical_contact(lam, f11, f22, r0, b),
                         v_max=400.0).critical_speed
    dev = abs(got / ref - 1)
    return Check("Suspended wheelset critical speed", "lowest unstable speed of a wheelset on "
                 "lateral and yaw springs (m/s)", "Routh-Hurwitz boundary of its quartic",
                 f"{got:.3f} (ref. {ref:.3f})", "1e-4", dev < 1e-4,
                 "pytest tests/unit/test_stability.py")


def lateral_stiffness_from_tables(sim, vehicle) -> Check:
    from vtcd.coupled.quasistatic import lateral_stiffness
    from vtcd.vehicle.linear_contact import static_forces

    load = float(vehicle.static_equilibrium().wheel_loads[0].sum())
    ref = lateral_stiffness(sim.system, 3e-3, load, x_car=sim.x_start)["secant"]
    got = -static_forces(sim.tables, 3e-3, load, sim.tables.material.friction)[0][0] / 3e-3
    dev = abs(got / ref - 1)
    return Check("Wheelset lateral stiffness", "secant at 3 mm, gravitational + spin, creep "
                 "saturated as the coupled run (MN/m)", "coupled model's quasi-static "
                 "wheelset (vtcd.coupled.quasistatic)", f"{got / 1e6:.3f} (ref. {ref / 1e6:.3f})",
                 "2e-3", dev < 2e-3, "pytest tests/unit/test_stability.py; python "
                 "benchmarks/wheelset_lateral_stiffness.py")


def maxwell_damper() -> Check:
    from vtcd.vehicle.yaw_damper import maxwell_step, sinusoidal_response

    c, k, dt, freq = 3e5, 1e7, 1e-4, 6.0
    w = 2 * np.pi * freq
    t = np.arange(int(12 / freq / dt)) * dt
    f = np.zeros(t.size)
    for i in range(1, t.size):
        f[i] = maxwell_step(f[i - 1], 0.01 * np.sin(w * (t[i] - dt / 2)), dt, c, k, 1e9)
    tail = t > 6 / freq
    fit = np.linalg.lstsq(np.c_[np.sin(w * t[tail]), np.cos(w * t[tail])], f[tail],
                          rcond=None)[0]
    ratio, lag = sinusoidal_response(w, c, k)
    d_amp = abs(np.hypot(*fit) / (c * 0.01 * ratio) - 1)
    d_lag = abs(-np.arctan2(fit[1], fit[0]) - lag)
    return Check("Maxwell yaw damper", "force amplitude and phase lag under a 6 Hz sinusoidal "
                 "extension rate, exact exponential step (rel. dev.; rad)",
                 "c U / sqrt(1 + (w c/k)^2), lag atan(w c / k)", f"{d_amp:.1e}; {d_lag:.1e}",
                 "2e-3; 3e-3", d_amp < 2e-3 and d_lag < 3e-3,
                 "pytest tests/unit/test_stability.py")


def stability_checks(sim, vehicle) -> list[Check]:
    return [klingel_on_tables(vehicle), rigid_bogie_wavelength(),
            suspended_wheelset_critical_speed(), lateral_stiffness_from_tables(sim, vehicle),
            maxwell_damper()]


def rail_roll(vehicle, params) -> list[Check]:
    from vtcd.coupled.rail_roll_check import roll_checks

    out = []
    for c in roll_checks(vehicle, params):
        dev_r, dev_v = c.roll / c.roll_exact - 1, c.lateral / c.lateral_exact - 1
        out.append(Check(
            f"Rail roll, {c.case}", f"rail roll and lateral deflection under the wheel, load at "
            f"the contact point (P {c.vertical_force / 1e3:.1f} kN, Y {c.lateral_force / 1e3:.1f}"
            f" kN, torque about the shear centre {c.torque:.0f} N m): {c.roll * 1e3:.4f} mrad, "
            f"{c.lateral * 1e3:.4f} mm", "infinite torsion bar and Euler beam on periodic "
            "discrete supports, exact (Floquet modes of the bays)",
            f"{dev_r:.1e}; {dev_v:.1e}", "1e-4; 1e-5", abs(dev_r) < 1e-4 and abs(dev_v) < 1e-5,
            "pytest tests/integration/test_rail_roll.py"))
    return out


def flange_contact(sim, tables) -> list[Check]:
    from vtcd.coupled.flange_check import flange_step_run, flank_angle_error, nadal_rows

    rows = nadal_rows(sim)
    dev = max(abs(r.y_over_q / r.nadal - 1) for r in rows)
    climb = next(r for r in rows if r.case.startswith("up"))
    err, exact = flank_angle_error(tables)
    coarse, fine = (flange_step_run(sim.vehicle, sim.params, tables, dt=dt, sample_dt=5e-5)
                    for dt in (5e-5, 6.25e-6))
    dt_dev = max(np.abs(coarse.P / fine.P - 1).max(), np.abs(coarse.Y / fine.Y - 1).max())
    return [
        Check("Flange contact at full creep saturation", "Y/Q of a wheel on its flange (contact "
              f"angle {climb.angle:.3f} rad) rolling at +-50 mrad yaw, kernel and NumPy "
              f"reference (max rel. dev.; flange-climb value {climb.y_over_q:.4f})",
              "Nadal 1896: (tan d -+ mu) / (1 +- mu tan d)", f"{dev:.1e}", "1e-6", dev < 1e-6,
              "pytest tests/integration/test_flange_contact.py"),
        Check("Contact table on the flange flank", "contact angle at d = 6.31-6.49 mm "
              "(max abs. dev., rad) of the refined table", "the contact geometry at those d "
              f"({exact.min():.3f}-{exact.max():.3f} rad); the 0.25 mm uniform table is off by "
              "more than 0.3 rad there", f"{err:.1e}", "0.01", err < 0.01,
              "pytest tests/integration/test_flange_contact.py"),
        Check("Flange impact against the time step", "peak P and Y of the leading wheelset "
              "thrown onto its flange by a 10 mm alignment step at 300 km/h, default dt "
              "5e-5 s (sub-stepped on the flange) against 6.25e-6 s, both read every 5e-5 s "
              f"(max rel. dev.; P {fine.P.max():.1f} kN)", "the finest step", f"{dt_dev:.1e}",
              "5e-3", dt_dev < 5e-3, "pytest -m slow tests/integration/test_flange_contact.py; "
              "python benchmarks/flange_table_convergence.py --dt-study"),
    ]


def time_step(vehicle, params) -> list[Check]:
    from vtcd.coupled.step_study import oscillator_orders, step_convergence
    from vtcd.irregularity import synthesize

    osc = np.array(oscillator_orders())
    irr = synthesize("tbt3352", length=150.0, dx=0.1, seed=3).on_rails()
    tables = build_tables()
    hist = step_convergence(vehicle, tables, params, irr)
    fine = hist.order_below(6.25e-6)
    stats = step_convergence(vehicle, tables, params, irr, levels=5, length=20.0)
    drift = abs(stats.std[0] / stats.std[-1] - 1)
    return [
        Check("Zhai's method, damped oscillator", "observed order of x(1.125 s), dt = 1/256 "
              "... 1/2048 s, damping ratio 0.05", "the closed form; second order (Zhai 1996)",
              ", ".join(f"{o:.3f}" for o in osc), "2 +- 0.05", bool(np.all(abs(osc - 2) < 0.05)),
              "pytest tests/integration/test_time_step.py"),
        Check("Coupled model against the time step", "observed order of the wheel-rail force "
              "history, 2.5 m from the static state, TB/T 3352 track, 300 km/h, dt = 6.25e-6 "
              "... 7.8e-7 s; at the default 5e-5 s: rms of P(dt) - P(dt/2) over the force's "
              "std, and the std over 20 m against dt = 3.1e-6 s",
              "second order (Zhai 1996); the finest steps",
              f"{', '.join(f'{o:.3f}' for o in fine)}; {hist.rms_diff[0] / hist.std[0]:.3f}; "
              f"{drift:.1e}", "2 +- 0.1; -; 1e-3",
              bool(np.all(abs(fine - 2) < 0.1) and drift < 1e-3),
              "pytest -m slow tests/integration/test_time_step.py; "
              "python benchmarks/time_step_convergence.py"),
    ]


def render(checks, seconds: float) -> str:
    lines = ["# Verification of the forward model", "",
             "Generated by `.venv/bin/python benchmarks/verification_report.py` "
             f"({seconds:.0f} s). Each row compares a vtcd quantity with an answer known "
             "independently of vtcd's code path; the last column names the test (or benchmark) "
             "that checks it.", "",
             "| check | quantity | reference | vtcd | tolerance | outcome | command |",
             "|---|---|---|---|---|---|---|"]
    for c in checks:
        lines.append(f"| {c.name} | {c.quantity} | {c.reference} | {c.value} | {c.tolerance} | "
                     f"{'pass' if c.passed else 'FAIL'} | `{c.command}` |")
    lines += ["", "Flange forces against the contact table's step and the time step: "
              "`.venv/bin/python benchmarks/flange_table_convergence.py --tables --dt-study`.",
              ""]
    return "\n".join(lines)


def abc_posterior() -> Check:
    """The sbi method's core (vtcd.estimation.abc) on the linear-Gaussian model of its unit
    test, whose posterior is the conjugate Gaussian update."""
    import importlib.util

    from vtcd.estimation.abc import choose_summaries, rejection_regression, weighted_quantiles

    path = Path(__file__).resolve().parents[1] / "tests/unit/estimation/test_abc.py"
    spec = importlib.util.spec_from_file_location("abc_model", path)
    t = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(t)
    rng = np.random.default_rng(1)
    theta = rng.multivariate_normal(t.M0, t.S0, size=20000)
    x_bank = t.simulate(theta, rng)
    smap = choose_summaries(x_bank, theta)[0]
    s_bank = smap(x_bank)

    def posterior(x, n):
        post = rejection_regression(theta, s_bank, smap(x[None])[0], n)
        return post.draws, post.weights

    x_obs = t.simulate(np.array([[1.6, 0.2]]), np.random.default_rng(7))[0]
    m, P = t.exact_posterior(x_obs)
    d, w = posterior(x_obs, 3000)
    mean = w @ d
    sd = np.sqrt(np.diag(P))
    err = np.abs(mean - m) / sd
    ratio = np.sqrt(np.diag(((d - mean).T * w) @ (d - mean))) / sd
    rng = np.random.default_rng(11)
    truths = rng.multivariate_normal(t.M0, t.S0, size=300)
    hits = np.zeros(2)
    for tr, x in zip(truths, t.simulate(truths, rng)):
        d, w = posterior(x, 2000)
        for j in range(2):
            lo, hi = weighted_quantiles(d[:, j], w, (0.05, 0.95))
            hits[j] += lo <= tr[j] <= hi
    cover = hits / truths.shape[0]
    ok = bool(np.all(err < 0.1) and np.all(np.abs(ratio - 1) < 0.1)
              and np.all(np.abs(cover - 0.9) < 3 * np.sqrt(0.09 / 300)))
    return Check("ABC with regression adjustment vs exact posterior (sbi method's core)",
                 "linear-Gaussian model (2 parameters, 6 data), bank of 20000 prior draws: "
                 "posterior mean error / posterior sd, sd ratio, coverage of the 90 % intervals "
                 "over 300 prior-drawn truths", "conjugate Gaussian posterior, binomial 0.9",
                 f"{err[0]:.3f} and {err[1]:.3f} sd; {ratio[0]:.2f}, {ratio[1]:.2f}; "
                 f"{cover[0]:.3f}, {cover[1]:.3f}", "0.1 sd; 10 %; 0.9 +- 0.052", ok,
                 "pytest tests/unit/estimation/test_abc.py")


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-o", "--output", type=Path, default=Path("docs/verification.md"))
    args = ap.parse_args()
    t0 = time.perf_counter()
    vehicle, params = build_vehicle("seed-paper-vehicle"), load_set("seed-paper-slab-track")
    sim = Simulation(vehicle, params, build_tables(), None, RunSettings(length=5.0, run_in=1.0))
    checks = [kalker_table(), slip_integral(), frame_free_creep(sim),
              centred_wheelset(sim, vehicle), point_compliance(), ss_beam_frequency(),
              static_mesh(vehicle, params), rail_mesh(vehicle, params),
              *reduced_model(vehicle, params), *stability_checks(sim, vehicle),
              *rail_roll(vehicle, params), *flange_contact(sim, sim.tables),
              *time_step(vehicle, params), abc_posterior()]
    text = render(checks, time.perf_counter() - t0)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.output.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(args.output)
    for c in checks:
        print(f"{'pass' if c.passed else 'FAIL'}  {c.name}: {c.value} (tolerance {c.tolerance})")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
