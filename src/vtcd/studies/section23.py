"""The paper's Section 2.3 check: saturated Kalker (Shen-Hedrick-Elkins) creep forces against
FASTSIM, on creepage sweeps and on the creepage history of a hunting wheelset (cf. Figure 5).

The creep laws themselves are :mod:`vtcd.contact.creep`; this module builds the inputs of the
comparison and its RMS differences (``vtcd contact compare-fastsim``).
"""

from __future__ import annotations

import numpy as np

from vtcd.contact.creep import (
    STEEL_POISSON_RATIO,
    STEEL_SHEAR_MODULUS,
    fastsim,
    kalker_coefficients,
    shen_hedrick_elkins,
    wheelset_creepages,
)
from vtcd.errors import VtcdError

__all__ = ["hunting_creepage_history", "fastsim_comparison"]


def hunting_creepage_history(duration=2.0, dt=1e-3, speed=83.33, amplitude=4e-3, conicity=0.15,
                             nominal_radius=0.43, half_contact_spacing=0.7465,
                             yaw_lag=0.35, noise=0.2, normal_force=70e3, seed=1):  # fmt: skip
    """Synthetic creepage history of the left wheel of a hunting wheelset (paper Sec. 2.3 input).

    Sinusoidal lateral motion at the kinematic (Klingel) wavelength ``2 pi sqrt(r0 l0/lambda)``
    (e.g. Wickens, *Fundamentals of Rail Vehicle Dynamics*, 2003, Ch. 2) with the yaw lagging
    the kinematic value by ``yaw_lag`` rad, plus a seeded random part (relative size ``noise``,
    random sines of 0.5-4 Hz) standing in for track irregularity; conical tread
    ``r = r0 + lambda y``, contact angle ``lambda``; the wheel load varies by a few per cent.
    Returns a dict of arrays (SI).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, dt)
    wavelength = 2.0 * np.pi * np.sqrt(nominal_radius * half_contact_spacing / conicity)
    w = 2.0 * np.pi * speed / wavelength
    y = amplitude * (np.sin(w * t) + noise * _random_sines(rng, t))
    psi = amplitude * w / speed * (np.cos(w * t + yaw_lag) + noise * _random_sines(rng, t))
    ydot, psidot = np.gradient(y, dt), np.gradient(psi, dt)
    r = nominal_radius + conicity * y
    xi, eta, phi = wheelset_creepages(speed, ydot, psi, psidot, r, conicity, half_contact_spacing,
                                      nominal_radius=nominal_radius)  # fmt: skip
    load = normal_force * (1.0 + 0.04 * np.sin(2 * np.pi * 3.0 * t)
                           + 0.03 * _random_sines(rng, t, 5.0, 30.0))  # fmt: skip
    return {"t": t, "y": y, "psi": psi, "rolling_radius": r, "xi": xi, "eta": eta, "phi": phi,
            "normal_force": load}  # fmt: skip


def _random_sines(rng, t, f_lo=0.5, f_hi=4.0, n=12):
    """Seeded sum of ``n`` sines with random frequencies in [f_lo, f_hi] Hz, unit RMS."""
    f = rng.uniform(f_lo, f_hi, n)
    ph = rng.uniform(0.0, 2.0 * np.pi, n)
    return np.sqrt(2.0 / n) * np.sin(2.0 * np.pi * f[:, None] * t + ph[:, None]).sum(axis=0)


def fastsim_comparison(normal_force=70e3, friction=0.3, wheel_radius=0.43, rail_crown_radius=0.3,
                       shear_modulus=STEEL_SHEAR_MODULUS, poisson_ratio=STEEL_POISSON_RATIO,
                       spin=0.3, n_points=81, seed=1, n_x=20, n_y=20):  # fmt: skip
    """The paper's Sec. 2.3 check: SHE-saturated Kalker vs FASTSIM, on sweeps and a history.

    Sweeps of xi (eta = phi = 0), eta (xi = phi = 0) and eta with spin ``spin`` (1/m), up to
    five times the creepage at which the linear force reaches mu N; then the synthetic hunting
    history of :func:`hunting_creepage_history` (cf. the paper's Figure 5). Returns a dict with
    the arrays and RMS differences (N and relative to mu N).
    """
    from vtcd.contact.normal import hertz_patch

    if not 1e3 <= normal_force <= 1e6:
        raise VtcdError(
            f"normal_force must be in [1e3, 1e6] N (SI: 70e3 for 70 kN), got {normal_force!r}"
        )
    if not 0.0 < friction <= 1.0:
        raise VtcdError(f"friction must be in (0, 1] (a coefficient, not %), got {friction!r}")
    model = dict(shear_modulus=shear_modulus, poisson_ratio=poisson_ratio, friction=friction)
    curv_x, curv_y = 0.5 / wheel_radius, 0.5 / rail_crown_radius
    patch = hertz_patch(normal_force, curv_x, curv_y, shear_modulus, poisson_ratio)
    c11, _, _, _ = kalker_coefficients(patch.a / patch.b, poisson_ratio)
    s_max = 5.0 * friction * normal_force / (shear_modulus * patch.a * patch.b * c11)
    s = np.linspace(-s_max, s_max, n_points)
    zero = np.zeros_like(s)
    sweeps = {}
    for name, (xi, eta, phi) in {"xi": (s, zero, zero), "eta": (zero, s, zero),
                                 "eta_spin": (zero, s, zero + spin)}.items():  # fmt: skip
        args = (patch.a, patch.b, normal_force)
        she = shen_hedrick_elkins(*args, **model, xi=xi, eta=eta, phi=phi)
        fsm = fastsim(*args, **model, xi=xi, eta=eta, phi=phi, n_x=n_x, n_y=n_y)
        sweeps[name] = {"creepage": s, "phi": phi, "she": she, "fastsim": fsm}
    hist = hunting_creepage_history(normal_force=normal_force, seed=seed,
                                    nominal_radius=wheel_radius)  # fmt: skip
    hp = hertz_patch(hist["normal_force"], 0.5 / hist["rolling_radius"], curv_y,
                     shear_modulus, poisson_ratio)  # fmt: skip
    creep = dict(xi=hist["xi"], eta=hist["eta"], phi=hist["phi"])
    hist["she"] = shen_hedrick_elkins(hp.a, hp.b, hist["normal_force"], **model, **creep)
    hist["fastsim"] = fastsim(hp.a, hp.b, hist["normal_force"], **model, **creep, n_x=n_x, n_y=n_y)
    mun = friction * normal_force
    cases = {"xi sweep Fx": (sweeps["xi"], 0), "eta sweep Fy": (sweeps["eta"], 1),
             "eta sweep with spin Fy": (sweeps["eta_spin"], 1), "history Fx": (hist, 0),
             "history Fy": (hist, 1)}  # fmt: skip
    rms = {k: _rms(d["she"][i] - d["fastsim"][i]) for k, (d, i) in cases.items()}
    return {
        "inputs": {"normal_force": normal_force, "friction": friction, "wheel_radius": wheel_radius,
                   "rail_crown_radius": rail_crown_radius, "shear_modulus": shear_modulus,
                   "poisson_ratio": poisson_ratio, "spin": spin, "seed": seed,
                   "n_x": n_x, "n_y": n_y},  # fmt: skip
        "patch": {"a": patch.a, "b": patch.b, "peak_pressure": patch.peak_pressure},
        "sweeps": sweeps,
        "history": hist,
        "rms": {k: {"newton": v, "relative_to_muN": v / mun} for k, v in rms.items()},
    }


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))
