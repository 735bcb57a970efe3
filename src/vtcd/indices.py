"""Ride-comfort and running-safety indices from simulated time histories (SI units).

Conventions (as in the rest of vtcd): x forward, y right, z down. Wheel-rail forces are in N;
the vertical wheel-rail force P (``wheel_rail_force_z``) is taken positive in compression
(the wheel pressing down on the rail, +z), so a wheel in contact has P > 0 and P <= 0 means
lift-off. Lateral forces Q (``wheel_rail_force_y``) act on each rail and are positive towards
that rail's field side (away from the track centre), as vtcd results store them (the recorded
variables' table, ``vtcd.coupled.variables``); the wheelset lateral force H is then
Q_right - Q_left in the track frame (y to the right). The recorder computes its derived
variables with the functions of this module, so a result and its summary agree.

Ride index (Sperling, spectral method of GB 5599)
-------------------------------------------------
For each spectral line i of the acceleration record (single-sided *peak* amplitude a_i of the
FFT line at f_i, i.e. a sinusoid ``a sin(2 pi f t)`` gives a_i = a at f_i = f):

    W = 0.896 * [ sum_i a_i^3 F(f_i) / f_i ]^(1/10),   a_i in cm/s^2, f_i in Hz

which is the same formula as ``3.57 [sum a_i^3 F / f]^0.1`` with a_i in **m/s^2**
(0.896 * 100^0.3 = 3.567) or ``7.08 [...]^0.1`` with a_i in g (0.896 * 981^0.3 = 7.08).
Note: the factor 3.57 goes with m/s^2, not with cm/s^2.

Frequency correction factor F(f) (GB 5599):

    vertical: 0.325 f^2 (0.5-5.9 Hz), 400 / f^2 (5.9-20 Hz), 1 (> 20 Hz)
    lateral:  0.8 f^2   (0.5-5.4 Hz), 650 / f^2 (5.4-26 Hz), 1 (> 26 Hz)

Sources: GB 5599-85 / GB/T 5599-2019 (Appendix E, "stability index W"), as reproduced in a
published course report that implements the vertical branch with exactly these constants and
the 0.896 / cm/s^2 form (renrendoc.com/paper/206953411.html, "Sperling指标计算实验报告").
The lateral constants (0.8 f^2, 650 / f^2, 26 Hz) are the standard's; they could not be read
in a retrievable source here, but they are continuous at their break points like the vertical
ones (0.8 * 5.4^2 = 23.3 vs 650 / 5.4^2 = 22.3; 650 / 26^2 = 0.96).

Known limitation of this "frequency-domain cube" algorithm (Zhang et al., J. Tongji Univ.
51(9), 2023, doi:10.11908/j.issn.0253-374x.22146; Deng et al., Veh. Syst. Dyn.,
doi:10.1080/00423114.2019.1677923): for a broadband signal the sum of cubed line amplitudes
depends on the frequency resolution, i.e. on the record length. GB/T 5599-2019 evaluates 5 s
segments (GB 5599-85: 18-20 s); use :func:`sperling_index_segments` for that. For a pure
sinusoid on an FFT line the result does not depend on the length.

Running safety
--------------
- derailment coefficient Q/P per wheel;
- wheel unloading rate Delta P / P_bar (GB 5599 "轮重减载率");
- wheelset (axle, track-shifting) lateral force H and the Prud'homme limit 10 + P0/3 kN.
The limits below are the values commonly quoted for the Chinese standards; they were NOT
checked against the standard texts (not retrievable here), so treat them as defaults to
compare with, not as a conformity assessment (which also needs the standards' filtering,
duration and statistics rules, and the edition that applies).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from vtcd.coupled.variables import VARIABLES
from vtcd.errors import VtcdError

# --- constants -----------------------------------------------------------------------------

#: Sperling constant for acceleration in cm/s^2 (GB 5599); 3.567 for m/s^2, 7.08 for g.
SPERLING_K_CM = 0.896
SPERLING_K_SI = SPERLING_K_CM * 100.0**0.3  # 3.567..., the "3.57" of the m/s^2 form

#: F(f) break points and coefficients (GB 5599): (f1, c1 [F = c1 f^2], f2, c2 [F = c2 / f^2]).
FREQUENCY_CORRECTION = {
    "vertical": (5.9, 0.325, 20.0, 400.0),
    "lateral": (5.4, 0.8, 26.0, 650.0),
}

#: Ride-index grades for passenger cars (GB 5599): W < 2.5 excellent (优), 2.5-2.75 good
#: (良好), 2.75-3.0 acceptable (合格); above: not acceptable. Freight cars: 3.5 / 4.0 / 4.25.
RIDE_GRADES = {
    "passenger": ((2.5, "excellent"), (2.75, "good"), (3.0, "acceptable")),
    "freight": ((3.5, "excellent"), (4.0, "good"), (4.25, "acceptable")),
}

#: Sperling's perception scale for W (as tabulated e.g. in Urban Rail Transit 2015,
#: doi:10.1007/s40864-015-0007-8, Table 4).
SPERLING_PERCEPTION = (
    (1.0, "just noticeable"),
    (2.0, "clearly noticeable"),
    (2.5, "more pronounced but not unpleasant"),
    (3.0, "strong, irregular, but still tolerable"),
    (3.25, "very irregular"),
    (3.5, "extremely irregular, unpleasant"),
    (4.0, "extremely unpleasant, prolonged exposure harmful"),
)

#: Derailment coefficient Q/P limit 0.8 (attributed to GB/T 5599-2019 and TB 10761-2013;
#: not verified against the texts); GB 5599-85 had 1.2 (danger) / 1.0 (allowable).
DERAILMENT_COEFFICIENT_LIMIT = 0.8
DERAILMENT_COEFFICIENT_LIMITS_GB5599_85 = {"danger": 1.2, "allowable": 1.0}

#: Wheel unloading rate Delta P / P_bar limit: 0.60 allowable (GB 5599-85; 0.65 danger;
#: not verified against the text).
#: GB/T 5599-2019 and TB 10761 state speed-dependent values (0.65 ... 0.8 are quoted); check
#: the edition that applies before using the value for acceptance.
UNLOADING_RATE_LIMIT = 0.6
UNLOADING_RATE_LIMITS_GB5599_85 = {"danger": 0.65, "allowable": 0.6}

#: Prud'homme track-shifting limit H_lim = alpha (10 kN + P0 / 3), P0 the static axle load
#: (UIC 518 / EN 14363 write it 10 + 2 Q0 / 3 with Q0 the static wheel load; alpha = 1 for
#: passenger vehicles and locomotives, 0.85 for freight wagons).
PRUDHOMME_CONSTANT_N = 10.0e3

SOURCES = {
    "sperling": "GB 5599-85 / GB/T 5599-2019 Appendix E (spectral method)",
    "ride_grade": "GB 5599 passenger-car grades",
    "derailment": "GB/T 5599-2019, TB 10761-2013 (limit 0.8)",
    "unloading": "GB 5599-85 allowable limit 0.6 (danger 0.65)",
    "prudhomme": "Prud'homme, UIC 518 / EN 14363: 10 kN + P0/3",
}


# --- ride index ----------------------------------------------------------------------------

def frequency_correction(f, direction: str = "vertical") -> np.ndarray:
    """Sperling frequency correction factor F(f) of GB 5599 (dimensionless), f in Hz.

    Defined from 0.5 Hz up; below 0.5 Hz the low-frequency branch c1 f^2 is continued.
    """
    f1, c1, f2, c2 = _correction(direction)
    f = np.asarray(f, dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(f < f1, c1 * f**2, np.where(f < f2, c2 / f**2, 1.0))


def sperling_spectrum(acc, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """(f, a): FFT line frequencies (Hz) and single-sided peak amplitudes (unit of `acc`).

    Rectangular window, mean removed; a_k = 2 |X_k| / N (|X_k| / N at DC and Nyquist), so a
    sinusoid of amplitude A whose frequency is an FFT line gives a = A on that line.
    """
    a = _series(acc, "acc")
    fs = _positive(fs, "fs")
    n = a.size
    spec = np.abs(np.fft.rfft(a - a.mean())) / n
    spec[1:] *= 2.0
    if n % 2 == 0:
        spec[-1] /= 2.0
    return np.fft.rfftfreq(n, 1.0 / fs), spec


def sperling_index(acc, fs: float, direction: str = "vertical",
                   band: tuple[float, float] = (0.5, 40.0)) -> float:
    """Sperling ride index W of an acceleration history `acc` (m/s^2) sampled at `fs` Hz.

    Spectral method of GB 5599 (see the module docstring): W = 0.896 [sum a^3 F(f)/f]^0.1 with
    the FFT line amplitudes a in cm/s^2, over the lines with band[0] <= f <= band[1] (the
    upper edge is clipped to the Nyquist frequency). `direction` is "vertical" or "lateral".
    Returns 0.0 for a record without content in the band.
    """
    _correction(direction)
    lo, hi = _band(band, fs)
    f, amp = sperling_spectrum(acc, fs)
    sel = (f >= lo) & (f <= hi) & (f > 0)
    if not sel.any():
        raise VtcdError(f"no FFT line in the band {lo:g}-{hi:g} Hz: the record "
                        f"({np.asarray(acc).size / fs:g} s at {fs:g} Hz) is too short")
    a_cm = 100.0 * amp[sel]
    total = float(np.sum(a_cm**3 * frequency_correction(f[sel], direction) / f[sel]))
    return SPERLING_K_CM * total**0.1 if total > 0 else 0.0


def sperling_or_nan(acc, fs: float, direction: str = "vertical",
                    band: tuple[float, float] = (0.5, 40.0)) -> float:
    """:func:`sperling_index`, or NaN for a record too short for the band (under 16 samples or
    no FFT line in it) or with non-finite values."""
    acc = np.asarray(acc, dtype=float)
    if acc.size < 16 or not np.all(np.isfinite(acc)):
        return math.nan
    try:
        return sperling_index(acc, fs, direction, band)
    except VtcdError:
        return math.nan


def sperling_index_segments(acc, fs: float, segment: float = 5.0,
                            direction: str = "vertical",
                            band: tuple[float, float] = (0.5, 40.0)) -> np.ndarray:
    """W of each full, non-overlapping `segment`-second piece of `acc` (GB/T 5599-2019: 5 s).

    A remainder shorter than `segment` is dropped; raises if the record is shorter than one.
    """
    a = _series(acc, "acc")
    fs = _positive(fs, "fs")
    n = int(round(_positive(segment, "segment") * fs))
    if n < 2 or a.size < n:
        raise VtcdError(f"segment of {segment:g} s needs {n} samples, the record has {a.size}")
    return np.array([sperling_index(a[i:i + n], fs, direction, band)
                     for i in range(0, a.size - n + 1, n)])


def ride_grade(w: float, vehicle: str = "passenger") -> str:
    """GB 5599 grade of a ride index: excellent / good / acceptable / not acceptable."""
    try:
        grades = RIDE_GRADES[vehicle]
    except KeyError:
        raise VtcdError(f"vehicle {vehicle!r}: use one of {', '.join(RIDE_GRADES)}") from None
    if not math.isfinite(w):
        return "undefined"
    for limit, name in grades:
        if w < limit or (name == "acceptable" and w <= limit):
            return name
    return "not acceptable"


def sperling_perception(w: float) -> str:
    """Sperling's verbal perception for W (nearest scale value at or below W)."""
    label = "imperceptible" if w < SPERLING_PERCEPTION[0][0] else SPERLING_PERCEPTION[0][1]
    for value, text in SPERLING_PERCEPTION:
        if w >= value:
            label = text
    return label


# --- running safety ------------------------------------------------------------------------

def derailment_coefficient(Q, P, *, absolute: bool = True, window: float | None = None,
                           fs: float | None = None, axis: int = 0):
    """Derailment coefficient Q/P of each wheel (lateral over vertical wheel-rail force).

    P must be the vertical wheel load, positive in compression. Where P <= 0 (the wheel has
    lifted off) Q/P is undefined and the result is NaN: count lift-off separately (the
    unloading rate is then >= 1). With ``absolute=True`` (default) |Q| is used, since the sign
    of Q in the track frame (y right) depends on the side; with ``absolute=False`` pass Q
    oriented positive towards that wheel's flange-climbing side (the field side).

    ``window`` (s, needs ``fs``): centred running mean of Q/P along ``axis`` over that duration
    (partial windows at the ends); a window containing lift-off is NaN. EN 14363 uses a 2 m
    sliding mean, i.e. ``window = 2 / speed``. DataArray inputs give a DataArray like P.
    """
    q = np.asarray(Q, dtype=float)
    p = np.asarray(P, dtype=float)
    q = np.abs(q) if absolute else q
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(p > 0, q / np.where(p > 0, p, 1.0), np.nan)
    if window is not None:
        if fs is None:
            raise VtcdError("derailment_coefficient: window (s) needs the sampling rate fs (Hz)")
        n = max(1, int(round(_positive(window, "window") * _positive(fs, "fs"))))
        ratio = _running_mean(ratio, n, axis)
    return _like(ratio, P if _is_dataarray(P) else Q)


def wheel_unloading_rate(P, P_static, *, invalid: str = "raise"):
    """Wheel unloading rate Delta P / P_bar = (P_static - P) / P_static (GB 5599 轮重减载率).

    ``P_static`` is the static wheel load of that wheel (broadcast against P), or, as GB 5599
    defines P_bar, the mean static load of the two wheels of the wheelset: pass whichever
    applies. 0 = static, 1 = lift-off, > 1 = P < 0 (not physical for a contact force).
    Negative values mean the wheel is loaded above its static load. A static load that is not
    positive raises, or with ``invalid="nan"`` gives NaN there (a diverged record).
    """
    p = np.asarray(P, dtype=float)
    p0 = np.asarray(P_static, dtype=float)
    bad = ~(p0 > 0)
    if np.any(bad) and invalid != "nan":
        raise VtcdError("wheel_unloading_rate: the static wheel load must be > 0 N")
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.where(bad, np.nan, (p0 - p) / np.where(bad, 1.0, p0))
    return _like(rate, P)


def wheelset_unloading_rate(P_left, P_right):
    """Instantaneous unloading rate of a wheelset, |P_l - P_r| / (P_l + P_r).

    This is (P_bar - P_min) / P_bar with P_bar the current mean of the two wheel loads, the
    form used when the static loads are not known (equals the per-wheel rate for a wheelset
    whose total load stays at its static value). NaN where P_l + P_r <= 0.
    """
    pl = np.asarray(P_left, dtype=float)
    pr = np.asarray(P_right, dtype=float)
    s = pl + pr
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(s > 0, np.abs(pl - pr) / np.where(s > 0, s, 1.0), np.nan)
    return _like(out, P_left)


def wheelset_lateral_force(Q_left, Q_right):
    """Wheelset (axle, track-shifting) lateral force H = Q_right - Q_left (N).

    Q_left and Q_right are the lateral forces on the two rails, each positive towards its own
    field side (vtcd's ``wheel_rail_force_y``): the left rail's field side is -y, so H is the
    net lateral force of the wheelset on the track in the track frame, positive to the right.
    Compare |H| with :func:`prudhomme_limit`.
    """
    if _is_dataarray(Q_left) and _is_dataarray(Q_right):
        return _drop_scalar_coords(Q_right) - _drop_scalar_coords(Q_left)
    return np.asarray(Q_right, dtype=float) - np.asarray(Q_left, dtype=float)


def prudhomme_limit(P0, alpha: float = 1.0):
    """Prud'homme limit H_lim = alpha (10 kN + P0 / 3) in N, P0 the static axle load in N.

    alpha = 1 for passenger vehicles and locomotives, 0.85 for freight wagons (UIC 518 /
    EN 14363). Example: P0 = 170 kN gives 66.7 kN.
    """
    p0 = np.asarray(P0, dtype=float)
    if np.any(~(p0 > 0)):
        raise VtcdError("prudhomme_limit: the static axle load P0 must be > 0 N")
    out = alpha * (PRUDHOMME_CONSTANT_N + p0 / 3.0)
    return float(out) if out.ndim == 0 else out


# --- summary of a result Dataset -------------------------------------------------------------

# the recorded variables the summary reads (names and sign conventions: vtcd.coupled.variables)
FORCE_Z = VARIABLES["wheel_rail_force_z"].name
FORCE_Y = VARIABLES["wheel_rail_force_y"].name
ACC_VARIABLES = {VARIABLES["carbody_acceleration_z"].name: "vertical",
                 VARIABLES["carbody_acceleration_y"].name: "lateral"}


def summary_table(ds, *, static_wheel_load=None, vehicle: str = "passenger",
                  band: tuple[float, float] = (0.5, 40.0)) -> dict[str, dict]:
    """Indices of a result Dataset as {key: {value, units, description, limit, source, ...}}.

    Uses ``wheel_rail_force_z`` / ``wheel_rail_force_y`` (dims ``time, wheelset, side``, N;
    Q positive towards each rail's field side, see the module notes;
    other dims are included in the maxima) and ``carbody_acceleration_z`` / ``_y`` (dims
    ``time`` or ``time, position``, m/s^2); absent variables are skipped. Values are SI.

    The static wheel load for the unloading rate comes from ``static_wheel_load`` (N, scalar
    or broadcastable to (wheelset, side) / a DataArray), else from a Dataset variable or
    attribute ``static_wheel_load``, else it is estimated as the time mean of each wheel's
    vertical force (reported in the entry's ``basis``).
    """
    ride_grade(0.0, vehicle)  # validates `vehicle`
    out: dict[str, dict] = {}
    fz = ds[FORCE_Z] if FORCE_Z in ds else None
    fy = ds[FORCE_Y] if FORCE_Y in ds else None
    for da in (fz, fy):
        if da is not None:
            _require_dims(da, ("time", "side"))
    if fz is not None:
        if float(fz.mean()) <= 0:
            raise VtcdError(f"{FORCE_Z}: its mean is <= 0; expected wheel loads positive in "
                            "compression (z down)")
        out["max_wheel_rail_force_z"] = _max_entry(
            abs(fz), "N", "max |vertical wheel-rail force| P")
        out["lift_off_samples"] = {
            "value": int((fz <= 0).sum()), "units": "1",
            "description": "samples with P <= 0 (lift-off)", "limit": None, "source": None}
    if fy is not None:
        out["max_wheel_rail_force_y"] = _max_entry(
            abs(fy), "N", "max |lateral wheel-rail force| Q")
    if fz is not None and fy is not None:
        fz_a, fy_a = _aligned(fz, fy)
        qp = derailment_coefficient(fy_a, fz_a)
        out["max_derailment_coefficient"] = _max_entry(
            qp, "1", "max derailment coefficient |Q|/P", DERAILMENT_COEFFICIENT_LIMIT,
            SOURCES["derailment"])
    p0_wheel = None
    if fz is not None:
        p_static, basis = _static_load(ds, fz, static_wheel_load)
        p0_wheel = _broadcast_static(p_static, fz)
        if not bool((p0_wheel > 0).all()):
            raise VtcdError("static wheel load must be > 0 N for every wheel")
        rate = (p0_wheel - fz) / p0_wheel
        out["max_unloading_rate"] = _max_entry(
            rate, "1", "max wheel unloading rate (P_static - P)/P_static",
            UNLOADING_RATE_LIMIT, SOURCES["unloading"]) | {"basis": basis}
    if fy is not None and fy.sizes["side"] == 2:
        h = wheelset_lateral_force(fy.isel(side=0), fy.isel(side=1))
        entry = _max_entry(abs(h), "N", "max |wheelset lateral force| H = Q_right - Q_left")
        if p0_wheel is not None and p0_wheel.sizes["side"] == 2:
            h_lim = PRUDHOMME_CONSTANT_N + p0_wheel.sum("side") / 3.0
            worst = _max_entry(abs(h) / h_lim, "1", "")
            entry["limit"] = _pick(h_lim, worst["where"])
            entry["utilisation"] = worst["value"]
            entry["where_utilisation"] = worst["where"]
            entry["source"] = SOURCES["prudhomme"]
        out["max_wheelset_lateral_force"] = entry
    for name, direction in ACC_VARIABLES.items():
        if name not in ds:
            continue
        da = ds[name]
        _require_dims(da, ("time",))
        fs = sampling_rate(da)
        for label, series in _series_by_label(da):
            w = sperling_or_nan(series, fs, direction, band)  # NaN: grade "undefined"
            key = f"sperling_{direction}" + (f"[{label}]" if label else "")
            out[key] = {"value": w, "units": "1",
                        "description": f"Sperling ride index W, {direction} ({name})",
                        "limit": RIDE_GRADES[vehicle][-1][0], "source": SOURCES["sperling"],
                        "grade": ride_grade(w, vehicle)}
    return out


def summary_rich_table(summary: Mapping[str, Mapping] | object, title: str = "vtcd indices"):
    """A rich Table of :func:`summary_table` (forces shown in kN); accepts the dict or a Dataset."""
    from rich.table import Table

    if not isinstance(summary, Mapping):
        summary = summary_table(summary)
    table = Table(title=title)
    for col, justify in (("index", "left"), ("value", "right"), ("units", "left"),
                         ("limit", "right"), ("where / grade", "left")):
        table.add_column(col, justify=justify)
    for key, e in summary.items():
        scale, units = (1e-3, "kN") if e["units"] == "N" else (1.0, e["units"])
        value = e["value"]
        text = "nan" if isinstance(value, float) and math.isnan(value) else f"{value * scale:.4g}"
        limit = "" if e.get("limit") is None else f"{e['limit'] * scale:.4g}"
        where = ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}"
                          for k, v in (e.get("where") or {}).items())
        name, _, label = key.partition("[")  # "sperling_vertical[position=...]"
        note = e.get("grade") or where
        if label:
            note = f"{note} ({label.rstrip(']')})"
        table.add_row(name, text, units, limit, note)
    return table


def sampling_rate(da) -> float:
    """Sampling rate (Hz) from a DataArray's uniform ``time`` coordinate (s)."""
    if "time" not in da.coords:
        raise VtcdError(f"{da.name}: no time coordinate to get the sampling rate from")
    t = _seconds(da["time"].values)
    if t.size < 2:
        raise VtcdError(f"{da.name}: needs at least 2 time samples")
    dt = np.diff(t)
    if not np.all(dt > 0) or np.ptp(dt) > 1e-6 * dt.mean():
        raise VtcdError(f"{da.name}: the time coordinate is not uniformly spaced")
    return 1.0 / float(dt.mean())


# --- helpers -------------------------------------------------------------------------------

def _correction(direction):
    try:
        return FREQUENCY_CORRECTION[direction]
    except KeyError:
        raise VtcdError(f"direction {direction!r}: use 'vertical' or 'lateral'") from None


def _series(x, name):
    a = np.asarray(x, dtype=float)
    if a.ndim != 1 or a.size < 2:
        raise VtcdError(f"{name}: expected a 1-D time history of at least 2 samples, "
                        f"got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise VtcdError(f"{name}: contains NaN or inf")
    return a


def _positive(v, name):
    v = float(v)
    if not (v > 0 and math.isfinite(v)):
        raise VtcdError(f"{name} must be a positive number, got {v!r}")
    return v


def _band(band, fs):
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError):
        raise VtcdError(f"band {band!r}: give (low, high) in Hz") from None
    if not (0 < lo < hi):
        raise VtcdError(f"band {band!r}: need 0 < low < high (Hz)")
    nyq = 0.5 * float(fs)
    if lo >= nyq:
        raise VtcdError(f"band low edge {lo:g} Hz is at or above the Nyquist frequency "
                        f"{nyq:g} Hz")
    return lo, min(hi, nyq)


def _running_mean(x, n, axis):
    if n <= 1:
        return x
    x = np.moveaxis(x, axis, 0)
    c = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])
    idx = np.arange(x.shape[0])
    lo = np.clip(idx - n // 2, 0, x.shape[0])
    hi = np.clip(idx - n // 2 + n, 0, x.shape[0])
    shape = (-1,) + (1,) * (x.ndim - 1)
    out = (c[hi] - c[lo]) / (hi - lo).reshape(shape)
    return np.moveaxis(out, 0, axis)


def _is_dataarray(x):
    return type(x).__name__ == "DataArray" and hasattr(x, "dims")


def _like(values, template):
    if _is_dataarray(template):
        return template.copy(data=np.asarray(values))
    return values


def _drop_scalar_coords(da):
    return da.drop_vars([c for c in da.coords if da[c].ndim == 0])


def _require_dims(da, dims):
    missing = [d for d in dims if d not in da.dims]
    if missing:
        raise VtcdError(f"{da.name}: missing dimension(s) {', '.join(missing)} "
                        f"(has {', '.join(map(str, da.dims)) or 'none'})")


def _aligned(a, b):
    import xarray as xr

    a, b = xr.align(a, b, join="exact") if set(a.dims) == set(b.dims) else xr.broadcast(a, b)
    return a, b.transpose(*a.dims)


def _max_entry(da, units, description, limit=None, source=None):
    values = np.asarray(da, dtype=float)
    entry = {"value": float("nan"), "units": units, "description": description,
             "limit": limit, "source": source, "where": {}}
    if values.size == 0 or np.all(np.isnan(values)):
        return entry
    flat = int(np.nanargmax(values))
    entry["value"] = float(values.flat[flat])
    where = {}
    for dim, i in zip(da.dims, np.unravel_index(flat, values.shape)):
        coord = da[dim].values[i] if dim in da.coords else i
        where[dim] = _plain(coord)
    entry["where"] = where
    return entry


def _pick(da, where):
    """Value of `da` at the location `where` ({dim: coordinate value, or index if no coord})."""
    sel = {d: where[d] for d in da.dims if d in where and d in da.coords}
    isel = {d: where[d] for d in da.dims if d in where and d not in da.coords}
    out = da.isel(isel).sel(sel)
    return float(out) if out.size == 1 else float(out.max())


def _plain(v):
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, bytes):
        v = v.decode()
    return v


def _static_load(ds, fz, given):
    if given is not None:
        return given, "given"
    if "static_wheel_load" in ds:
        return ds["static_wheel_load"], "dataset variable static_wheel_load"
    if "static_wheel_load" in ds.attrs:
        return float(ds.attrs["static_wheel_load"]), "dataset attribute static_wheel_load"
    return fz.mean("time"), "time mean of each wheel's vertical force (estimate)"


def _broadcast_static(p_static, fz):
    import xarray as xr

    template = fz.isel(time=0, drop=True)
    if _is_dataarray(p_static):
        return xr.broadcast(p_static, template)[0]
    return template.copy(data=np.broadcast_to(np.asarray(p_static, float), template.shape))


def _series_by_label(da):
    other = [d for d in da.dims if d != "time"]
    if not other:
        yield "", np.asarray(da.values, dtype=float)
        return
    stacked = da.transpose("time", *other).values.reshape(da.sizes["time"], -1)
    for k, idx in enumerate(np.ndindex(*[da.sizes[d] for d in other])):
        parts = []
        for dim, i in zip(other, idx):
            coord = _plain(da[dim].values[i]) if dim in da.coords else i
            parts.append(f"{dim}={coord}")
        yield ", ".join(parts), stacked[:, k]


def _seconds(t):
    t = np.asarray(t)
    if np.issubdtype(t.dtype, np.datetime64) or np.issubdtype(t.dtype, np.timedelta64):
        return (t - t[0]) / np.timedelta64(1, "s")
    return t.astype(float)
