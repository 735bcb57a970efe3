"""Assembly of the slab-track model (paper Section 2.1) into sparse matrices.

The model is kept as named parts so that later stages can treat the random parts per sample:
``K = K_rail + K_slab + K_cam + G_z^T diag(k_z) G_z + G_y^T diag(k_y) G_y + G_r^T diag(k_r) G_r``
with G the pad incidence matrices (rail DOF minus slab DOF under the pad).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from vtcd.params import ParameterSet
from vtcd.track import elements as el
from vtcd.track.fields import FieldResolver
from vtcd.track.layout import RAIL_DOF, TrackLayout, TrackMesh
from vtcd.track.plate import scatter, scatter_diag


@dataclass
class PadIncidence:
    """Relative displacement across the pads, d = G u, one row per (pad, side)."""

    G: sp.csr_matrix
    stiffness: np.ndarray  # (n_pads * 2,) N/m (or N m/rad for roll)
    damping: np.ndarray

    def stiffness_matrix(self, k=None):
        k = self.stiffness if k is None else k
        return (self.G.T @ sp.diags(k) @ self.G).tocsr()

    def damping_matrix(self):
        return (self.G.T @ sp.diags(self.damping) @ self.G).tocsr()


# Rotational (slope) entries of the slab's lumped mass: the HRZ share of a thin plate's slope
# DOFs is a numerical, not a physical, inertia, and on the short end elements of a slab
# (0.3 m) and the narrow edge strips it would set the explicit step (40 us). Elements shorter
# than this length get the slope inertia of an element of this length (selective rotational
# mass scaling, as used for shells in explicit codes); longer ones keep HRZ.
SLAB_SLOPE_MASS_LENGTH = 0.65  # m


class SlabTrack:
    """Finite-element slab track: two rails on discrete pads on thin-plate slabs on CA mortar.

    Parameters
    ----------
    params : a track ParameterSet (see ``vtcd.params``), any key scalar, array or f(x, y).
    n_slabs : number of slabs (the modelled length is n_slabs * slab pitch).
    mesh : discretisation choices.
    x_origin : model position of the user's x = 0 for functions of position.
    """

    def __init__(self, params: ParameterSet, n_slabs: int, mesh: TrackMesh = TrackMesh(),
                 x_origin: float = 0.0):
        self.params = params
        self.layout = TrackLayout(params, n_slabs, mesh)
        self.fields = FieldResolver(params, self.layout, x_origin)
        n = self.layout.n_dof
        self.n_dof = n
        self.parts: dict[str, sp.csr_matrix] = {}
        self.damping_parts: dict[str, sp.csr_matrix] = {}
        self.mass_consistent = sp.csr_matrix((n, n))
        self.mass_lumped = np.zeros(n)
        self._assemble_rails()
        self._assemble_slabs()
        self._assemble_pads()
        self._assemble_cam_lateral()

    # ------------------------------------------------------------------ public matrices
    @property
    def stiffness(self) -> sp.csr_matrix:
        return _sum(self.parts.values(), self.n_dof) + self.pad_stiffness()

    @property
    def damping(self) -> sp.csr_matrix:
        return _sum(self.damping_parts.values(), self.n_dof) + _sum(
            (p.damping_matrix() for p in self.pads.values()), self.n_dof)

    def pad_stiffness(self, k_z=None) -> sp.csr_matrix:
        """Pad stiffness matrix; ``k_z`` (n_pads, 2) replaces the vertical pad stiffness."""
        kz = None if k_z is None else np.asarray(k_z, float).reshape(-1)
        out = self.pads["z"].stiffness_matrix(kz)
        if k_z is not None:  # the pad's roll stiffness follows its vertical stiffness
            out = out + self.pads["roll"].stiffness_matrix(kz * self.roll_arm2)
        else:
            out = out + self.pads["roll"].stiffness_matrix()
        return out + self.pads["y"].stiffness_matrix()

    def mass(self, kind: str = "lumped"):
        if kind == "lumped":
            return sp.diags(self.mass_lumped).tocsr()
        if kind == "consistent":
            return self.mass_consistent
        raise ValueError(f"mass kind {kind!r}; use 'lumped' or 'consistent'")

    # ------------------------------------------------------------------ rails
    def _assemble_rails(self):
        lay, f = self.layout, self.fields
        timo = self.params["rail.beam"] == "timoshenko"
        L = np.full((lay.n_rail_elements, 2), lay.rail_element_length)
        E, G = f.rail("rail.youngs_modulus"), f.rail("rail.shear_modulus")
        A, m, rho = f.rail("rail.area"), f.rail("rail.mass_per_length"), f.rail("rail.density")
        Iy, Iz = f.rail("rail.second_moment_y"), f.rail("rail.second_moment_z")
        J, I0 = f.rail("rail.torsion_constant"), f.rail("rail.polar_inertia")
        ky, kz = f.rail("rail.shear_coefficient_z"), f.rail("rail.shear_coefficient_y")
        nodes = np.arange(lay.n_rail_elements)
        # rotary inertia belongs to Timoshenko theory; the Euler-Bernoulli beam has none
        rot = rho if timo else np.zeros_like(rho)
        K, M, ml = [], [], np.zeros(self.n_dof)
        # per side, element and direction (vertical, lateral): the shear parameter and the
        # bending stiffness EI, for the deflection between nodes under a wheel
        self.rail_phi = np.zeros((2, lay.n_rail_elements, 2))
        self.rail_ei = np.zeros((2, lay.n_rail_elements, 2))
        for side in (0, 1):
            sl = (slice(None), side)
            for k, ((w, t), I, kap) in enumerate(((("w", "w_x"), Iy, ky),
                                                  (("v", "v_x"), Iz, kz))):
                phi = el.beam_shear_parameter(E[sl], I[sl], G[sl], A[sl], kap[sl], L[sl], timo)
                self.rail_phi[side, :, k] = phi
                self.rail_ei[side, :, k] = E[sl] * I[sl]
                dofs = np.stack([lay.rail_dof(nodes, side, w), lay.rail_dof(nodes, side, t),
                                 lay.rail_dof(nodes + 1, side, w),
                                 lay.rail_dof(nodes + 1, side, t)], 1)
                K.append(scatter(dofs, el.beam_stiffness(E[sl], I[sl], L[sl], phi), self.n_dof))
                M.append(scatter(dofs, el.beam_consistent_mass(m[sl], rot[sl] * I[sl], L[sl], phi),
                                 self.n_dof))
                ml += scatter_diag(dofs, el.beam_lumped_mass(m[sl], rot[sl] * I[sl], L[sl]),
                                   self.n_dof)
            dofs = np.stack([lay.rail_dof(nodes, side, "phi"),
                             lay.rail_dof(nodes + 1, side, "phi")], 1)
            K.append(scatter(dofs, el.bar_stiffness(G[sl] * J[sl], L[sl]), self.n_dof))
            M.append(scatter(dofs, el.bar_consistent_mass(rho[sl] * I0[sl], L[sl]), self.n_dof))
            ml += scatter_diag(dofs, np.repeat((rho[sl] * I0[sl] * L[sl] / 2)[:, None], 2, 1),
                               self.n_dof)
        self.parts["rail"] = _sum(K, self.n_dof)
        self.mass_consistent = self.mass_consistent + _sum(M, self.n_dof)
        self.mass_lumped += ml

    # ------------------------------------------------------------------ slabs + vertical CAM
    def cam_modulus_factor(self) -> float:
        """Convert Table 2's equivalent CAM value (per pad position and rail side, N/m) to the
        foundation modulus f_v of eq. (6) (N/m^3): divide by the tributary area
        pad.spacing x slab.width / 2."""
        return 1.0 / (self.layout.spacing * self.params["slab.width"] / 2)

    def _assemble_slabs(self):
        """All slabs at once: element matrices vectorised over (slab, element)."""
        lay, f = self.layout, self.fields
        mesh = lay.slab_mesh
        n_s, n_e = lay.n_slabs, mesh.n_elements
        _, _, a1, b1, _, _ = mesh.element_geometry()
        a, b = np.tile(a1, n_s), np.tile(b1, n_s)
        flat = lambda v: v.reshape(n_s * n_e, -1)  # noqa: E731
        E, H = flat(f.slab("slab.youngs_modulus")), flat(f.slab("slab.thickness"))
        nu, rho = flat(f.slab("slab.poisson_ratio")), flat(f.slab("slab.density"))
        conv = self.cam_modulus_factor()
        fv = flat(f.slab("cam.stiffness_z", per_pad_ok=True)) * conv
        cv = flat(f.slab("cam.damping_z", per_pad_ok=True)) * conv
        dofs = (mesh.element_dofs()[None] + lay.plate_dof(np.arange(n_s), 0, 0)[:, None, None])
        dofs = dofs.reshape(n_s * n_e, 12)
        gw = self.fields.gauss_weights
        me = el.plate_weighted_mass(a, b, rho * H)
        dm = rho * H * gw * (a * b)[:, None]  # mass at each Gauss point
        n = self.n_dof
        self.parts["slab"] = scatter(dofs, el.plate_bending_stiffness(a, b, E, H, nu), n)
        self.parts["cam_z"] = scatter(dofs, el.plate_weighted_mass(a, b, fv), n)
        self.damping_parts["cam_z"] = scatter(dofs, el.plate_weighted_mass(a, b, cv), n)
        lumped = el.plate_lumped(me, dm.sum(1))
        # selective scaling: slope inertias of short elements raised to those of an element of
        # SLAB_SLOPE_MASS_LENGTH (W_y entries scale with b^2, W_x entries with a^2)
        ref = SLAB_SLOPE_MASS_LENGTH
        lumped[:, 1::3] *= np.maximum(1.0, (ref / b) ** 2)[:, None]
        lumped[:, 2::3] *= np.maximum(1.0, (ref / a) ** 2)[:, None]
        ml = scatter_diag(dofs, lumped, n)
        # slab rigid lateral motion and yaw about the slab centre
        gx, gy = (v.reshape(n_s * n_e, -1) for v in self.fields.slab_gauss_xy)
        slab_of = np.repeat(np.arange(n_s), n_e)
        xc = lay.slab_x0[slab_of] + self.params["slab.length"] / 2
        lat_mass = np.zeros(n)
        lat_mass[lay.slab_lateral_dof(np.arange(n_s), 0)] = np.bincount(
            slab_of, dm.sum(1), minlength=n_s)
        lat_mass[lay.slab_lateral_dof(np.arange(n_s), 1)] = np.bincount(
            slab_of, (dm * ((gx - xc[:, None]) ** 2 + gy**2)).sum(1), minlength=n_s)
        Mc = scatter(dofs, me, n) + sp.diags(lat_mass)
        self.mass_consistent = (self.mass_consistent + Mc).tocsr()
        self.mass_lumped += ml + lat_mass

    # ------------------------------------------------------------------ pads
    def lateral_arms(self):
        """Slab of each pad station and its lever arm (m) from the slab centre: the slab's
        lateral displacement at the pad is v_s + arm * yaw_s."""
        lay = self.layout
        k = np.arange(lay.n_pads)
        slab = k // lay.pads_per_slab
        xc = lay.slab_x0[slab] + self.params["slab.length"] / 2
        return slab, lay.pad_x - xc

    def _assemble_pads(self):
        lay, f = self.layout, self.fields
        n_rows = 2 * lay.n_pads
        rows = np.arange(n_rows).reshape(lay.n_pads, 2)
        rail_node = lay.pad_rail_node
        slab, arm = self.lateral_arms()

        def incidence(entries):
            r, c, v = (np.concatenate(x) for x in zip(*entries))
            return sp.csr_matrix((v, (r, c)), shape=(n_rows, self.n_dof))

        ones = np.ones(lay.n_pads)
        ez, ey, er = [], [], []
        for side in (0, 1):
            rr = rows[:, side]
            ez += [(rr, lay.rail_dof(rail_node, side, "w"), ones),
                   (rr, lay.pad_seat_dof(side, 0), -ones)]
            er += [(rr, lay.rail_dof(rail_node, side, "phi"), ones),
                   (rr, lay.pad_seat_dof(side, 1), -ones)]
            ey += [(rr, lay.rail_dof(rail_node, side, "v"), ones),
                   (rr, lay.slab_lateral_dof(slab, 0), -ones),
                   (rr, lay.slab_lateral_dof(slab, 1), -arm)]
        kz, cz = f.pad("pad.stiffness_z").ravel(), f.pad("pad.damping_z").ravel()
        ky, cy = f.pad("pad.stiffness_y").ravel(), f.pad("pad.damping_y").ravel()
        # pad spread uniformly under the rail foot: roll stiffness k_z b^2 / 12
        self.roll_arm2 = np.full(n_rows, self.params["rail.foot_width"] ** 2 / 12)
        self.pads = {
            "z": PadIncidence(incidence(ez), kz, cz),
            "y": PadIncidence(incidence(ey), ky, cy),
            "roll": PadIncidence(incidence(er), kz * self.roll_arm2, cz * self.roll_arm2),
        }

    def _assemble_cam_lateral(self):
        """Lateral CAM as discrete springs at each pad station and rail side on the slab's rigid
        lateral DOFs (Table 2's equivalent lateral values, per pad position and side)."""
        lay, f = self.layout, self.fields
        k = f.pad("cam.stiffness_y").sum(axis=1)
        c = f.pad("cam.damping_y").sum(axis=1)
        slab, arm = self.lateral_arms()
        n = lay.n_pads
        G = sp.csr_matrix((np.r_[np.ones(n), arm],
                           (np.r_[np.arange(n), np.arange(n)],
                            np.r_[lay.slab_lateral_dof(slab, 0), lay.slab_lateral_dof(slab, 1)])),
                          shape=(n, self.n_dof))
        self.parts["cam_y"] = (G.T @ sp.diags(k) @ G).tocsr()
        self.damping_parts["cam_y"] = (G.T @ sp.diags(c) @ G).tocsr()

    # ------------------------------------------------------------------ probes
    def rail_probe(self, x: float, side: int, direction: str = "z") -> sp.csr_matrix:
        """Sparse row (1 x n_dof) reading the rail displacement at x; its transpose spreads a
        unit force at x onto the rail DOFs (the element's exact static shape functions, which
        are also its fixed-end reactions to a point load)."""
        lay = self.layout
        e, s = lay.locate_rail(x)
        w, t = ("w", "w_x") if direction == "z" else ("v", "v_x")
        if direction not in ("z", "y"):
            raise ValueError(f"direction {direction!r}; use 'z' (vertical) or 'y' (lateral)")
        N = el.beam_shape(s, lay.rail_element_length, self.rail_phi[side, e, "zy".index(direction)])
        dofs = [lay.rail_dof(e, side, w), lay.rail_dof(e, side, t),
                lay.rail_dof(e + 1, side, w), lay.rail_dof(e + 1, side, t)]
        return sp.csr_matrix((N, (np.zeros(4, int), dofs)), shape=(1, self.n_dof))

    def rail_point_compliance(self, x: float, side: int, direction: str = "z") -> float:
        """Deflection per unit force (m/N) at a point load x on its rail element clamped at its
        nodes: added to ``rail_probe`` it gives the exact static deflection under the load."""
        lay = self.layout
        e, s = lay.locate_rail(x)
        k = "zy".index(direction)
        return float(el.clamped_point_compliance(s, lay.rail_element_length,
                                                 self.rail_ei[side, e, k],
                                                 self.rail_phi[side, e, k]))

    def summary(self) -> dict:
        lay = self.layout
        return {"n_slabs": lay.n_slabs, "length_m": lay.length, "n_pads": lay.n_pads,
                "n_dof": self.n_dof, "n_rail_nodes": lay.n_rail_nodes,
                "rail_element_length_m": lay.rail_element_length,
                "rail_dofs_per_node": len(RAIL_DOF)}


def _sum(mats, n) -> sp.csr_matrix:
    """Sum of sparse matrices in one pass (no quadratic cost in the number of terms)."""
    mats = [m.tocoo() for m in mats]
    if not mats:
        return sp.csr_matrix((n, n))
    rows = np.concatenate([m.row for m in mats])
    cols = np.concatenate([m.col for m in mats])
    vals = np.concatenate([m.data for m in mats])
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))


def n_slabs_for_length(params: ParameterSet, length: float) -> int:
    """Number of slabs needed to cover ``length`` metres of track."""
    pitch = params["slab.length"] + params["slab.gap"]
    return max(1, int(np.ceil(length / pitch - 1e-9)))
