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
*Vehicle-Track Coupled Dynamics*, Springer 2020, ch. 3). A widening gauge moves the left
rail to -y and the right rail to +y.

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

from vtcd.irregularity.files import MM_SUSPECT_LIMIT, read_csv, write_csv
from vtcd.irregularity.profile import (
                                       DEFAULT_DX,
                                       MAX_POINTS,
                                       QUANTITIES,
                                       RAIL_COLUMNS,
                                       SIDES,
                                       Irregularity,
                                       synthesize,
                                       welch_psd,
)
from vtcd.irregularity.spectra import (
                                       COMPONENTS,
                                       DEFAULT_WAVELENGTH_MAX,
                                       DEFAULT_WAVELENGTH_MIN,
                                       GERMAN_HIGH,
                                       GERMAN_LOW,
                                       SPECTRA,
                                       TBT3352,
                                       GermanSpectrum,
                                       PowerLawSpectrum,
                                       Spectrum,
                                       get_spectrum,
)

__all__ = [
    "COMPONENTS", "SIDES", "RAIL_COLUMNS", "QUANTITIES", "MM_SUSPECT_LIMIT", "DEFAULT_DX",
    "MAX_POINTS", "DEFAULT_WAVELENGTH_MIN", "DEFAULT_WAVELENGTH_MAX",
    "Spectrum", "PowerLawSpectrum", "GermanSpectrum", "SPECTRA", "get_spectrum",
    "TBT3352", "GERMAN_LOW", "GERMAN_HIGH",
    "Irregularity", "synthesize", "read_csv", "write_csv", "welch_psd",
]
