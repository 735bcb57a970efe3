"""Time integrators: each is its coefficients plus a small step (after diffrax's solvers).

Zhai's explicit two-step method (Zhai 1996, IJNME 39, 4199-4214):

    X_{n+1} = X_n + V_n dt + (1/2 + psi) A_n dt^2 - psi A_{n-1} dt^2
    V_{n+1} = V_n + (1 + phi) A_n dt - phi A_{n-1} dt
    A_{n+1} = M^-1 F(X_{n+1}, V_{n+1})

(psi = phi = 0 on the first step). With psi = phi = 1/2 its stability limit is that of central
differences, omega_max dt <= 2 (less with damping). Newmark's average-acceleration method is
implicit and unconditionally stable; here it serves checks on linear systems.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from vtcd.errors import ModelError


@dataclass(frozen=True)
class Zhai:
    psi: float = 0.5
    phi: float = 0.5

    def __post_init__(self):
        if not (0.0 <= self.psi <= 1.0 and 0.0 <= self.phi <= 1.0):
            raise ModelError(f"Zhai parameters psi = {self.psi}, phi = {self.phi} must be in "
                             "[0, 1] (0.5 and 0.5 recommended)")

    def coefficients(self, dt: float, first: bool = False):
        psi, phi = (0.0, 0.0) if first else (self.psi, self.phi)
        return (dt, (0.5 + psi) * dt * dt, psi * dt * dt, (1.0 + phi) * dt, phi * dt)

    def predict(self, X, V, A, A_prev, dt, first=False):
        """Displacements and velocities at the next step from the current accelerations."""
        c1, c2, c3, d1, d2 = self.coefficients(dt, first)
        return X + c1 * V + c2 * A - c3 * A_prev, V + d1 * A - d2 * A_prev


def zhai_integrate(accel, x0, v0, dt: float, n_steps: int, scheme: Zhai = Zhai()):
    """Integrate dX/dt = V, dV/dt = accel(X, V, t) with Zhai's method; returns X history."""
    X, V = np.asarray(x0, float).copy(), np.asarray(v0, float).copy()
    A = accel(X, V, 0.0)
    Ap = A.copy()
    out = [X.copy()]
    for n in range(n_steps):
        Xn, Vn = scheme.predict(X, V, A, Ap, dt, first=(n == 0))
        Ap, A = A, accel(Xn, Vn, (n + 1) * dt)
        X, V = Xn, Vn
        out.append(X.copy())
    return np.array(out)


def newmark_linear(M, C, K, force, x0, v0, dt: float, n_steps: int, beta=0.25, gamma=0.5):
    """Newmark integration of M a + C v + K x = f(t) (sparse or dense matrices)."""
    M, C, K = (sp.csc_matrix(m) for m in (M, C, K))
    x, v = np.asarray(x0, float).copy(), np.asarray(v0, float).copy()
    a = spl.spsolve(M, force(0.0) - C @ v - K @ x)
    Keff = spl.splu((K + gamma / (beta * dt) * C + 1.0 / (beta * dt * dt) * M).tocsc())
    out = [x.copy()]
    for n in range(1, n_steps + 1):
        rhs = (force(n * dt) + M @ (x / (beta * dt * dt) + v / (beta * dt)
                                    + (0.5 / beta - 1) * a)
               + C @ (gamma / (beta * dt) * x + (gamma / beta - 1) * v
                      + dt * (gamma / (2 * beta) - 1) * a))
        xn = Keff.solve(rhs)
        an = (xn - x) / (beta * dt * dt) - v / (beta * dt) - (0.5 / beta - 1) * a
        v = v + dt * ((1 - gamma) * a + gamma * an)
        x, a = xn, an
        out.append(x.copy())
    return np.array(out)


def highest_frequency(K: sp.spmatrix, m_lumped: np.ndarray) -> float:
    """Largest omega (rad/s) of K phi = omega^2 diag(m) phi (Lanczos on M^-1/2 K M^-1/2).

    Deterministic: Lanczos starts from a fixed vector (not ARPACK's random one) and converges
    to 1e-10, so the same model gives the same limit in every call."""
    s = sp.diags(1.0 / np.sqrt(m_lumped))
    A = (s @ K @ s).tocsr()
    start = np.random.default_rng(20240).standard_normal(A.shape[0])
    lam = spl.eigsh(A, k=1, which="LA", return_eigenvectors=False, tol=1e-10, maxiter=20000,
                    v0=start)[0]
    return float(np.sqrt(max(lam, 0.0)))


def stable_dt(K: sp.spmatrix, m_lumped: np.ndarray, extra_omega: float = 0.0,
              safety: float = 0.9) -> float:
    """The largest stable step of Zhai's method (psi = phi = 1/2): safety * 2 / omega_max, with
    omega_max the larger of the assembled system's and ``extra_omega`` (e.g. a contact spring
    between a wheel and a rail node). ``safety`` = 0.9 covers the damped limit (about 1.8)."""
    w = max(highest_frequency(K, m_lumped), extra_omega)
    return safety * 2.0 / w


def check_dt(dt: float, limit: float, where: str = "") -> None:
    """Refuse a step above the stability limit; ``where`` names the part of the model that
    sets the limit (appended to the message)."""
    if not (np.isfinite(dt) and dt > 0):
        raise ModelError(f"time step dt = {dt!r} s must be a positive number")
    if dt > limit:
        shown_dt, shown_limit = distinct_digits(dt, limit)
        place = f" ({where})" if where else ""
        raise ModelError(f"time step dt = {shown_dt} s exceeds the stability limit {shown_limit} s "
                         f"of the explicit integrator for this model{place}; use dt <= "
                         f"{round_down(limit, 4):g} s")


def distinct_digits(a: float, b: float, least: int = 6) -> tuple[str, str]:
    """a and b printed with the fewest significant digits (at least ``least``) that tell them
    apart."""
    for digits in range(least, 18):
        sa, sb = f"{a:.{digits}g}", f"{b:.{digits}g}"
        if sa != sb:
            return sa, sb
    return repr(a), repr(b)


def round_down(x: float, digits: int) -> float:
    """x rounded towards zero to ``digits`` significant digits."""
    if x == 0 or not np.isfinite(x):
        return x
    scale = 10.0 ** (np.floor(np.log10(abs(x))) - digits + 1)
    return float(np.floor(x / scale) * scale)
