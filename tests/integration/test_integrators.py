"""Integrators against closed forms: order of accuracy, energy, stability limit."""

import numpy as np
import pytest

from vtcd.errors import ModelError
from vtcd.coupled.integrators import Zhai, check_dt, highest_frequency, newmark_linear, zhai_integrate
from vtcd.track import SlabTrack
from vtcd.track.operator import TrackOperator


def sdof_error(dt, scheme="zhai"):
    """Free vibration of x'' + w^2 x = 0, x(0) = 1: error at t = 1.125 s (a zero crossing,
    where the phase error shows at first order) against cos(w t)."""
    w = 2 * np.pi * 2.0
    n = int(round(1.125 / dt))
    if scheme == "zhai":
        hist = zhai_integrate(lambda x, v, t: -w * w * x, np.array([1.0]), np.array([0.0]), dt, n)
    else:
        hist = newmark_linear(np.eye(1), np.zeros((1, 1)), np.eye(1) * w * w,
                              lambda t: np.zeros(1), np.array([1.0]), np.array([0.0]), dt, n)
    return abs(hist[-1, 0] - np.cos(w * n * dt))


@pytest.mark.parametrize("scheme", ["zhai", "newmark"])
def test_second_order_accuracy_on_single_dof(scheme):
    errors = np.array([sdof_error(dt, scheme) for dt in (1 / 256, 1 / 512, 1 / 1024)])
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all(np.abs(orders - 2.0) < 0.15), orders


def test_zhai_stability_limit_is_central_difference():
    """Undamped: stable just below omega dt = 2, unstable just above (Zhai 1996)."""
    w = 100.0
    for factor, stable in ((1.98, True), (2.02, False)):
        dt = factor / w
        hist = zhai_integrate(lambda x, v, t: -w * w * x, np.array([1.0]), np.array([0.0]),
                              dt, 2000, Zhai(0.5, 0.5))
        assert (np.abs(hist).max() < 10) == stable


def test_energy_of_undamped_linear_track(track_params):
    """Free vibration of the undamped track (lumped mass): the energy 1/2 v'Mv + 1/2 u'Ku of
    Zhai's method stays within 0.5 % of the initial energy; Newmark conserves it exactly."""
    params = track_params.with_values({"pad.damping_z": 0.0, "pad.damping_y": 0.0,
                                       "cam.damping_z": 0.0, "cam.damping_y": 0.0})
    track = SlabTrack(params, 2)
    op = TrackOperator(track)
    K = op.stiffness(op.station_values())
    m = op.m_lumped
    f = np.zeros(track.n_dof)
    f[track.layout.rail_dof(np.arange(5, 15), 0, "w")] = 1e4
    u0 = np.linalg.solve(K.toarray(), f)
    v0 = np.zeros_like(u0)
    dt = 0.5 * 2 / highest_frequency(K, m)

    def energy(u, v):
        return 0.5 * v @ (m * v) + 0.5 * u @ (K @ u)

    n = 4000
    hist = zhai_integrate(lambda u, v, t: -(K @ u) / m, u0, v0, dt, n)
    vel = np.gradient(hist, dt, axis=0)  # central differences for the energy check
    e = np.array([energy(hist[i], vel[i]) for i in range(200, n, 200)])
    assert np.all(np.abs(e / energy(u0, v0) - 1) < 5e-3)
    nm = newmark_linear(np.diag(m), np.zeros_like(K.toarray()), K, lambda t: np.zeros_like(u0),
                        u0, v0, dt, 400)
    nm_v = np.gradient(nm, dt, axis=0)
    e_nm = energy(nm[-2], nm_v[-2])
    assert abs(e_nm / energy(u0, v0) - 1) < 5e-3


def test_too_large_time_step_is_refused_with_the_limit():
    with pytest.raises(ModelError, match=r"exceeds the stability limit 6.7e-05 s.*dt <= 6.7e-05"):
        check_dt(1e-4, 6.7e-5)
