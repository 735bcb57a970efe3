"""The static initialisation's Newton iterations: the contact tangent is the derivative of the
contact forces, so Newton converges quadratically to the equilibrium under gravity."""

import numpy as np
import pytest

from vtcd.coupled import simulation as simulation_module
from vtcd.coupled.simulation import RunSettings, Simulation
from vtcd.coupled.system import RailIrregularity

G = 9.81


def irregular(length, seed=3):
    from vtcd.irregularity import synthesize

    irr = synthesize("tbt3352", length=length, dx=0.1, seed=seed)
    z, y = irr.rails()
    return RailIrregularity(irr.x0, irr.dx, z, y)


@pytest.fixture(scope="module", params=["numba", "numpy"])
def model(request, vehicle, tables, track_params):
    sim = Simulation(vehicle, track_params, tables, irregular(200.0),
                     RunSettings(length=8.0, run_in=4.0, backend=request.param))
    rng = np.random.default_rng(4)
    S = 3
    kz = 4e7 * (1 + 0.25 * rng.standard_normal((S, sim.n_line_pads)))
    lg = sim.line_stations({"pad.stiffness_z": kz}, S)
    sim.system.partition({k: float(v.flat[0]) for k, v in lg.items() if np.all(v == v.flat[0])})
    return sim, sim.window_stations(lg, 0)


def test_contact_tangent_is_the_derivative_of_the_contact_forces(model):
    """J dx equals the central difference of the contact forces along a random direction of
    the free DOFs (all four wheelsets moved at once): the perturbed columns land on the right
    rows and wheelsets."""
    sim, gw = model
    sysm = sim.system
    X = sim.static_state(gw, sim.x_start, 0.0)
    x = X[:, 0]
    n_t = sysm.n_t
    free = np.zeros(sysm.n, bool)
    for w in range(4):
        xw = sim.x_start + sysm.ws_x[w]
        free[sysm.rail_interp(xw)[3].ravel()] = True
        free[sysm.rail_roll_interp(xw)[1].ravel()] = True
        free[sysm.ws_dofs[w, 1:3]] = True
    columns = sim._contact_columns(sim.x_start, 0.0)
    J = sim._contact_tangent(x, sim.x_start, free, columns)
    rng = np.random.default_rng(1)
    dx = np.where(free, rng.standard_normal(sysm.n), 0.0) * 1e-6
    eps = 1e-3
    F = sysm.contact_forces(np.c_[x + eps * dx, x - eps * dx], np.zeros((sysm.n, 2)),
                            sim.x_start, 0.0)[0]
    expected = -(F[:, 0] - F[:, 1]) / (2 * eps)
    got = J @ dx
    assert np.abs(expected).max() > 1.0  # the contact forces do change (N)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-4 * np.abs(expected).max())
    assert n_t > 0


def test_newton_converges_quadratically_to_the_static_equilibrium(model, vehicle):
    """Every sample reaches 1e-8 of the weight within 7 Newton steps (the vertical Hertz
    tangent alone needs 11 and stalls near 1e-4), and the wheel loads carry the weight."""
    sim, gw = model
    X = sim.static_state(gw, sim.x_start, 0.0)
    assert max(sim.last_static_residuals) < 1e-8
    assert max(sim.last_static_steps) <= 7
    F = sim.system.contact_forces(X, np.zeros_like(X), sim.x_start, 0.0)[0]
    vertical = F[sim.system.ws_dofs[:, 1]].sum(axis=0)  # on the wheelsets, +z down
    weight = float(np.sum(vehicle.gravity()))
    p = vehicle.params
    total = (p["carbody.mass"] + 2 * p["bogie.mass"] + 4 * p["wheelset.mass"]) * G
    np.testing.assert_allclose(-vertical, total, rtol=1e-6)
    assert weight == pytest.approx(total, rel=1e-9)


def test_static_state_is_in_equilibrium_under_the_reference_forces(model):
    """The compiled backend solves with the compiled contact forces; at its state the NumPy
    reference's contact forces differ from them by round-off, so its residual is as small."""
    sim, gw = model
    sysm = sim.system
    X = sim.static_state(gw, sim.x_start, 0.0)
    weight = float(np.sum(sim.vehicle.gravity()))
    ref = sysm.contact_forces(X, np.zeros_like(X), sim.x_start, 0.0)[0]
    got = sim._contact_columns(sim.x_start, 0.0)(X)
    assert np.abs(ref).max() > 0.1 * weight / 8
    assert np.abs(got - ref).max() < 1e-9 * weight
    assert max(sim.last_static_residuals) < 1e-8


def test_a_start_that_stalled_the_vertical_tangent_converges():
    """An 80 m TB/T 3352 line on 3e7 N/m pads (seed 5) whose start stopped the static
    initialisation with the vertical Hertz tangent at 9e-3 of the weight (no descent): with
    the derivative of the contact forces it reaches 1e-8 of the weight."""
    from vtcd.pipeline import build

    sim = build(None, ["line.length=80", "run.seed=5", "pad.stiffness_z=3e7",
                       'irregularity.spectrum="tbt3352"']).simulation
    lg = sim.line_stations(None, 1)
    sim.system.partition({k: float(v.flat[0]) for k, v in lg.items() if np.all(v == v.flat[0])})
    sim.static_state(sim.window_stations(lg, 0), sim.x_start, 0.0)
    assert max(sim.last_static_residuals) < 1e-8


def test_a_start_beside_the_near_conformal_jump_converges(monkeypatch):
    """The default line with run.seed = 19 starts with wheelset 4's left wheel 10 um from the
    table node where the near-conformal jump of S1002 on a 1:40 rail begins (its contact point
    moves 10.7 mm over the next 0.25 mm): the tangent on the near side sent Newton past the
    node into no descent at 7.2e-3 of the weight. Taken again with the tangent where the step
    lands, it reaches 1e-8 of the weight, at both tangents' difference steps that once
    stalled."""
    from vtcd.pipeline import build

    sim = build(None, ["line.length=2", "run.seed=19"]).simulation
    lg = sim.line_stations(None, 1)
    sim.system.partition({k: float(v.flat[0]) for k, v in lg.items() if np.all(v == v.flat[0])})
    for h in (1e-7, 1e-5):
        monkeypatch.setattr(simulation_module, "CONTACT_DIFFERENCE_STEP", h)
        sim.static_state(sim.window_stations(lg, 0), sim.x_start, 0.0)
        assert max(sim.last_static_residuals) < 1e-8, h
