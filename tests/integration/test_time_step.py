"""Convergence order in the time step: Zhai's method against a closed form, and the coupled
model's wheel-rail force history where the steps resolve it (Zhai 1996: second order)."""

import numpy as np
import pytest

from vtcd.contact.wheelrail import build_tables
from vtcd.coupled.step_study import oscillator_orders, step_convergence
from vtcd.errors import ModelError
from vtcd.params import load_set
from vtcd.vehicle import build_vehicle


def test_zhai_is_second_order_on_a_damped_oscillator():
    orders = np.array(oscillator_orders())
    assert np.all(np.abs(orders - 2.0) < 0.05), orders


def _study(irregularity=None):
    return step_convergence(build_vehicle("seed-paper-vehicle"), build_tables(),
                            load_set("seed-paper-slab-track"), irregularity, dt0=6.25e-6,
                            levels=4)


def test_coupled_force_history_is_second_order_in_the_time_step():
    """300 km/h on smooth track, 2.5 m from the static state, dt = 6.25e-6 ... 7.8e-7 s: a
    lagged force or velocity would show as order 1."""
    study = _study()
    assert np.all(np.abs(np.array(study.orders) - 2.0) < 0.1), study.orders
    assert study.rms_diff[-1] < 1.0  # N, against a force std of about 1.5 kN
    # the statistics converge with the history: the std changes by far less than its size
    assert abs(study.std[-1] / study.std[0] - 1) < 1e-3, study.std


@pytest.mark.slow
def test_coupled_force_history_is_second_order_on_irregular_track():
    from vtcd.irregularity import synthesize

    study = _study(synthesize("tbt3352", length=150.0, dx=0.1, seed=3).on_rails())
    assert np.all(np.abs(np.array(study.orders) - 2.0) < 0.1), study.orders


def test_a_study_needs_three_steps():
    with pytest.raises(ModelError, match="at least 3"):
        step_convergence(None, None, None, levels=2)
