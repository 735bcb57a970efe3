"""Plots of vtcd results (matplotlib imported lazily inside each function, Agg backend)."""

from __future__ import annotations

from pathlib import Path


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend, imported on first use."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path, dpi: int = 120, layout: bool = True, close: bool = True) -> Path:
    """Write a figure as PNG (creating the folder; ``layout``: tight layout first; through a
    temporary file renamed into place) and close it unless `close` is false; returns the
    path."""
    from vtcd.config.files import write_atomic

    if layout:
        fig.tight_layout()
    try:
        return write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))
    finally:
        if close:
            pyplot().close(fig)
