"""The standard figures of a coupled run (matplotlib imported lazily)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: the file names :func:`standard_figures` writes into its folder
STANDARD_FIGURES = ("run-time-histories.png", "run-pads-and-psd.png")


def standard_figures(ds, folder) -> list[Path]:
    """Wheel-rail forces, rail displacement and car-body accelerations against position, the
    pad stiffness field used, and their PSDs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    x = ds["vehicle_position"].values
    paths = []
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    for side, style in zip(ds["side"].values, ("-", "--")):
        axes[0].plot(x, 1e-3 * ds["wheel_rail_force_z"].sel(wheelset=1, side=side), style,
                     lw=0.7, label=f"wheelset 1, {side}")
        axes[1].plot(x, 1e-3 * ds["wheel_rail_force_y"].sel(wheelset=1, side=side), style,
                     lw=0.7, label=f"wheelset 1, {side}")
        axes[2].plot(x, 1e3 * ds["rail_displacement_z"].sel(wheelset=1, side=side), style,
                     lw=0.7, label=f"under wheelset 1, {side}")
    for pos in ds["position"].values:
        axes[3].plot(x, ds["carbody_acceleration_z"].sel(position=pos), lw=0.7,
                     label=f"vertical, {pos}")
    axes[3].plot(x, ds["carbody_acceleration_y"].sel(position="centre"), lw=0.7,
                 label="lateral, centre")
    labels = ("wheel-rail vertical force (kN)", "wheel-rail lateral force (kN)",
              "rail vertical displacement (mm)", "car-body acceleration (m/s²)")
    for ax, lab in zip(axes, labels):
        ax.set_ylabel(lab, fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=3)
    axes[-1].set_xlabel("car-body position along the line (m)")
    axes[0].set_title(f"{ds.attrs.get('vehicle_set', '')} on {ds.attrs.get('track_set', '')} at "
                      f"{ds.attrs.get('speed_m_s', 0) * 3.6:.0f} km/h", fontsize=10)
    fig.tight_layout()
    paths.append(_save(fig, folder / STANDARD_FIGURES[0]))

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6))
    kz = ds["pad_stiffness_z"]
    kz = kz.isel(side=0) if "side" in kz.dims else kz
    ax1.plot(ds["x_pad"], 1e-6 * kz, ".", ms=2)
    ax1.set_xlabel("pad position (m)")
    ax1.set_ylabel("pad vertical stiffness (MN/m)")
    ax1.grid(alpha=0.3)
    from scipy.signal import welch

    dt = float(np.median(np.diff(ds["time"].values)))
    for name, label in (("wheel_rail_force_z", "wheel-rail force (N²/Hz)"),):
        sig = ds[name].sel(wheelset=1, side="left").values
        f, p = welch(sig - sig.mean(), fs=1 / dt, nperseg=min(4096, sig.size))
        ax2.loglog(f[1:], p[1:], lw=0.8, label=label)
    ax2.set_xlabel("frequency (Hz)")
    ax2.set_ylabel("PSD")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3, which="both")
    fig.tight_layout()
    paths.append(_save(fig, folder / STANDARD_FIGURES[1]))
    return paths


def _save(fig, path: Path) -> Path:
    from vtcd.plotting import save_figure

    return save_figure(fig, path, layout=False)
