"""The irregularity of a line (:class:`Irregularity`) and its synthesis from a spectrum."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vtcd.errors import VtcdError
from vtcd.irregularity.grid import on_grid
from vtcd.irregularity.spectra import (
    COMPONENTS,
    DEFAULT_WAVELENGTH_MAX,
    DEFAULT_WAVELENGTH_MIN,
    Spectrum,
    _band,
    _check_component,
    get_spectrum,
)

SIDES = ("left", "right")
RAIL_COLUMNS = ("z_left", "z_right", "y_left", "y_right")
QUANTITIES = COMPONENTS + RAIL_COLUMNS
DEFAULT_DX = 0.1  # m
MAX_POINTS = 20_000_000  # grid points of one profile (memory: 4 components and the FFT)


# --------------------------------------------------------------------------------------------
# The irregularity of a line
# --------------------------------------------------------------------------------------------


def _side_index(side) -> int:
    if side in (0, 1):
        return int(side)
    if side in SIDES:
        return SIDES.index(side)
    raise VtcdError(f"side {side!r} is not valid; use 'left' (0) or 'right' (1)")


@dataclass(frozen=True, eq=False)
class Irregularity:
    """The four irregularities (m) of a line sampled on a uniform grid ``x`` (m).

    Per-rail values: ``z(side)`` / ``y(side)`` (see the module docstring for signs), or all at
    once from :meth:`rails`. :meth:`interp` interpolates (cubic, continuous slope) at any x
    inside the grid; :meth:`on_rails` gives the per-rail table that the coupled equations read.
    ``attrs`` holds provenance (spectrum, seed, band, file).
    """

    x: np.ndarray
    vertical: np.ndarray
    alignment: np.ndarray
    cross_level: np.ndarray
    gauge: np.ndarray
    attrs: dict = field(default_factory=dict)

    def __post_init__(self):
        x = np.array(self.x, dtype=float)
        if x.ndim != 1 or x.size < 2:
            raise VtcdError("an irregularity needs at least two x positions")
        d = np.diff(x)
        dx = (x[-1] - x[0]) / (x.size - 1)
        if not (np.all(np.isfinite(x)) and dx > 0 and np.all(np.abs(d - dx) <= 1e-6 * dx)):
            raise VtcdError("irregularity x must be finite, increasing and uniformly spaced "
                            "(read_csv resamples a non-uniform file)")
        x.setflags(write=False)
        object.__setattr__(self, "x", x)
        for name in COMPONENTS:
            v = np.array(getattr(self, name), dtype=float)
            if v.shape != x.shape:
                raise VtcdError(f"irregularity {name} has shape {v.shape}, x has {x.shape}")
            if not np.all(np.isfinite(v)):
                raise VtcdError(f"irregularity {name} has NaN or infinite values")
            v.setflags(write=False)
            object.__setattr__(self, name, v)
        object.__setattr__(self, "attrs", dict(self.attrs))

    # --- grid ---------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return int(self.x.size)

    @property
    def x0(self) -> float:
        return float(self.x[0])

    @property
    def dx(self) -> float:
        return float((self.x[-1] - self.x[0]) / (self.x.size - 1))

    @property
    def length(self) -> float:
        return float(self.x[-1] - self.x[0])

    # --- values -------------------------------------------------------------------------
    def component(self, name: str) -> np.ndarray:
        return getattr(self, _check_component(name))

    def components(self) -> dict[str, np.ndarray]:
        return {c: getattr(self, c) for c in COMPONENTS}

    def z(self, side) -> np.ndarray:
        """Vertical irregularity of one rail (m, positive down): v -/+ c/2 for left/right."""
        s = -0.5 if _side_index(side) == 0 else 0.5
        return self.vertical + s * self.cross_level

    def y(self, side) -> np.ndarray:
        """Lateral irregularity of one rail (m, positive right): a -/+ g/2 for left/right."""
        s = -0.5 if _side_index(side) == 0 else 0.5
        return self.alignment + s * self.gauge

    def rails(self) -> tuple[np.ndarray, np.ndarray]:
        """(z, y), each of shape (2, n): row 0 left rail, row 1 right rail (m)."""
        return (np.stack([self.z(0), self.z(1)]), np.stack([self.y(0), self.y(1)]))

    def values(self, quantity: str) -> np.ndarray:
        """A component by name, or a per-rail column ``z_left``, ``z_right``, ``y_left``,
        ``y_right``."""
        if quantity in COMPONENTS:
            return getattr(self, quantity)
        if quantity in RAIL_COLUMNS:
            axis, side = quantity.split("_")
            return (self.z if axis == "z" else self.y)(side)
        raise VtcdError(f"irregularity quantity {quantity!r} is not known; use one of "
                        f"{', '.join(QUANTITIES)}")

    def interp(self, x, quantity: str = "vertical", derivative: bool = False) -> np.ndarray:
        """A quantity (see :meth:`values`) at positions x (m), or, with ``derivative=True``,
        its slope d/dx (multiply by the speed for a rate): the cubic interpolant with a
        continuous slope that the coupled equations read (:mod:`vtcd.irregularity.grid`).
        x must lie on the grid's span."""
        xq = np.asarray(x, dtype=float)
        lo, hi = self.x0, float(self.x[-1])
        tol = 1e-9 * max(1.0, abs(lo), abs(hi))
        if xq.size and (np.nanmin(xq) < lo - tol or np.nanmax(xq) > hi + tol
                        or not np.all(np.isfinite(xq))):
            raise VtcdError(f"irregularity asked at x outside [{lo:g}, {hi:g}] m (or not finite);"
                            " synthesise or read a longer line")
        value, slope = on_grid(self.values(quantity), lo, self.dx, xq)
        return slope if derivative else value

    def on_rails(self, shift: float = 0.0):
        """The per-rail form the coupled equations read (:class:`vtcd.coupled.system.RailIrregularity`,
        rows left and right rail), with x moved by `shift` m (user line coordinates ->
        the simulation's internal ones)."""
        from vtcd.coupled.system import RailIrregularity

        z, y = self.rails()
        return RailIrregularity(self.x0 + float(shift), self.dx, np.ascontiguousarray(z),
                                np.ascontiguousarray(y))

    def rms(self) -> dict[str, float]:
        """Root-mean-square value (m) of each component over the line (mean not removed)."""
        return {c: float(np.sqrt(np.mean(getattr(self, c) ** 2))) for c in COMPONENTS}

    def psd(self, component: str, nperseg: int | None = None):
        """Welch estimate (f in 1/m, S in m^2/(1/m), one-sided) of a component."""
        return welch_psd(self.component(component), self.dx, nperseg)

    # --- constructors and files --------------------------------------------------------
    @classmethod
    def none(cls, length: float, dx: float = DEFAULT_DX, x0: float = 0.0) -> Irregularity:
        """A smooth (zero) track of the given length (m)."""
        x = _grid(length, dx, x0)
        z = np.zeros_like(x)
        return cls(x, z, z, z, z, attrs={"source": "none"})

    @classmethod
    def from_csv(cls, path, units: str | None = None, dx: float | None = None) -> Irregularity:
        """Read a measured (or written) profile: see :func:`read_csv`."""
        from vtcd.irregularity.files import read_csv

        return read_csv(path, units=units, dx=dx)

    def to_csv(self, path) -> Path:
        """Write x, the four components and the per-rail values (m): see :func:`write_csv`."""
        from vtcd.irregularity.files import write_csv

        return write_csv(self, path)


def _grid(length: float, dx: float, x0: float = 0.0) -> np.ndarray:
    length, dx = float(length), float(dx)
    if not (math.isfinite(length) and length > 0):
        raise VtcdError(f"line length = {length:g} m; give a positive length")
    if not (math.isfinite(dx) and 0 < dx <= length):
        raise VtcdError(f"irregularity spacing dx = {dx:g} m; give 0 < dx <= length "
                        f"({length:g} m)")
    n = int(math.ceil(length / dx - 1e-9)) + 1
    if n > MAX_POINTS:
        raise VtcdError(f"a {length:g} m line at dx = {dx:g} m needs {n:.3g} points; at most "
                        f"{MAX_POINTS:.0e}: use a shorter line or a coarser dx")
    return float(x0) + dx * np.arange(n)


# --------------------------------------------------------------------------------------------
# Synthesis
# --------------------------------------------------------------------------------------------


def synthesize(spectrum: str | Spectrum = "tbt3352", length: float = 1000.0,
               dx: float = DEFAULT_DX, wavelength_min: float = DEFAULT_WAVELENGTH_MIN,
               wavelength_max: float = DEFAULT_WAVELENGTH_MAX, seed: int = 1,
               x0: float = 0.0) -> Irregularity:
    """Synthesise the four irregularities of a line from a spectrum, reproducibly.

    The grid is x0 + i dx, i = 0..n-1, covering ``length`` (rounded up to whole dx). The
    harmonics are k/P with period P = n dx, or longer (P >= 2 wavelength_max) when the line is
    short; harmonic k carries the exact integral of S over [k - 1/2, k + 1/2]/P within the band,
    with a phase uniform on [0, 2 pi) from ``numpy.random.default_rng(seed)`` (drawn in the
    order vertical, alignment, cross-level, gauge). The phases depend only on the seed and the
    frequency grid (length, dx, band), so two spectra synthesised with the same seed are paired
    realisations with the same phases. ``attrs['variance_target']`` is the band
    integral of S and ``attrs['variance_synthesised']`` the sum of the harmonic variances, which
    equals the target unless the band reaches the Nyquist frequency 1/(2 dx). Requires
    dx <= wavelength_min / 2 (dx <= wavelength_min / 8 keeps the cubic interpolation that the
    coupled equations read, :mod:`vtcd.irregularity.grid`, within about 1 % of the shortest
    waves' amplitude, and their slope within 10 %).
    """
    spec = get_spectrum(spectrum)
    f1, f2 = _band(wavelength_min, wavelength_max)
    x = _grid(length, dx, x0)
    if wavelength_min < 2 * dx * (1 - 1e-12):
        raise VtcdError(f"dx = {dx:g} m cannot represent wavelength_min = {wavelength_min:g} m; "
                        f"give dx <= wavelength_min/2 = {wavelength_min / 2:g} m "
                        f"(wavelength_min/8 recommended)")
    try:
        seed = int(seed)
    except (TypeError, ValueError):
        raise VtcdError(f"seed {seed!r} is not an integer") from None
    if seed < 0:
        raise VtcdError(f"seed = {seed}; give a non-negative integer")
    n = x.size
    n_fft = max(n, int(math.ceil(2 * wavelength_max / dx)))
    period = n_fft * dx
    k = np.arange(1, (n_fft - 1) // 2 + 1)  # no DC; no (real-only) Nyquist term
    lo = np.clip((k - 0.5) / period, f1, f2)
    hi = np.clip((k + 0.5) / period, f1, f2)
    rng = np.random.default_rng(seed)
    phases = rng.uniform(0.0, 2 * np.pi, size=(len(COMPONENTS), k.size))
    out, target, synth = {}, {}, {}
    for j, c in enumerate(COMPONENTS):
        power = np.where(hi > lo, spec.integral(c, lo, hi), 0.0)  # m^2 per harmonic
        amp = np.sqrt(2.0 * power)
        coef = np.zeros(n_fft // 2 + 1, dtype=complex)
        coef[k] = 0.5 * n_fft * amp * np.exp(1j * phases[j])
        out[c] = np.fft.irfft(coef, n=n_fft)[:n]
        target[c] = float(spec.integral(c, f1, f2))
        synth[c] = float(power.sum())
    attrs = {
        "source": "synthesised", "spectrum": spec.name, "spectrum_title": spec.title,
        "seed": seed, "wavelength_min": float(wavelength_min),
        "wavelength_max": float(wavelength_max), "period": period,
        "variance_target": target, "variance_synthesised": synth,
    }
    return Irregularity(x, out["vertical"], out["alignment"], out["cross_level"], out["gauge"],
                        attrs=attrs)


def welch_psd(values, dx: float, nperseg: int | None = None):
    """One-sided Welch PSD of a profile sampled every dx (m): (f in 1/m, S in m^2/(1/m)).

    Hann window, 50 % overlap, mean removed per segment. Default segment: the largest power of
    two not above n/4 (at least 256 points, at most n)."""
    from scipy.signal import welch

    v = np.asarray(values, dtype=float)
    n = v.size
    if nperseg is None:
        nperseg = max(256, 2 ** int(math.floor(math.log2(max(n / 4, 1)))))
    nperseg = int(min(nperseg, n))
    return welch(v, fs=1.0 / dx, nperseg=nperseg, detrend="constant", scaling="density")
