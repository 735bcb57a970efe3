"""Spectra of track irregularities: one-sided PSDs S(f) in m^2/(1/m) of the spatial frequency
f = 1/wavelength (1/m); the built-in TB/T 3352-2014 and German high-speed spectra."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from vtcd.errors import VtcdError

COMPONENTS = ("vertical", "alignment", "cross_level", "gauge")
DEFAULT_WAVELENGTH_MIN = 1.0  # m  (default waveband of a run; the paper gives none)
DEFAULT_WAVELENGTH_MAX = 120.0  # m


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
