"""The wheel-rail force against the rail mesh (rail elements per pad spacing): one run per
mesh at a time step within its stability limit, and the measures a mesh artefact would show
(the force's spread and peak, and the spectral lines at the pad-passing harmonics: an
element-passing line is the harmonic n_per_bay of pad passing)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtcd.coupled.integrators import round_down
from vtcd.coupled.simulation import RunSettings, Simulation

HARMONICS = (1, 2, 4, 8)


@dataclass(frozen=True)
class MeshRun:
    per_bay: int
    dt: float
    std: float                    # N, mean over the 8 wheels of the force's standard deviation
    peak: float                   # N, largest vertical force
    low: float                    # N, smallest vertical force
    lines: dict[int, float]       # N, peak amplitude at k x pad passing, mean over the wheels
    wall: float                   # s


def run_mesh(vehicle, tables, params, irregularity, per_bay: int, length: float,
             run_in: float, speed: float, dt_max: float = 5e-5) -> MeshRun:
    """One run on a mesh of ``per_bay`` rail elements per bay at dt = min(dt_max, 0.98 x the
    stability limit), recorded at about 4 kHz."""
    import time

    settings = dict(length=length, run_in=run_in, speed=speed, rail_elements_per_bay=per_bay)
    probe = Simulation(vehicle, params, tables, irregularity, RunSettings(**settings))
    limit = probe.stable_dt(probe.line_stations(None, 1))
    dt = min(dt_max, round_down(0.98 * limit, 2))
    every = max(1, int(round(2.5e-4 / dt)))
    sim = Simulation(vehicle, params, tables, irregularity,
                     RunSettings(dt=dt, record_every=every, **settings))
    t0 = time.perf_counter()
    ds = sim.run().isel(sample=0)
    wall = time.perf_counter() - t0
    P = ds["wheel_rail_force_z"].values.reshape(ds.sizes["time"], -1)
    fs = 1.0 / float(np.median(np.diff(ds["time"].values)))
    f_pad = speed / float(params["pad.spacing"])
    return MeshRun(per_bay, dt, float(P.std(axis=0).mean()), float(P.max()), float(P.min()),
                   line_amplitudes(P, fs, f_pad), wall)


def line_amplitudes(signals, fs: float, f0: float, harmonics=HARMONICS) -> dict[int, float]:
    """Peak amplitude (Hann-windowed FFT) near k f0 of each column of ``signals`` (time,
    channels), averaged over the channels; harmonics above Nyquist are left out."""
    x = signals - signals.mean(axis=0)
    win = np.hanning(x.shape[0])[:, None]
    spec = 2 * np.abs(np.fft.rfft(x * win, axis=0)) / win.sum()
    f = np.fft.rfftfreq(x.shape[0], 1 / fs)
    out = {}
    for k in harmonics:
        if k * f0 < fs / 2:
            band = np.abs(f - k * f0) <= max(0.02 * k * f0, f[1])
            out[k] = float(spec[band].max(axis=0).mean())
    return out
