"""Track analyses a user runs: static response, point receptance, natural modes.

Each returns a self-describing xarray Dataset (SI units in ``units`` attributes).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spl
import xarray as xr

from vtcd import __version__
from vtcd.errors import ModelError
from vtcd.track.assemble import SlabTrack
from vtcd.track.layout import SIDES


@dataclass(frozen=True)
class WheelLoad:
    """A vertical (z, positive down) and optional lateral (y) point load on one rail."""

    x: float
    side: int  # 0 left, 1 right
    fz: float
    fy: float = 0.0


def load_vector(track: SlabTrack, loads: Sequence[WheelLoad]) -> np.ndarray:
    f = np.zeros(track.n_dof)
    for ld in loads:
        if ld.side not in (0, 1):
            raise ModelError(f"load side {ld.side!r}; use 0 (left) or 1 (right)")
        f += ld.fz * track.rail_probe(ld.x, ld.side, "z").toarray().ravel()
        if ld.fy:
            f += ld.fy * track.rail_probe(ld.x, ld.side, "y").toarray().ravel()
    return f


def solve_static(track: SlabTrack, f: np.ndarray) -> np.ndarray:
    K = track.stiffness.tocsc()
    try:
        u = spl.spsolve(K, f)
    except RuntimeError as exc:
        raise ModelError(f"the static track system could not be solved ({exc})") from None
    if not np.all(np.isfinite(u)):
        raise ModelError("the static track system is singular: check the supports (pads, CAM)")
    return u


def _rail_field(track, u, comp):
    lay = track.layout
    nodes = np.arange(lay.n_rail_nodes)
    return np.stack([u[lay.rail_dof(nodes, s, comp)] for s in (0, 1)])


def _base_attrs(track: SlabTrack, title: str) -> dict:
    return {"title": title, "vtcd_version": __version__, "track_set": track.params.name,
            "rail_beam": track.params["rail.beam"], "n_slabs": track.layout.n_slabs,
            "conventions": "x along track, y lateral to the right, z vertical downward; SI units"}


def _da(values, dims, units, long_name):
    return (dims, np.asarray(values), {"units": units, "long_name": long_name})


def static_response(track: SlabTrack, loads: Sequence[WheelLoad]) -> xr.Dataset:
    """Static displacements, pad forces and CAM reaction under point loads on the rails."""
    if not loads:
        raise ModelError("give at least one load")
    u = solve_static(track, load_vector(track, loads))
    lay = track.layout
    pz = track.pads["z"]
    d = (pz.G @ u).reshape(lay.n_pads, 2)
    pad_force_z = d * pz.stiffness.reshape(lay.n_pads, 2)
    dy = (track.pads["y"].G @ u).reshape(lay.n_pads, 2)
    pad_force_y = dy * track.pads["y"].stiffness.reshape(lay.n_pads, 2)
    seat_w = np.stack([u[lay.pad_seat_dof(s, 0)] for s in (0, 1)])
    # eq. (6): the CAM reaction is K_cam u; its W rows sum to the total vertical reaction
    react = track.parts["cam_z"] @ u
    plate_w = np.concatenate([lay.plate_dof(s, np.arange(lay.slab_mesh.n_nodes), 0)
                              for s in range(lay.n_slabs)])
    support_reaction_z = float(react[plate_w].sum())
    rail_z = _rail_field(track, u, "w")
    rail_y = _rail_field(track, u, "v")
    plate_all = u[plate_w]
    ld0 = loads[0]
    # the nodal interpolation plus the load's own deflection inside its element (other loads
    # on the same element are not expected: wheels are metres apart)
    at_load = sum(ld.fz for ld in loads if (ld.x, ld.side) == (ld0.x, ld0.side))
    under = float((track.rail_probe(ld0.x, ld0.side, "z") @ u)[0]) + \
        at_load * track.rail_point_compliance(ld0.x, ld0.side, "z")
    ds = xr.Dataset(
        {
            "rail_displacement_z": _da(rail_z, ("side", "x_rail"), "m",
                                       "rail vertical displacement (down positive)"),
            "rail_displacement_y": _da(rail_y, ("side", "x_rail"), "m",
                                       "rail lateral displacement"),
            "slab_displacement_z": _da(seat_w.T, ("pad", "side"), "m",
                                       "slab vertical displacement under each rail seat"),
            "pad_force_z": _da(pad_force_z, ("pad", "side"), "N",
                               "rail pad vertical force (compression positive)"),
            "pad_force_y": _da(pad_force_y, ("pad", "side"), "N", "rail pad lateral force"),
            "pad_stiffness_z": _da(pz.stiffness.reshape(lay.n_pads, 2), ("pad", "side"), "N/m",
                                   "rail pad vertical stiffness used"),
        },
        coords={"x_rail": ("x_rail", lay.rail_x, {"units": "m", "long_name": "rail node x"}),
                "x_pad": ("pad", lay.pad_x, {"units": "m", "long_name": "pad station x"}),
                "side": ("side", list(SIDES))},
        attrs=_base_attrs(track, "static response of the slab track"),
    )
    ds["load_x"] = _da([ld.x for ld in loads], ("load",), "m", "load position")
    ds["load_side"] = ("load", [SIDES[ld.side] for ld in loads])
    ds["load_z"] = _da([ld.fz for ld in loads], ("load",), "N", "vertical load")
    scalars = {
        "rail_displacement_z_under_load": (under, "m", "loaded rail displacement under load 1"),
        "slab_displacement_z_max": (float(plate_all.max()), "m", "largest slab displacement"),
        "pad_force_z_max": (float(pad_force_z.max()), "N", "largest pad vertical force"),
        "support_reaction_z": (support_reaction_z, "N", "total vertical CAM reaction"),
        "applied_load_z": (float(sum(ld.fz for ld in loads)), "N", "total vertical load"),
    }
    for name, (v, unit, long) in scalars.items():
        ds[name] = ((), v, {"units": unit, "long_name": long})
    return ds


def static_summary(ds: xr.Dataset) -> dict:
    """The headline numbers of a static result (as printed by ``vtcd track static --json``)."""
    return {
        "rail_displacement_z": float(ds["rail_displacement_z_under_load"]),
        "slab_displacement_z": float(ds["slab_displacement_z_max"]),
        "pad_force_z_max": float(ds["pad_force_z_max"]),
        "support_reaction_z": float(ds["support_reaction_z"]),
        "applied_load_z": float(ds["applied_load_z"]),
        "units": {"rail_displacement_z": "m", "slab_displacement_z": "m",
                  "pad_force_z_max": "N", "support_reaction_z": "N", "applied_load_z": "N"},
    }


def receptance(track: SlabTrack, x: float, side: int, frequencies: np.ndarray,
               mass: str = "consistent", direction: str = "z") -> xr.Dataset:
    """Rail point receptance H(f) = u(x)/F(x) (m/N) by direct harmonic solves of
    (K + i w C - w^2 M) u = r F, with r the rail probe at x."""
    f = np.asarray(frequencies, dtype=float)
    if f.ndim != 1 or f.size == 0 or np.any(f <= 0) or not np.all(np.isfinite(f)):
        raise ModelError("frequencies must be a non-empty list of positive numbers (Hz)")
    r = track.rail_probe(x, side, direction)
    rhs = r.toarray().ravel().astype(complex)
    K, C, M = track.stiffness.tocsc(), track.damping.tocsc(), track.mass(mass).tocsc()
    H = np.empty(f.size, dtype=complex)
    for i, fi in enumerate(f):
        w = 2 * np.pi * fi
        A = (K + 1j * w * C - w**2 * M).tocsc()
        H[i] = (r @ spl.spsolve(A, rhs))[0]
    ds = xr.Dataset(
        {
            "receptance_real": _da(H.real, ("frequency",), "m/N", "receptance, real part"),
            "receptance_imag": _da(H.imag, ("frequency",), "m/N", "receptance, imaginary part"),
            "magnitude": _da(np.abs(H), ("frequency",), "m/N", "receptance magnitude"),
            "phase": _da(np.angle(H), ("frequency",), "rad", "receptance phase"),
        },
        coords={"frequency": ("frequency", f, {"units": "Hz", "long_name": "frequency"})},
        attrs={**_base_attrs(track, f"rail {'vertical' if direction == 'z' else 'lateral'} "
                                    "point receptance"),
               "x": x, "side": SIDES[side], "mass": mass},
    )
    return ds


def natural_modes(track: SlabTrack, n_modes: int = 20, mass: str = "consistent",
                  fmin: float = 0.0) -> xr.Dataset:
    """The lowest natural frequencies (Hz) above ``fmin`` and their rail mode shapes
    (undamped, shift-invert Lanczos on K phi = w^2 M phi)."""
    if n_modes < 1:
        raise ModelError(f"n_modes = {n_modes}; ask for at least 1")
    K, M = track.stiffness.tocsc(), track.mass(mass).tocsc()
    sigma = (2 * np.pi * max(fmin, 0.0)) ** 2
    k = min(n_modes, track.n_dof - 2)
    vals, vecs = spl.eigsh(K, k=k, M=M, sigma=sigma, which="LM")
    order = np.argsort(vals)
    vals, vecs = vals[order], vecs[:, order]
    freq = np.sqrt(np.clip(vals, 0, None)) / (2 * np.pi)
    lay = track.layout
    nodes = np.arange(lay.n_rail_nodes)
    shape_z = np.stack([[vecs[lay.rail_dof(nodes, s, "w"), m] for s in (0, 1)]
                        for m in range(k)])
    shape_y = np.stack([[vecs[lay.rail_dof(nodes, s, "v"), m] for s in (0, 1)]
                        for m in range(k)])
    return xr.Dataset(
        {
            "frequency_hz": _da(freq, ("mode",), "Hz", "natural frequency"),
            "rail_shape_z": _da(shape_z, ("mode", "side", "x_rail"), "1",
                                "rail vertical mode shape (mass-normalised)"),
            "rail_shape_y": _da(shape_y, ("mode", "side", "x_rail"), "1",
                                "rail lateral mode shape (mass-normalised)"),
        },
        coords={"mode": np.arange(k), "side": list(SIDES),
                "x_rail": ("x_rail", lay.rail_x, {"units": "m"})},
        attrs={**_base_attrs(track, "natural modes of a slab-track section"), "mass": mass},
    )


def frequency_grid(fmin: float, fmax: float, n: int = 200) -> np.ndarray:
    if not (0 < fmin < fmax) or n < 2:
        raise ModelError(f"need 0 < fmin < fmax and n >= 2 (got fmin={fmin}, fmax={fmax}, n={n})")
    return np.geomspace(fmin, fmax, n)


