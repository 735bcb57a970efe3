"""Figures of response statistics in the style of the paper's Figures 6 and 7.

One row per response variable: (a) the statistical mean PDFs of several ensembles overlaid
(e.g. uniform / normal / log-normal pad stiffness, Figure 6), (b) the entropy of each sample
(Figure 7a) and (c) its running mean against the number of samples (Figure 7b).
"""

from __future__ import annotations

from collections.abc import Mapping

from vtcd.plotting import pyplot as _plt  # noqa: E402
from vtcd.plotting import save_figure  # noqa: E402


def _label(ds, key: str) -> str:
    unit = ds.attrs.get("units", "1")
    return f"{ds.attrs.get('long_name', key)} ({unit})"


def plot_statistics(results: Mapping[str, Mapping[str, object]], path=None):
    """Plot {variable: {label: result of vtcd.stats.response_statistics}}; save to `path`.

    Returns the matplotlib Figure (saved as PNG, 150 dpi, when a path is given).
    """
    plt = _plt()
    rows = list(results.items())
    fig, axes = plt.subplots(len(rows), 3, figsize=(13, 3.6 * len(rows)), squeeze=False)
    for (variable, by_label), (ax_pdf, ax_ent, ax_run) in zip(rows, axes):
        for label, ds in by_label.items():
            ax_pdf.plot(ds["value"], ds["mean_pdf"], label=label)
            ent = ds["entropy"].values
            ax_ent.plot(range(1, ent.size + 1), ent, ".", ms=4, label=label)
            ax_run.plot(ds["n_samples"], ds["running_mean_entropy"], label=label)
            conv = int(ds.attrs.get("convergence_n_samples", 0))
            if 0 < conv < ent.size:
                ax_run.axvline(conv, color=ax_run.lines[-1].get_color(), lw=0.6, ls=":")
        first = next(iter(by_label.values()))
        ax_pdf.set_xlabel(_label(first, variable))
        ax_pdf.set_ylabel(f"mean PDF ({first['mean_pdf'].attrs.get('units', '')})")
        ax_pdf.set_title(f"{variable}: statistical mean PDF", fontsize=10)
        ax_ent.set_xlabel("sample")
        ax_ent.set_ylabel("entropy (nat)")
        ax_ent.set_title("entropy per sample (eq. 20)", fontsize=10)
        ax_run.set_xlabel("number of samples")
        ax_run.set_ylabel("running mean entropy (nat)")
        ax_run.set_title("running mean; dotted: within 1 % from here on", fontsize=10)
        for ax in (ax_pdf, ax_ent, ax_run):
            ax.grid(alpha=0.3)
        ax_pdf.legend(fontsize=8)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=150, layout=False)
    return fig
