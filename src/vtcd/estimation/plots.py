"""Figures of an estimate: the per-pad map with its 90 % band, and the estimated PDF."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vtcd.plotting import pyplot, save_figure

Z90 = 1.6449  # standard-normal 95 % quantile: a two-sided 90 % band


def result_figures(res, folder, truth_x=None, truth=None) -> list[Path]:
    plt = pyplot()
    folder = Path(folder)
    out = []
    var = res.target.replace(".", "_")
    a = res.arrays
    if var in a:
        fig, ax = plt.subplots(figsize=(9, 3.2))
        k, s = np.asarray(a[var]), np.asarray(a[var + "_std"])
        # one box per pad: a band joined from pad to pad reads as covering its neighbours
        ax.fill_between(a["pad_x"], (k - Z90 * s) / 1e6, (k + Z90 * s) / 1e6, alpha=0.3,
                        step="mid", label="90 % band")
        ax.plot(a["pad_x"], k / 1e6, ".-", lw=0.8, ms=3, label="estimate")
        if truth is not None:
            ax.plot(truth_x, np.asarray(truth) / 1e6, "k.", ms=3, label="truth")
        ax.set(xlabel="x (m)", ylabel=f"{res.target} (MN/m)", title="per-pad map")
        ax.legend(fontsize=8)
        out.append(save_figure(fig, folder / f"{var}_map.png"))
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(np.asarray(a["pdf_x"]) / 1e6, np.asarray(a["pdf"]) * 1e6,
            label=f"estimate ({res.values['family']})")
    if var in a:
        ax.hist(np.asarray(a[var]) / 1e6, bins=30, density=True, alpha=0.3, label="map values")
    ax.set(xlabel=f"{res.target} (MN/m)", ylabel="PDF (1/(MN/m))",
           title=f"mean {res.values['mean'] / 1e6:.2f} MN/m, CV {res.values['cv']:.3f}")
    ax.legend(fontsize=8)
    out.append(save_figure(fig, folder / f"{var}_pdf.png"))
    return out
