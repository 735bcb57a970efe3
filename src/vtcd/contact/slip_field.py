"""Creep forces from a rigid slip velocity field, without a contact frame: Kalker's simplified
theory in full adhesion, integrated over the elliptical patch.

An independent check of the creepage kinematics and of every sign of a contact model: the caller
gives the contact point, the normal, the rolling direction and a function returning the rigid
slip velocity (wheel material minus rail material, m/s) at any point in space, e.g. from the
rigid-body motion of wheel and rail. Material crosses the patch from the leading edge at speed V;
where it sticks, the elastic displacement difference u (wheel minus rail) obeys
``du/dx = s(x, y) / V`` with ``u = 0`` at the leading edge, and the traction on the wheel is
``p = u / L`` (Kalker, *Three-dimensional elastic bodies in rolling contact*, 1990, Sec. 3.3).

The slip field is split into its value at the patch centre (translation: longitudinal and
lateral creepage) and the remainder (rotation about the normal: spin). Each part has the
flexibility that makes the simplified theory equal to Kalker's linear theory (Kalker 1990,
eqs. 3.45 and following; for the moments, ``L3`` by reciprocity and ``L_M = 8 b / (15 G C33)``,
from integrating the spin traction over the ellipse). Magnitudes therefore agree with the linear
theory by construction; what the integral decides independently is the creepage each rigid
motion produces and the direction of every force and moment in space.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class PatchFlexibilities:
    """Flexibilities (m/Pa) of the simplified theory: longitudinal and lateral translation,
    spin force and lateral-translation moment (L3), spin moment (LM)."""

    L1: float
    L2: float
    L3: float
    LM: float

    @staticmethod
    def kalker(a, b, shear_modulus, c11, c22, c23, c33) -> "PatchFlexibilities":
        """Flexibilities that reproduce Kalker's linear theory for semi-axes a (rolling
        direction), b and coefficients C11..C33 (Kalker 1982: L1 = 8a/(3 C11 G),
        L2 = 8a/(3 C22 G), L3 = pi a sqrt(a/b)/(4 C23 G))."""
        g = shear_modulus
        return PatchFlexibilities(8 * a / (3 * c11 * g), 8 * a / (3 * c22 * g),
                                  np.pi * a * np.sqrt(a / b) / (4 * c23 * g),
                                  8 * b / (15 * c33 * g))


def simplified_theory_forces(centre, normal, rolling, speed: float, a: float, b: float,
                             flex: PatchFlexibilities,
                             slip_velocity: Callable[[np.ndarray], np.ndarray],
                             n_grid: int = 120) -> tuple[np.ndarray, float]:
    """Tangential force on the wheel (3-vector, N) and moment about ``normal`` (N m) at the
    patch centre; ``slip_velocity(points (..., 3)) -> (..., 3)`` in m/s."""
    n = _unit(normal)
    ex = _unit(np.asarray(rolling, float) - np.dot(rolling, n) * n)
    ey = np.cross(n, ex)  # any in-plane perpendicular gives the same vectors
    xs, ys, dx, dy = _ellipse_grid(a, b, n_grid)
    r = xs[..., None] * ex + ys[..., None] * ey  # (n_y, n_x, 3)
    s = slip_velocity(np.asarray(centre, float) + r)
    s = s - (s @ n)[..., None] * n  # tangential part
    s0 = _centre_slip(slip_velocity, centre, n)
    u_t = _displacement(np.broadcast_to(s0, s.shape), dx, speed)
    u_r = _displacement(s - s0, dx, speed)
    area = (dx * dy)[..., None]
    p_force = (u_t @ ex)[..., None] * ex / flex.L1 + (u_t @ ey)[..., None] * ey / flex.L2 \
        + u_r / flex.L3
    p_moment = u_t / flex.L3 + u_r / flex.LM
    force = np.sum(p_force * area, axis=(0, 1))
    moment = float(np.sum(np.cross(r, p_moment) @ n * area[..., 0]))
    return force, moment


def _centre_slip(slip_velocity, centre, n):
    s0 = np.asarray(slip_velocity(np.asarray(centre, float)[None]), float)[0]
    return s0 - np.dot(s0, n) * n


def _ellipse_grid(a, b, n):
    """Cell centres of n strips across (y) and n cells along each strip (x, leading edge first),
    with their cell sizes; each strip spans the ellipse exactly."""
    y = -b + (np.arange(n) + 0.5) * 2 * b / n
    half = a * np.sqrt(1 - (y / b) ** 2)
    k = np.arange(n) + 0.5
    xs = half[:, None] - k[None] * (2 * half[:, None] / n)
    dx = np.broadcast_to((2 * half / n)[:, None], xs.shape)
    dy = np.full(xs.shape, 2 * b / n)
    return xs, np.broadcast_to(y[:, None], xs.shape), dx, dy


def _displacement(s, dx, speed):
    """u at the cell centres from du/dx = s / V, u = 0 at the leading edge (x decreasing along
    axis 1): midpoint-cumulative integration, exact for slip linear in x."""
    steps = s * dx[..., None]
    ahead = np.cumsum(steps, axis=1) - 0.5 * steps
    return -ahead / speed


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)
