"""Track irregularities: spectra, synthesis with a seed, measured profiles from CSV files.

Four irregularities of the track centreline are used (the usual track-geometry quantities):

* ``vertical`` (v): vertical profile, the mean vertical deviation of the two rail tops;
* ``alignment`` (a): lateral deviation of the track centreline (mean of the two rails);
* ``cross_level`` (c): height difference between the two rail tops;
* ``gauge`` (g): deviation of the track gauge from its nominal value (positive = wider).

Axes and signs are those of the track model (`vtcd.track.elements`): x along the track, y lateral
positive to the right (looking in the running direction), z vertical positive **downwards**. A
vertical irregularity is the downward deviation of the rail top, a lateral one the deviation to
the right. Cross-level is positive when the left rail is higher (``c = z_right - z_left``), so
the per-rail irregularities are::

    z_left  = v - c/2        y_left  = a - g/2
    z_right = v + c/2        y_right = a + g/2

i.e. v and a are the means of the two rails and c and g their differences, the centreline/rail
relations used for track-irregularity spectra (e.g. "Method of equivalency transform for power
spectrum density of track irregularity on central line from on left/right rail", Journal of
Traffic and Transportation Engineering, 2002, transport.chd.edu.cn/article/id/200203006; Zhai,
*Vehicle-Track Coupled Dynamics*, Springer 2020, ch. 3). A widening gauge moves the left rail to -y and the right rail to +y.

Spectra are one-sided PSDs S(f) in m^2/(1/m) of the spatial frequency f = 1/wavelength (1/m):
the variance of an irregularity over a waveband is the integral of S(f) df over that band, and
``scipy.signal.welch(..., fs=1/dx)`` estimates the same quantity. Built-in spectra
(:data:`SPECTRA`): ``tbt3352`` (TB/T 3352-2014, China, ballastless high-speed track),
``german-low`` and ``german-high`` (German high-speed spectra, low and high interference).

Synthesis (:func:`synthesize`) is the spectral-representation (random-phase harmonic) method
evaluated with an inverse FFT: harmonics at f_k = k/P on a period P >= the line length, each with
the variance of the target spectrum integrated exactly over its frequency bin [f_k -/+ 1/(2P)]
clipped to the band [1/wavelength_max, 1/wavelength_min], and a phase drawn from
``numpy.random.default_rng(seed)``. Over a whole period (which is the synthesised line unless the
line is shorter than two of the longest waves) the variance of the profile equals the integral
of S over the band to rounding. The four irregularities are drawn independently (the spectra give
no cross-spectra). The same seed, spectrum, band, length and dx give the identical profile.

Measured profiles (:func:`read_csv`): see its docstring for the file format. Everything inside
is SI (m); a file may hold millimetres if it says so (``# units: mm``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vtcd.errors import VtcdError

COMPONENTS = ("vertical", "alignment", "cross_level", "gauge")
SIDES = ("left", "right")
RAIL_COLUMNS = ("z_left", "z_right", "y_left", "y_right")
QUANTITIES = COMPONENTS + RAIL_COLUMNS
#: A measured value above this (m) is refused: in a file declared in metres it is taken for
#: millimetres, in one declared in millimetres for a spike.
MM_SUSPECT_LIMIT = 0.05
DEFAULT_DX = 0.1  # m
DEFAULT_WAVELENGTH_MIN = 1.0  # m  (DESIGN.md section 6)
DEFAULT_WAVELENGTH_MAX = 120.0  # m

__all__ = [
    "COMPONENTS", "SIDES", "RAIL_COLUMNS", "QUANTITIES", "MM_SUSPECT_LIMIT",
    "Spectrum", "PowerLawSpectrum", "GermanSpectrum", "SPECTRA", "get_spectrum",
    "TBT3352", "GERMAN_LOW", "GERMAN_HIGH",
    "Irregularity", "synthesize", "read_csv", "write_csv", "welch_psd", "from_config",
    "uniform_interp",
]


# --------------------------------------------------------------------------------------------
# Spectra
# --------------------------------------------------------------------------------------------


def _check_component(component: str) -> str:
    if component not in COMPONENTS:
        raise VtcdError(f"irregularity {component!r} is not known; use one of "
                        f"{', '.join(COMPONENTS)}")
    return component


class Spectrum:
    """A one-sided PSD S(f) (m^2/(1/m)) of each of the four irregularities."""

    def psd(self, component: str, f) -> np.ndarray:
        """S(f) in m^2/(1/m) at spatial frequencies f (1/m), f > 0."""
        raise NotImplementedError

    def integral(self, component: str, f1, f2) -> np.ndarray:
        """The integral of S(f) df from f1 to f2 (vectorised; 0 where f2 <= f1), in m^2."""
        raise NotImplementedError

    def variance(self, component: str, wavelength_min: float = DEFAULT_WAVELENGTH_MIN,
                 wavelength_max: float = DEFAULT_WAVELENGTH_MAX) -> float:
        """Variance (m^2) of the irregularity over the waveband [wavelength_min, wavelength_max]."""
        f1, f2 = _band(wavelength_min, wavelength_max)
        return float(self.integral(component, f1, f2))

    def rms(self, component: str, wavelength_min: float = DEFAULT_WAVELENGTH_MIN,
            wavelength_max: float = DEFAULT_WAVELENGTH_MAX) -> float:
        """Root-mean-square value (m) over the waveband."""
        return math.sqrt(self.variance(component, wavelength_min, wavelength_max))


@dataclass(frozen=True)
class PowerLawSpectrum(Spectrum):
    """Piecewise power law S(f) = A_j / f**k_j on bands separated by breakpoints (SI).

    ``breakpoints[c]`` are the inner breakpoints of component c (1/m, increasing); segment j
    covers [breakpoints[j-1], breakpoints[j]) with the first and last segments open-ended, so
    the end segments extend (extrapolate) beyond ``valid_band``, the band the fit was made for.
    ``coefficients[c][j]`` is A_j in m^2/(1/m) * (1/m)^k_j, ``exponents[c][j]`` is k_j.
    """

    name: str
    title: str
    breakpoints: Mapping[str, tuple[float, ...]]
    coefficients: Mapping[str, tuple[float, ...]]
    exponents: Mapping[str, tuple[float, ...]]
    valid_band: tuple[float, float]  # (f_min, f_max) in 1/m of the published fit

    def __post_init__(self):
        for c in COMPONENTS:
            bp, a, k = self.breakpoints[c], self.coefficients[c], self.exponents[c]
            if not (len(a) == len(k) == len(bp) + 1) or any(np.diff(bp) <= 0):
                raise VtcdError(f"spectrum {self.name}: inconsistent table for {c}")

    def segments(self, component: str):
        """(f_lo, f_hi, A, k) for each segment; f_lo of the first is 0, f_hi of the last inf."""
        c = _check_component(component)
        edges = (0.0, *self.breakpoints[c], math.inf)
        return [(edges[j], edges[j + 1], self.coefficients[c][j], self.exponents[c][j])
                for j in range(len(self.coefficients[c]))]

    def psd(self, component: str, f) -> np.ndarray:
        f = np.asarray(f, dtype=float)
        out = np.full(f.shape, np.nan)
        for lo, hi, a, k in self.segments(component):
            m = (f >= lo) & (f < hi) & (f > 0)
            out[m] = a / f[m] ** k
        return out

    def integral(self, component: str, f1, f2) -> np.ndarray:
        f1, f2 = np.broadcast_arrays(np.asarray(f1, float), np.asarray(f2, float))
        total = np.zeros(f1.shape)
        for lo, hi, a, k in self.segments(component):
            u = np.clip(f1, lo, hi)
            w = np.clip(f2, lo, hi)
            m = w > u
            if not m.any():
                continue
            if np.any(u[m] <= 0):
                raise VtcdError(f"spectrum {self.name}: the integral of a power law from f = 0 "
                                "diverges; give a finite longest wavelength")
            if abs(k - 1.0) < 1e-12:
                total[m] += a * np.log(w[m] / u[m])
            else:
                total[m] += a * (w[m] ** (1 - k) - u[m] ** (1 - k)) / (1 - k)
        return total


@dataclass(frozen=True)
class GermanSpectrum(Spectrum):
    """German high-speed track spectra (rational PSDs of the angular spatial frequency Omega).

    Published form, Omega in rad/m, A in m*rad, S in m^2/(rad/m)::

        S_v(O) = A_v Oc^2 / ((O^2 + Or^2)(O^2 + Oc^2))                       vertical profile
        S_a(O) = A_a Oc^2 / ((O^2 + Or^2)(O^2 + Oc^2))                       alignment
        S_c(O) = (A_v / b^2) Oc^2 O^2 / ((O^2 + Or^2)(O^2 + Oc^2)(O^2 + Os^2))   cross-level
        S_g(O) = A_g Oc^2 O^2 / ((O^2 + Or^2)(O^2 + Oc^2)(O^2 + Os^2))           gauge

    S_c is published in 1/(rad/m): it is the PSD of the cross-level *angle* phi = c / (2b), b
    being half the distance between the rails' rolling circles (0.75 m), so that b*phi, each
    rail's share of the height difference, has the PSD A_v Oc^2 O^2/(...), of the same form as
    the gauge. The height difference c = 2 b phi used here has S = (2b)^2 S_c.

    Convention: the spectra are read as one-sided in Omega >= 0 (variance = integral of S(O) dO
    from 0), as in Zhai (2020) and the vehicle-track literature that uses them. With
    Omega = 2 pi f, S(f) = 2 pi S(Omega) in m^2/(1/m), which :meth:`psd` returns. (Reading
    them as two-sided would double every variance.)
    """

    name: str
    title: str
    A_v: float  # m*rad
    A_a: float
    A_g: float
    omega_c: float  # rad/m
    omega_r: float
    omega_s: float
    b: float  # m, half the distance between the rolling circles

    def _poles(self, component):
        c = _check_component(component)
        if c in ("vertical", "alignment"):
            amp = self.A_v if c == "vertical" else self.A_a
            return amp * self.omega_c ** 2, False
        amp = self.A_v / self.b ** 2 * (2 * self.b) ** 2 if c == "cross_level" else self.A_g
        return amp * self.omega_c ** 2, True

    def psd_omega(self, component: str, omega) -> np.ndarray:
        """S(Omega) in m^2/(rad/m) (cross-level: of the height difference, see class doc)."""
        o2 = np.asarray(omega, dtype=float) ** 2
        amp, extra = self._poles(component)
        s = amp / ((o2 + self.omega_r ** 2) * (o2 + self.omega_c ** 2))
        if extra:
            s = s * o2 / (o2 + self.omega_s ** 2)
        return s

    def psd(self, component: str, f) -> np.ndarray:
        f = np.asarray(f, dtype=float)
        return 2 * np.pi * self.psd_omega(component, 2 * np.pi * f)

    def _antiderivative_omega(self, component, omega):
        """Exact primitive of S(Omega) by partial fractions in u = Omega^2:
        1/((u+r)(u+c)) = [1/(u+r) - 1/(u+c)]/(c-r);  u/prod(u+q_i) = sum_i C_i/(u+q_i) with
        C_i = -q_i / prod_{j!=i}(q_j - q_i); and int dO/(O^2+p^2) = atan(O/p)/p."""
        amp, extra = self._poles(component)
        p = [self.omega_r, self.omega_c] + ([self.omega_s] if extra else [])
        q = [pi ** 2 for pi in p]
        total = np.zeros(np.shape(omega))
        for i, (pi, qi) in enumerate(zip(p, q)):
            num = -qi if extra else 1.0
            den = np.prod([qj - qi for j, qj in enumerate(q) if j != i])
            total = total + num / den * np.arctan(omega / pi) / pi
        return amp * total

    def integral(self, component: str, f1, f2) -> np.ndarray:
        f1, f2 = np.broadcast_arrays(np.asarray(f1, float), np.asarray(f2, float))
        lo = np.maximum(f1, 0.0)
        hi = np.maximum(f2, lo)
        return (self._antiderivative_omega(component, 2 * np.pi * hi)
                - self._antiderivative_omega(component, 2 * np.pi * lo))


# TB/T 3352-2014 "PSD of ballastless track irregularities of high-speed railway" (China):
# S(f) = A / f^k, f in 1/m, S in mm^2/(1/m), fitted for wavelengths 2-200 m (f 0.005-0.5 1/m).
# Table of the standard (breakpoints are the spatial frequencies where the fit changes segment):
#   vertical profile : A = 1.0544e-5, 3.5588e-3, 1.9784e-2, 3.9488e-4
#                      k = 3.3891,    1.9271,    1.3643,    3.4516     breaks 0.0187, 0.0474, 0.1533
#   alignment        : A = 3.9513e-3, 1.1047e-2, 7.5633e-4
#                      k = 1.8670,    1.5354,    2.8171                breaks 0.0450, 0.1234
#   cross-level      : A = 3.6148e-3, 4.3685e-2, 4.5867e-3
#                      k = 1.7278,    1.0461,    2.0939                breaks 0.0258, 0.1163
#   gauge            : A = 5.4978e-2, 5.0701e-3, 1.8778e-4
#                      k = 0.8282,    1.9037,    4.5948                breaks 0.1090, 0.2938
# (as tabulated from the standard in the Chinese vehicle-track literature, e.g. Zhai (2020),
# ch. 3, and reproduced identically in independent open implementations). The fit is continuous
# at its breakpoints to within 0.4 %. Conversion to SI: 1 mm^2 = 1e-6 m^2, so A_SI = 1e-6 A.
_TBT_MM = {
    "vertical": ((0.0187, 0.0474, 0.1533), (1.0544e-5, 3.5588e-3, 1.9784e-2, 3.9488e-4),
                 (3.3891, 1.9271, 1.3643, 3.4516)),
    "alignment": ((0.0450, 0.1234), (3.9513e-3, 1.1047e-2, 7.5633e-4), (1.8670, 1.5354, 2.8171)),
    "cross_level": ((0.0258, 0.1163), (3.6148e-3, 4.3685e-2, 4.5867e-3),
                    (1.7278, 1.0461, 2.0939)),
    "gauge": ((0.1090, 0.2938), (5.4978e-2, 5.0701e-3, 1.8778e-4), (0.8282, 1.9037, 4.5948)),
}
_MM2 = 1e-6

TBT3352 = PowerLawSpectrum(
    name="tbt3352",
    title="TB/T 3352-2014 ballastless high-speed track (China)",
    breakpoints={c: v[0] for c, v in _TBT_MM.items()},
    coefficients={c: tuple(_MM2 * a for a in v[1]) for c, v in _TBT_MM.items()},
    exponents={c: v[2] for c, v in _TBT_MM.items()},
    valid_band=(1 / 200.0, 1 / 2.0),
)

# German high-speed spectra, low and high interference (Zhai, Vehicle-Track Coupled Dynamics,
# Springer 2020, ch. 3, table of German track-spectrum parameters; the same values appear in
# the open vehicle-track codes that use these spectra):
#                     Oc (rad/m)  Or (rad/m)  Os (rad/m)  A_a (m rad)  A_v (m rad)  A_g (m rad)
#   low interference  0.8246      0.0206      0.4380      2.119e-7     4.032e-7     0.532e-7
#   high interference 0.8246      0.0206      0.4380      6.125e-7     10.80e-7     1.032e-7
#   b = 0.75 m (half the distance between the left and right rolling circles)
GERMAN_LOW = GermanSpectrum(
    name="german-low", title="German high-speed spectrum, low interference",
    A_v=4.032e-7, A_a=2.119e-7, A_g=0.532e-7, omega_c=0.8246, omega_r=0.0206, omega_s=0.4380,
    b=0.75)
GERMAN_HIGH = GermanSpectrum(
    name="german-high", title="German high-speed spectrum, high interference",
    A_v=10.80e-7, A_a=6.125e-7, A_g=1.032e-7, omega_c=0.8246, omega_r=0.0206, omega_s=0.4380,
    b=0.75)

SPECTRA: dict[str, Spectrum] = {s.name: s for s in (TBT3352, GERMAN_LOW, GERMAN_HIGH)}


def get_spectrum(spectrum: str | Spectrum) -> Spectrum:
    """A built-in spectrum by name (``tbt3352``, ``german-low``, ``german-high``) or as given."""
    if isinstance(spectrum, Spectrum):
        return spectrum
    key = str(spectrum).strip().lower()
    if key not in SPECTRA:
        raise VtcdError(f"irregularity spectrum {spectrum!r} is not known; use one of "
                        f"{', '.join(SPECTRA)} (or 'none', or a measured file)")
    return SPECTRA[key]


def _band(wavelength_min: float, wavelength_max: float) -> tuple[float, float]:
    lo, hi = float(wavelength_min), float(wavelength_max)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise VtcdError(f"waveband [{wavelength_min:g}, {wavelength_max:g}] m is not valid; give "
                        "0 < wavelength_min < wavelength_max (default 1-120 m)")
    return 1.0 / hi, 1.0 / lo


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
    once from :meth:`rails`. :meth:`interp` interpolates linearly at any x inside the grid;
    :meth:`kernel_arrays` gives (x0, dx, table) for compiled code (see :func:`uniform_interp`).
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
        """Linear interpolation of a quantity (see :meth:`values`) at positions x (m), or, with
        ``derivative=True``, its slope d/dx (the piecewise-constant slope of that
        interpolant; multiply by the speed for a rate). x must lie on the grid's span."""
        xq = np.asarray(x, dtype=float)
        lo, hi = self.x0, float(self.x[-1])
        tol = 1e-9 * max(1.0, abs(lo), abs(hi))
        if xq.size and (np.nanmin(xq) < lo - tol or np.nanmax(xq) > hi + tol
                        or not np.all(np.isfinite(xq))):
            raise VtcdError(f"irregularity asked at x outside [{lo:g}, {hi:g}] m (or not finite);"
                            " synthesise or read a longer line")
        v = self.values(quantity)
        if not derivative:
            return np.interp(xq, self.x, v)
        i = np.clip(np.floor((xq - lo) / self.dx).astype(int), 0, self.n - 2)
        return (v[i + 1] - v[i]) / self.dx

    def kernel_arrays(self) -> tuple[float, float, np.ndarray]:
        """(x0, dx, table) with table of shape (4, n), C-contiguous float64, rows ``z_left,
        z_right, y_left, y_right`` (m): everything :func:`uniform_interp` needs."""
        z, y = self.rails()
        return self.x0, self.dx, np.ascontiguousarray(np.vstack([z, y]), dtype=np.float64)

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
        return read_csv(path, units=units, dx=dx)

    def to_csv(self, path) -> Path:
        """Write x, the four components and the per-rail values (m): see :func:`write_csv`."""
        return write_csv(self, path)


def _grid(length: float, dx: float, x0: float = 0.0) -> np.ndarray:
    length, dx = float(length), float(dx)
    if not (math.isfinite(length) and length > 0):
        raise VtcdError(f"line length = {length:g} m; give a positive length")
    if not (math.isfinite(dx) and 0 < dx <= length):
        raise VtcdError(f"irregularity spacing dx = {dx:g} m; give 0 < dx <= length "
                        f"({length:g} m)")
    n = int(math.ceil(length / dx - 1e-9)) + 1
    return float(x0) + dx * np.arange(n)


def uniform_interp(table: np.ndarray, x0: float, dx: float, row: int, xq: float) -> float:
    """Linear interpolation of ``table[row]`` (grid x0 + i dx) at xq, clamped to the grid.

    Plain scalar code that ``numba.njit`` compiles as it stands (the kernel's interpolant);
    with the table of :meth:`Irregularity.kernel_arrays` rows are 0 z_left, 1 z_right,
    2 y_left, 3 y_right.
    """
    n = table.shape[1]
    s = (xq - x0) / dx
    if s <= 0.0:
        return table[row, 0]
    if s >= n - 1:
        return table[row, n - 1]
    i = int(math.floor(s))
    t = s - i
    return (1.0 - t) * table[row, i] + t * table[row, i + 1]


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
    dx <= wavelength_min / 2 (dx <= wavelength_min / 8 keeps linear interpolation of the
    shortest waves within about 8 %).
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


# --------------------------------------------------------------------------------------------
# CSV files
# --------------------------------------------------------------------------------------------

_UNITS_RE = re.compile(r"\bunits\s*[:=]\s*(mm|m)\b", re.IGNORECASE)
_UNIT_SCALE = {"m": 1.0, "mm": 1e-3}


def write_csv(irr: Irregularity, path) -> Path:
    """Write ``x`` and the four components and the per-rail values, in metres, with a
    ``# units: m`` line and a provenance line (read back by :func:`read_csv`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    a = irr.attrs
    prov = ", ".join(f"{k}={a[k]}" for k in ("source", "spectrum", "seed", "wavelength_min",
                                             "wavelength_max", "file") if k in a)
    cols = ["x", *COMPONENTS, *RAIL_COLUMNS]
    data = np.column_stack([irr.x] + [irr.values(c) for c in cols[1:]])
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("# vtcd track irregularity; units: m; x along the track; z positive downwards, "
                 "y positive to the right; z_left = vertical - cross_level/2, z_right = vertical "
                 "+ cross_level/2, y_left = alignment - gauge/2, y_right = alignment + gauge/2\n")
        fh.write(f"# {prov}\n")
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.17g")
    return path


def read_csv(path, units: str | None = None, dx: float | None = None) -> Irregularity:
    """Read a measured irregularity profile from a CSV file.

    Format: comma-separated; lines starting with ``#`` are comments, and a comment line before
    the header may declare the units of the irregularity values, ``# units: mm`` or
    ``# units: m`` (default m; ``x`` is always in metres). The first other line is the header,
    naming the columns: ``x`` (required, m along the track, strictly increasing) and any of
    ``vertical``, ``alignment``, ``cross_level``, ``gauge``, or per-rail pairs ``z_left,
    z_right`` and ``y_left, y_right`` (which become v = (z_l + z_r)/2, c = z_r - z_l,
    a = (y_l + y_r)/2, g = y_r - y_l; both a component and its pair may be given if they
    agree, as in files this module writes). Absent irregularities are zero. Signs as in the
    module docstring.

    ``units`` ('m' or 'mm') overrides a file without a units line and must agree with one that
    has it. A value above 0.05 m in magnitude in a file read as metres is refused as probable
    millimetres. A non-uniform x is resampled (linear interpolation) to a uniform grid of
    spacing ``dx`` (default: the median spacing), as is a uniform one when ``dx`` is given and
    differs. Every problem is one VtcdError line naming the file, the line and what is wrong.
    """
    path = Path(path)
    if not path.is_file():
        raise VtcdError(f"{path}: irregularity file does not exist")
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except UnicodeDecodeError:
        raise VtcdError(f"{path}: not a text (UTF-8) CSV file") from None
    if units is not None and units not in _UNIT_SCALE:
        raise VtcdError(f"units {units!r} are not valid; use 'm' or 'mm'")
    file_units, header, header_line, rows = None, None, 0, []
    for no, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            m = _UNITS_RE.search(line)
            if m and header is None:
                u = m.group(1).lower()
                if file_units is not None and u != file_units:
                    raise VtcdError(f"{path}, line {no}: units declared twice ({file_units} "
                                    f"and {u})")
                file_units = u
            continue
        if header is None:
            header, header_line = _parse_header(path, no, line), no
            continue
        rows.append((no, line))
    if header is None:
        raise VtcdError(f"{path}: no header row; the first non-comment line must name the "
                        "columns, e.g. 'x,vertical,alignment,cross_level,gauge'")
    if units is not None and file_units is not None and units != file_units:
        raise VtcdError(f"{path}: the file declares units {file_units} but units {units} were "
                        "asked; drop one of them")
    unit = units or file_units or "m"
    if len(rows) < 2:
        raise VtcdError(f"{path}: {len(rows)} data row(s) after the header on line "
                        f"{header_line}; a profile needs at least two")
    data = np.empty((len(rows), len(header)))
    prev_x = None
    for r, (no, line) in enumerate(rows):
        fields = [s.strip() for s in line.split(",")]
        if len(fields) != len(header):
            raise VtcdError(f"{path}, line {no}: {len(fields)} values, the header has "
                            f"{len(header)} columns ({','.join(header)})")
        for j, (name, s) in enumerate(zip(header, fields)):
            try:
                v = float(s)
            except ValueError:
                raise VtcdError(f"{path}, line {no}, column {name!r}: {s!r} is not a "
                                "number") from None
            if not math.isfinite(v):
                raise VtcdError(f"{path}, line {no}, column {name!r}: {s} is not a finite "
                                "value (NaN or inf); fill or cut the gap first")
            data[r, j] = v
        xv = data[r, header.index("x")]
        if prev_x is not None and not xv > prev_x:
            raise VtcdError(f"{path}, line {no}: x = {xv:g} m does not increase (previous "
                            f"row: {prev_x:g} m); x must increase strictly")
        prev_x = xv
    scale = _UNIT_SCALE[unit]
    cols = {name: data[:, j] for j, name in enumerate(header)}
    if unit == "m":
        for name in header:
            if name == "x":
                continue
            big = np.flatnonzero(np.abs(cols[name]) > MM_SUSPECT_LIMIT)
            if big.size:
                no = rows[big[0]][0]
                raise VtcdError(
                    f"{path}, line {no}, column {name!r}: {cols[name][big[0]]:g} exceeds "
                    f"{MM_SUSPECT_LIMIT:g} m in magnitude; the file looks like millimetres: add "
                    "a '# units: mm' line or read it with units='mm' (--units mm)")
    else:
        for name in header:
            big = np.flatnonzero(np.abs(cols[name]) * scale > MM_SUSPECT_LIMIT) \
                if name != "x" else ()
            if len(big):
                no = rows[big[0]][0]
                raise VtcdError(
                    f"{path}, line {no}, column {name!r}: {cols[name][big[0]]:g} mm exceeds "
                    f"{MM_SUSPECT_LIMIT * 1e3:g} mm in magnitude, more than any track "
                    "irregularity; fix the value (a spike or a unit slip)")
    x = cols.pop("x")
    vals = {name: v * scale for name, v in cols.items()}
    comps = _components_from_columns(path, vals, [no for no, _ in rows])
    # resample to a uniform grid where needed
    d = np.diff(x)
    h = float(np.median(d)) if dx is None else float(dx)
    if not (math.isfinite(h) and h > 0):
        raise VtcdError(f"{path}: resampling spacing dx = {h:g} m is not positive")
    uniform = bool(np.all(np.abs(d - h) <= 1e-6 * h))
    attrs = {"source": "file", "file": str(path), "units_in_file": unit, "resampled": False}
    if not uniform:
        n = int(math.floor((x[-1] - x[0]) / h + 1e-9)) + 1
        if n < 2:
            raise VtcdError(f"{path}: dx = {h:g} m is longer than the profile "
                            f"({x[-1] - x[0]:g} m)")
        xu = x[0] + h * np.arange(n)
        comps = {c: np.interp(xu, x, v) for c, v in comps.items()}
        x = xu
        attrs["resampled"] = True
    return Irregularity(x, comps["vertical"], comps["alignment"], comps["cross_level"],
                        comps["gauge"], attrs=attrs)


def _parse_header(path: Path, no: int, line: str) -> list[str]:
    names = [s.strip().lower() for s in line.split(",")]
    allowed = ("x", *QUANTITIES)
    for name in names:
        if name not in allowed:
            hint = " (is the header row missing?)" if _is_number(name) else ""
            raise VtcdError(f"{path}, line {no}: column {name!r} is not known{hint}; use x and "
                            f"any of {', '.join(QUANTITIES)}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise VtcdError(f"{path}, line {no}: column {dup[0]!r} appears twice")
    if "x" not in names:
        raise VtcdError(f"{path}, line {no}: missing column 'x' (m along the track)")
    if len(names) < 2:
        raise VtcdError(f"{path}, line {no}: no irregularity column; give any of "
                        f"{', '.join(QUANTITIES)}")
    for a, b in (("z_left", "z_right"), ("y_left", "y_right")):
        if (a in names) != (b in names):
            have, miss = (a, b) if a in names else (b, a)
            raise VtcdError(f"{path}, line {no}: column {have!r} without {miss!r}; per-rail "
                            "columns come in left/right pairs")
    return names


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def _components_from_columns(path, vals: dict, line_numbers) -> dict[str, np.ndarray]:
    n = len(line_numbers)
    derived = {}
    if "z_left" in vals:
        derived["vertical"] = 0.5 * (vals["z_left"] + vals["z_right"])
        derived["cross_level"] = vals["z_right"] - vals["z_left"]
    if "y_left" in vals:
        derived["alignment"] = 0.5 * (vals["y_left"] + vals["y_right"])
        derived["gauge"] = vals["y_right"] - vals["y_left"]
    comps = {}
    for c in COMPONENTS:
        if c in vals and c in derived:
            bad = np.flatnonzero(np.abs(vals[c] - derived[c])
                                 > 1e-9 + 1e-6 * np.abs(derived[c]))
            if bad.size:
                pair = "z_left/z_right" if c in ("vertical", "cross_level") else "y_left/y_right"
                raise VtcdError(f"{path}, line {line_numbers[bad[0]]}: column {c!r} disagrees "
                                f"with {pair} ({vals[c][bad[0]]:g} vs {derived[c][bad[0]]:g} m);"
                                " give one of them")
        comps[c] = vals.get(c, derived.get(c, np.zeros(n)))
    return comps


# --------------------------------------------------------------------------------------------
# Run configuration ([irregularity] section, vtcd.config.sections.IrregularityConfig)
# --------------------------------------------------------------------------------------------


def from_config(section, length: float, seed: int = 1, base_dir=None) -> Irregularity:
    """The irregularity of a run from its ``[irregularity]`` section (an
    :class:`~vtcd.config.sections.IrregularityConfig`, or its TOML table).

    A spectrum ("none" for a smooth track) is synthesised over `length` m from x = 0 with the
    section's ``seed`` (default: `seed`); a measured ``file`` (relative to `base_dir`) is read
    as it is and must span `length` m.
    """
    from vtcd.config.sections import IrregularityConfig

    sec = section if isinstance(section, IrregularityConfig) else \
        IrregularityConfig.from_table(section or {})
    if sec.file is not None:
        p = Path(sec.file)
        if base_dir is not None and not p.is_absolute():
            p = Path(base_dir) / p
        irr = read_csv(p, units=sec.units)
        if irr.length < length - 1e-9:
            raise VtcdError(f"{p}: the profile covers {irr.length:g} m, the line needs "
                            f"{length:g} m")
        return irr
    if sec.smooth:
        return Irregularity.none(length, sec.dx)
    return synthesize(sec.spectrum, length, sec.dx, sec.wavelength_min, sec.wavelength_max,
                      sec.seed if sec.seed is not None else int(seed))
