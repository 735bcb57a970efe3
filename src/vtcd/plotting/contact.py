"""Figures of the wheel-rail contact models (matplotlib imported lazily, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vtcd.plotting import pyplot as _plt  # noqa: E402
from vtcd.plotting import save_figure  # noqa: E402


def plot_fastsim_comparison(result: dict, path) -> Path:
    """Kalker + Shen-Hedrick-Elkins against FASTSIM (paper Sec. 2.3, Figure 5).

    ``result`` is the dict of :func:`vtcd.studies.section23.fastsim_comparison`. Top: creep force against
    creepage for the sweeps; bottom: longitudinal and lateral force of the hunting history.
    """
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    mun = result["inputs"]["friction"] * result["inputs"]["normal_force"]
    sw = result["sweeps"]
    ax = axes[0, 0]
    ax.plot(1e3 * sw["xi"]["creepage"], sw["xi"]["she"][0] / mun, "-", label="Kalker + SHE")
    ax.plot(1e3 * sw["xi"]["creepage"], sw["xi"]["fastsim"][0] / mun, "--", label="FASTSIM")
    ax.set_xlabel("longitudinal creepage xi (1e-3)")
    ax.set_ylabel("Fx / (mu N)")
    ax.set_title("Longitudinal sweep (eta = phi = 0)", fontsize=10)
    ax = axes[0, 1]
    spin = result["inputs"]["spin"]
    for key, lab in (("eta", "phi = 0"), ("eta_spin", f"phi = {spin:g} 1/m")):
        ax.plot(1e3 * sw[key]["creepage"], sw[key]["she"][1] / mun, "-", label=f"SHE, {lab}")
        ax.plot(1e3 * sw[key]["creepage"], sw[key]["fastsim"][1] / mun, "--",
                label=f"FASTSIM, {lab}")
    ax.set_xlabel("lateral creepage eta (1e-3)")
    ax.set_ylabel("Fy / (mu N)")
    ax.set_title("Lateral sweep (xi = 0)", fontsize=10)
    h = result["history"]
    for ax, i, name in ((axes[1, 0], 0, "longitudinal"), (axes[1, 1], 1, "lateral")):
        ax.plot(h["t"], 1e-3 * np.asarray(h["she"][i]), "-", lw=1.0, label="Kalker + SHE")
        ax.plot(h["t"], 1e-3 * np.asarray(h["fastsim"][i]), "--", lw=1.0, label="FASTSIM")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"{name} creep force (kN)")
        ax.set_title(f"Hunting history: {name} force", fontsize=10)
    for ax in axes.flat:
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Creep forces, N = {result['inputs']['normal_force'] / 1e3:.0f} kN, "
                 f"mu = {result['inputs']['friction']:g}, a = {1e3 * result['patch']['a']:.2f} mm, "
                 f"b = {1e3 * result['patch']['b']:.2f} mm", fontsize=11)
    return save_figure(fig, path)
