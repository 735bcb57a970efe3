"""Figure of a wheel–rail contact geometry table (matplotlib imported lazily, no pyplot)."""

from __future__ import annotations

import numpy as np

from vtcd.plotting import save_figure


def plot_contact_geometry(table, path=None, shifts=None):
    """Profiles with contact points (left side, a few shifts), Delta r and contact angles.

    ``table`` is a `vtcd.contact.geometry.ContactTable`; ``shifts`` (m) picks the rows drawn
    in the profile panel (default: centre, the extremes and two in between). Writes a PNG to
    ``path`` if given; returns the matplotlib Figure.
    """
    from matplotlib.figure import Figure

    y = table.lateral_shift
    fig = Figure(figsize=(11, 8), layout="constrained")
    grid = fig.add_gridspec(2, 2, height_ratios=(1.2, 1.0))
    _profiles_panel(fig.add_subplot(grid[0, :]), table, _rows_to_draw(y, shifts))
    ax = fig.add_subplot(grid[1, 0])
    ax.plot(1e3 * y, 1e3 * table.rolling_radius_difference, "k.-", ms=3)
    ax.set(xlabel="lateral shift y [mm]", ylabel="Δr = r_left − r_right [mm]",
           title="rolling-radius difference")
    ax.grid(True, alpha=0.4)
    ax = fig.add_subplot(grid[1, 1])
    for j, (side, style) in enumerate((("left", "b.-"), ("right", "r.-"))):
        ax.plot(1e3 * y, np.degrees(table.contact_angle[j]), style, ms=3, label=side)
        two = table.has_secondary[j]
        if np.any(two):
            ax.plot(1e3 * y[two], np.degrees(table.secondary["contact_angle"][j][two]), "x",
                    color=style[0], label=f"{side}, second point")
    ax.set(xlabel="lateral shift y [mm]", ylabel="contact angle [deg]", title="contact angle")
    ax.grid(True, alpha=0.4)
    ax.legend(fontsize=8)
    if path is not None:
        save_figure(fig, path, layout=False, close=False)
    return fig


def _rows_to_draw(y: np.ndarray, shifts) -> list[int]:
    if shifts is None:
        picks = [y[0], 0.5 * y[0], 0.0, 0.5 * y[-1], y[-1]]
    else:
        picks = list(np.atleast_1d(shifts))
    return sorted({int(np.argmin(np.abs(y - p))) for p in picks})


def _profiles_panel(ax, table, rows: list[int]) -> None:
    """Left rail and wheel in track coordinates (mm from the centreline, height up)."""
    first = table.curves(rows[0], "left")
    ax.plot(1e3 * first["rail_y"], 1e3 * first["rail_z"], "k-", lw=1.5, label="rail (left)")
    colours = [f"C{k}" for k in range(len(rows))]
    for k, colour in zip(rows, colours):
        cur = table.curves(k, "left")
        ax.plot(1e3 * cur["wheel_y"], 1e3 * cur["wheel_z"], "-", color=colour, lw=0.8,
                label=f"wheel, y = {1e3 * table.lateral_shift[k]:.1f} mm")
        eta, zc = table.track_contact_y[0, k], table.track_contact_z[0, k]
        ax.plot(1e3 * eta, 1e3 * zc, "o", color=colour, ms=5)
        if table.has_secondary[0, k]:
            eta2 = table.secondary["track_contact_y"][0, k]
            z2 = np.interp(eta2, first["rail_y"], first["rail_z"])
            ax.plot(1e3 * eta2, 1e3 * z2, "s", mfc="none", color=colour, ms=6)
    rail_y = first["rail_y"]
    ax.set_xlim(1e3 * rail_y.min() - 10, 1e3 * rail_y.max() + 5)
    top = 1e3 * max(np.max(table.vertical), 0.0)
    ax.set_ylim(-25, max(20.0, top + 8.0))
    ax.set(xlabel="lateral position from the track centre, left side [mm]",
           ylabel="height [mm]",
           title=f"{table.names.get('wheel', 'wheel')} on {table.names.get('rail', 'rail')}: "
                 "contact points (o primary, □ second point)")
    ax.grid(True, alpha=0.4)
    ax.legend(fontsize=7, loc="upper right")
