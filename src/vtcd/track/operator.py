"""The track as the time integration sees it: a fixed sparse part shared by all samples and
per-sample parts for the keys that may vary from station to station and sample to sample; a
*station* is one rail-pad position on one rail (pad, side).

``K(sample) = K_fixed + sum_g k[g, sample] K_g`` where g runs over the stations and ``K_g`` is a
small unit matrix (the pad's incidence, or the CA-mortar cell under
that pad and rail, eq. 6). The same holds for the damping. This is what lets samples with
different random pads run as columns of one batch, and lets a cyclic window move along the line
by shifting the per-station values instead of re-assembling.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from vtcd.track import elements as el
from vtcd.track.assemble import SlabTrack
from vtcd.track.layout import RAIL_DOF

# per-station keys: key -> (structure, "K" or "C")
STATION_KEYS = {
    "pad.stiffness_z": ("pad_z", "K"), "pad.damping_z": ("pad_z", "C"),
    "pad.stiffness_y": ("pad_y", "K"), "pad.damping_y": ("pad_y", "C"),
    "cam.stiffness_z": ("cam_z", "K"), "cam.damping_z": ("cam_z_lumped", "C"),
    "cam.stiffness_y": ("cam_y", "K"), "cam.damping_y": ("cam_y", "C"),
}


@dataclass
class StationMatrix:
    """Unit entries of one structure: value v at (row, col) scaled by the value of station gid."""

    rows: np.ndarray
    cols: np.ndarray
    vals: np.ndarray
    gid: np.ndarray

    def matrix(self, scale: np.ndarray, n: int) -> sp.csr_matrix:
        return sp.csr_matrix((self.vals * scale[self.gid], (self.rows, self.cols)), shape=(n, n))


def _coo(G: sp.csr_matrix, weight: np.ndarray | None = None):
    """Entries of G^T diag(e_g) G for every row g of G (one station per row), as a StationMatrix."""
    G = G.tocsr()
    rows, cols, vals, gid = [], [], [], []
    for g in range(G.shape[0]):
        idx = G.indices[G.indptr[g]:G.indptr[g + 1]]
        val = G.data[G.indptr[g]:G.indptr[g + 1]]
        w = 1.0 if weight is None else weight[g]
        rows.append(np.repeat(idx, idx.size))
        cols.append(np.tile(idx, idx.size))
        vals.append(w * np.outer(val, val).ravel())
        gid.append(np.full(idx.size**2, g))
    return [np.concatenate(v) for v in (rows, cols, vals, gid)]


def _merge(*parts) -> StationMatrix:
    return StationMatrix(*(np.concatenate(x) for x in zip(*parts)))


class TrackOperator:
    """Fixed matrices, station structures, lumped mass and rail lookup of a SlabTrack."""

    def __init__(self, track: SlabTrack):
        self.track = track
        lay = track.layout
        self.n = track.n_dof
        self.block = lay.block  # DOFs of one slab block (the window moves by whole blocks)
        self.K_fixed = (track.parts["rail"] + track.parts["slab"]).tocsr()
        self.m_lumped = track.mass_lumped.copy()
        if np.any(self.m_lumped <= 0):
            raise ValueError("the lumped track mass has non-positive entries")
        roll = track.roll_arm2
        self.structures = {
            "pad_z": _merge(_coo(track.pads["z"].G), _coo(track.pads["roll"].G, roll)),
            "pad_y": _merge(_coo(track.pads["y"].G)),
            "cam_y": _merge(_coo(self._cam_lateral_incidence())),
            "cam_z": self._cam_vertical_cells(),
        }
        # the CAM damping enters the time integration lumped (HRZ diagonal of each cell):
        # a full consistent damping matrix would nearly double the work per step
        self.structures["cam_z_lumped"] = _lumped_cells(self.structures["cam_z"], lay)
        self.n_stations = 2 * lay.n_pads
        # rail lookup for the contact: node x, DOFs of w, w_x, v, v_x per node and side
        nodes = np.arange(lay.n_rail_nodes)
        self.rail_x0 = float(lay.rail_x[0])
        self.rail_h = float(lay.rail_element_length)
        self.rail_dofs = np.stack([np.stack([lay.rail_dof(nodes, s, c) for c in RAIL_DOF], 1)
                                   for s in (0, 1)])  # (2, n_nodes, 5)
        # (2 sides, n_elements, 2 directions: vertical, lateral) for the exact deflection
        # between nodes (elements.beam_shape, elements.clamped_point_compliance)
        self.rail_phi = np.ascontiguousarray(track.rail_phi)
        # (2 sides, n_elements, 3): EI vertical, EI lateral, and the torsional stiffness GJ for
        # the roll inside an element under a torque (the clamped bar's compliance)
        gj = (track.fields.rail("rail.shear_modulus")
              * track.fields.rail("rail.torsion_constant")).T
        self.rail_ei = np.ascontiguousarray(np.concatenate([track.rail_ei, gj[:, :, None]], 2))

    def station_values(self) -> dict[str, np.ndarray]:
        """Per-station values (n_stations,) of every station key, from the track's parameters."""
        return {key: self.track.fields.pad(key).ravel() for key in STATION_KEYS}

    def stiffness(self, values: dict[str, np.ndarray]) -> sp.csr_matrix:
        """Total stiffness for one sample's station values (for statics and checks)."""
        return self._total("K", values) + self.K_fixed

    def damping(self, values: dict[str, np.ndarray]) -> sp.csr_matrix:
        return self._total("C", values)

    def _total(self, kind, values):
        out = sp.csr_matrix((self.n, self.n))
        for key, (struct, k) in STATION_KEYS.items():
            if k == kind:
                out = out + self.structures[struct].matrix(values[key], self.n)
        return out.tocsr()

    # -- CA mortar as stations
    def _cam_lateral_incidence(self) -> sp.csr_matrix:
        """One row per (pad, side): slab lateral displacement at the pad's x."""
        lay, tr = self.track.layout, self.track
        slab, arm = tr.lateral_arms()
        rows = np.arange(2 * lay.n_pads).reshape(lay.n_pads, 2)
        r, c, v = [], [], []
        for side in (0, 1):
            r += [rows[:, side], rows[:, side]]
            c += [lay.slab_lateral_dof(slab, 0), lay.slab_lateral_dof(slab, 1)]
            v += [np.ones(lay.n_pads), arm]
        return sp.csr_matrix((np.concatenate(v), (np.concatenate(r), np.concatenate(c))),
                             shape=(2 * lay.n_pads, self.n))

    def _cam_vertical_cells(self) -> StationMatrix:
        """Eq. (6) foundation matrices of the CAM cell under each pad and rail side.

        A cell spans the pad's bay (half-way to the neighbouring pads, clipped at the slab
        ends) and the half slab width on that rail's side; each slab element is integrated
        piecewise over the cells it overlaps, with f_v = 1 N/m per equivalent unit (eq. 6
        with the pad-position/rail-side reading of Table 2).
        """
        tr, lay = self.track, self.track.layout
        mesh = lay.slab_mesh
        x0, y0, a, b, _, j = mesh.element_geometry()
        pads = lay.first_pad_offset + np.arange(lay.pads_per_slab) * lay.spacing
        cuts = np.r_[0.0, (pads[:-1] + pads[1:]) / 2, tr.params["slab.length"]]
        conv = tr.cam_modulus_factor()
        local = mesh.element_dofs()
        half = tr.params["slab.width"] / 2
        entries = []
        for e in range(mesh.n_elements):
            # the element's parts on either side of the track centre line
            ysplit = [(y0[e], min(y0[e] + b[e], half), 0), (max(y0[e], half), y0[e] + b[e], 1)]
            for p in range(lay.pads_per_slab):
                lo, hi = max(cuts[p], x0[e]), min(cuts[p + 1], x0[e] + a[e])
                if hi - lo <= 1e-12:
                    continue
                for ylo, yhi, side in ysplit:
                    if yhi - ylo <= 1e-12:
                        continue
                    m = _sub_foundation(a[e], b[e], (lo - x0[e]) / a[e], (hi - x0[e]) / a[e],
                                        (ylo - y0[e]) / b[e], (yhi - y0[e]) / b[e]) * conv
                    entries.append((e, p, side, m))
        rows, cols, vals, gid = [], [], [], []
        for s in range(lay.n_slabs):
            base = lay.plate_dof(s, 0, 0)
            for e, p, side, m in entries:
                d = local[e] + base
                g = 2 * (s * lay.pads_per_slab + p) + side
                rows.append(np.repeat(d, 12))
                cols.append(np.tile(d, 12))
                vals.append(m.ravel())
                gid.append(np.full(144, g))
        return StationMatrix(*(np.concatenate(v) for v in (rows, cols, vals, gid)))


def _lumped_cells(cells: StationMatrix, layout) -> StationMatrix:
    """HRZ lumping of every cell matrix: its diagonal, scaled so that the translational (W)
    entries keep the cell's total (the integral of f_v over the cell)."""
    diag = cells.rows == cells.cols
    rows, gid, vals = cells.rows[diag], cells.gid[diag], cells.vals[diag]
    # total of each cell = sum of all its W-W entries (partition of unity of the W functions)
    is_w = ((cells.rows - layout.rail_block) % layout.block) % 3 == 0
    is_w &= ((cells.cols - layout.rail_block) % layout.block) % 3 == 0
    total = np.bincount(cells.gid[is_w], cells.vals[is_w], minlength=2 * layout.n_pads)
    w_diag = diag & is_w
    dsum = np.bincount(cells.gid[w_diag], cells.vals[w_diag], minlength=2 * layout.n_pads)
    scale = np.divide(total, dsum, out=np.zeros_like(total), where=dsum > 0)
    return StationMatrix(rows, rows.copy(), vals * scale[gid], gid)


def _sub_foundation(a: float, b: float, xi_lo: float, xi_hi: float, eta_lo: float = 0.0,
                    eta_hi: float = 1.0) -> np.ndarray:
    """Integral of N^T N over the part [xi_lo, xi_hi] x [eta_lo, eta_hi] of an a x b slab
    element (Gauss quadrature, exact for the element's polynomials)."""
    gp, gw = np.polynomial.legendre.leggauss(el.GAUSS_N)
    xs = xi_lo + (xi_hi - xi_lo) * (gp + 1) / 2
    wx = gw / 2 * (xi_hi - xi_lo)
    ys = eta_lo + (eta_hi - eta_lo) * (gp + 1) / 2
    wy = gw / 2 * (eta_hi - eta_lo)
    out = np.zeros((12, 12))
    for xi, w1 in zip(xs, wx):
        for eta, w2 in zip(ys, wy):
            N = el.plate_shape(xi, eta, a, b)
            out += w1 * w2 * a * b * np.outer(N, N)
    return out
