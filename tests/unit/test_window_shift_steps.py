"""The steps a run takes before the cyclic window shifts agree with the shift's own test."""

import numpy as np
import pytest

from vtcd.coupled.simulation import WINDOW_SHIFT_TOL, steps_to_shift

STEP = 300 / 3.6 * 5e-5  # m per step at 300 km/h, dt = 5e-5 s


@pytest.mark.parametrize("offset", [0.0, 1e-14, -1e-14, 1e-12, -1e-12, 1e-11, 5e-10, -5e-10,
                                    0.9e-9, 1.1e-9, 0.3 * STEP, -0.3 * STEP])
def test_the_run_stops_at_the_first_step_the_window_shifts(offset):
    """k steps reach the shift (the car within WINDOW_SHIFT_TOL of it), k - 1 do not."""
    distance = 1560 * STEP + offset
    k = steps_to_shift(distance, STEP)
    assert k * STEP >= distance - WINDOW_SHIFT_TOL
    assert (k - 1) * STEP < distance - WINDOW_SHIFT_TOL


def test_at_least_one_step_and_none_wasted_past_the_shift():
    assert steps_to_shift(0.0, STEP) == 1
    assert steps_to_shift(-3 * STEP, STEP) == 1
    assert steps_to_shift(STEP, STEP) == 1
    assert np.all([steps_to_shift(n * STEP, STEP) == n for n in range(1, 200)])
