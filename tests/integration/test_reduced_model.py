"""The coupled model against an independent reduced model: half the car on one modal
Euler-Bernoulli rail on pads on a rigid base, integrated with its own Runge-Kutta step
(``vtcd.reference.half_vehicle``), on a vertical symmetric case both models describe."""

import numpy as np
import pytest

from vtcd.params import load_set
from vtcd.reference.half_vehicle import HalfCar, ModalRail, simulate


def test_reduced_model_static_load_and_pad_passing(vehicle):
    """Its own consistency: the mean wheel load is the static one, (Mc/8 + Mt/4 + Mw/2) g."""
    p = load_set("seed-paper-slab-track")
    car = HalfCar.from_parameters(vehicle.params)
    rail = ModalRail(60.0, p["rail.youngs_modulus"] * p["rail.second_moment_y"],
                     p["rail.mass_per_length"], np.arange(0.325, 60.0, 0.65),
                     p["pad.stiffness_z"], p["pad.damping_z"], 300)
    _, _, P = simulate(car, rail, 4.12e-8, 300 / 3.6, 22.0, 12.0, 2e-5, record_every=10)
    vp = vehicle.params
    static = (vp["carbody.mass"] / 8 + vp["bogie.mass"] / 4 + vp["wheelset.mass"] / 2) * 9.81
    assert np.abs(P.mean(axis=0) / static - 1).max() < 2e-3
    assert 100.0 < P.std(axis=0).min()  # the discrete pads modulate the load


@pytest.mark.slow
def test_coupled_model_matches_the_reduced_model_on_rough_track(vehicle, tables, track_params):
    from vtcd.irregularity import synthesize
    from vtcd.reference.comparison import compare

    irr = synthesize("tbt3352", length=250.0, dx=0.1, seed=3)
    c = compare(vehicle, tables, track_params,
                irregularity_z=(irr.x0, irr.dx, irr.rails()[0][0]))
    np.testing.assert_allclose(c.std_coupled, c.std_reduced, rtol=1e-2)
    np.testing.assert_allclose(c.max_coupled, c.max_reduced, rtol=1e-2)
    assert np.all(c.rms_difference < 0.15 * c.std_reduced)
