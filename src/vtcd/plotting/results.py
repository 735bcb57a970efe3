"""Time histories and Welch PSDs of simulation results (matplotlib imported lazily, Agg).

One row per variable; every combination of the variable's non-time dimensions is a line,
labelled from the coordinates (``wheelset=1, side=left``). Axis labels come from the
variable's ``long_name`` and ``units`` attributes.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping, Sequence

import numpy as np

from vtcd.errors import VtcdError
from vtcd.plain import plain as _plain

MAX_LEGEND_LINES = 12


from vtcd.plotting import pyplot as _plt  # noqa: E402
from vtcd.plotting import save_figure  # noqa: E402


def check_variables(ds, names: Sequence[str]) -> None:
    """Raise a one-line VtcdError for a name not in `ds` or a variable without ``time``."""
    for name in names:
        if name not in ds.variables:
            available = sorted(map(str, ds.data_vars))
            close = difflib.get_close_matches(name, available, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise VtcdError(f"unknown variable {name!r}{hint} available: "
                            f"{', '.join(available) or '(none)'}")
        if "time" not in ds[name].dims:
            raise VtcdError(f"variable {name!r} has no time dimension (dims: "
                            f"{', '.join(map(str, ds[name].dims)) or 'none'}); only time "
                            "histories can be plotted")


def apply_select(ds, select: Mapping[str, object] | None):
    """Select along dimensions: by coordinate value where the dim has one, else by index.

    Values given as strings (from the command line) are converted to the coordinate's dtype.
    """
    if not select:
        return ds
    by_value, by_index = {}, {}
    for dim, raw in select.items():
        if dim == "time":
            raise VtcdError("--select time=...: time is the plotted axis; select other dims")
        if dim not in ds.dims:
            raise VtcdError(f"--select {dim}=...: no dimension {dim!r} (dims: "
                            f"{', '.join(map(str, ds.dims))})")
        if dim in ds.coords:
            coord = ds[dim].values
            value = _cast(raw, coord.dtype, dim)
            if value not in list(coord):
                raise VtcdError(f"--select {dim}={raw}: not a {dim} value (values: "
                                f"{', '.join(map(str, coord))})")
            by_value[dim] = value
        else:
            try:
                i = int(raw)
            except (TypeError, ValueError):
                raise VtcdError(f"--select {dim}={raw}: {dim} has no coordinate, give an "
                                "integer index") from None
            if not -ds.sizes[dim] <= i < ds.sizes[dim]:
                raise VtcdError(f"--select {dim}={i}: index out of range 0..{ds.sizes[dim] - 1}")
            by_index[dim] = i
    return ds.isel(by_index).sel(by_value)


def plot_results(ds, variables: Sequence[str], path=None, *, psd: bool = False,
                 select: Mapping[str, object] | None = None, nperseg: int | None = None):
    """Figure of the time histories of `variables` (and with ``psd=True`` their Welch PSDs).

    Returns the Figure, saved as PNG at `path` when one is given.
    """
    check_variables(ds, variables)
    ds = apply_select(ds, select)
    plt = _plt()
    ncol = 2 if psd else 1
    fig, axes = plt.subplots(len(variables), ncol, figsize=(8 + 5 * (ncol - 1),
                                                            2.6 * len(variables) + 0.6),
                             squeeze=False)
    for name, row in zip(variables, axes):
        da = ds[name]
        t = _seconds(da["time"].values) if "time" in da.coords else \
            np.arange(da.sizes["time"], dtype=float)
        label = _axis_label(da, name)
        lines = list(_lines(da))
        ax = row[0]
        for text, y in lines:
            ax.plot(t, y, lw=0.8, label=text or None)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(label, fontsize=8)
        ax.set_title(name, fontsize=9)
        _legend(ax, lines)
        if psd:
            _plot_psd(row[1], t, lines, da, nperseg)
        for a in row:
            a.grid(alpha=0.3, which="both")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, layout=False)
    return fig


def _plot_psd(ax, t, lines, da, nperseg):
    from scipy.signal import welch

    if t.size < 4:
        raise VtcdError(f"{da.name}: too few time samples ({t.size}) for a PSD")
    dt = np.diff(t)
    if not np.all(dt > 0) or np.ptp(dt) > 1e-6 * dt.mean():
        raise VtcdError(f"{da.name}: the time coordinate is not uniformly spaced; no PSD")
    fs = 1.0 / dt.mean()
    seg = min(t.size, nperseg or min(1024, max(16, t.size // 4)))
    for text, y in lines:
        if not np.all(np.isfinite(y)):
            continue
        f, pxx = welch(y, fs=fs, nperseg=seg)
        keep = (f > 0) & (pxx > 0)
        if keep.any():
            ax.loglog(f[keep], pxx[keep], lw=0.8, label=text or None)
    units = da.attrs.get("units", "1")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(f"PSD (({units})$^2$/Hz)", fontsize=8)
    ax.set_title(f"{da.name}: Welch PSD, {seg} points per segment, fs = {fs:.4g} Hz",
                 fontsize=9)


def _lines(da):
    other = [d for d in da.dims if d != "time"]
    values = np.asarray(da.transpose("time", *other).values, dtype=float)
    if not other:
        yield "", values
        return
    flat = values.reshape(da.sizes["time"], -1)
    for k, idx in enumerate(np.ndindex(*[da.sizes[d] for d in other])):
        parts = []
        for dim, i in zip(other, idx):
            coord = da[dim].values[i] if dim in da.coords else i
            parts.append(f"{dim}={_plain(coord)}")
        yield ", ".join(parts), flat[:, k]


def _legend(ax, lines):
    labelled = [text for text, _ in lines if text]
    if labelled and len(labelled) <= MAX_LEGEND_LINES:
        ax.legend(fontsize=7, ncol=2 if len(labelled) > 4 else 1)
    elif labelled:
        ax.text(0.01, 0.97, f"{len(labelled)} lines (legend omitted; use --select)",
                transform=ax.transAxes, fontsize=7, va="top")


def _axis_label(da, name):
    return f"{da.attrs.get('long_name', name)} ({da.attrs.get('units', '1')})"


def _cast(raw, dtype, dim):
    if not isinstance(raw, str):
        return raw
    if np.issubdtype(dtype, np.integer):
        try:
            return int(raw)
        except ValueError:
            raise VtcdError(f"--select {dim}={raw}: {dim} values are integers") from None
    if np.issubdtype(dtype, np.floating):
        try:
            return float(raw)
        except ValueError:
            raise VtcdError(f"--select {dim}={raw}: {dim} values are numbers") from None
    return raw


def _seconds(t):
    t = np.asarray(t)
    if np.issubdtype(t.dtype, np.datetime64) or np.issubdtype(t.dtype, np.timedelta64):
        return (t - t[0]) / np.timedelta64(1, "s")
    return t.astype(float)
