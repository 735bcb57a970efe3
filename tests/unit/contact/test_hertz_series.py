"""The compiled Hertz-in-series root against a bracketing root finder on the same equation."""

import numpy as np
import pytest
from scipy.optimize import brentq


# the share of the approach taken by c N: the rail element's, clamped, is about 0.07 at its middle
@pytest.mark.parametrize("share", [0.0, 0.05, 0.3])
@pytest.mark.parametrize("start", ["cold", "below", "above"])
def test_the_compiled_hertz_series_root_solves_its_equation_to_round_off(share, start):
    """GH N^(2/3) + c N = approach, with c chosen so that c N is the given share of the
    approach at N = 80 kN; started from the Hertz-only root (cold) or from a root 3 % off
    either way (a point's earlier roll pass): N^(1/3) within 1e-14 of brentq's."""
    from vtcd.coupled.kernels import _hertz_in_series

    N, gh = 8e4, 5e-8  # N, m / N^(2/3): an approach of 0.09 mm at share 0
    approach = gh * N ** (2 / 3) / (1.0 - share)
    c = share * approach / N
    t_true = brentq(lambda t: gh * t * t + c * t**3 - approach, 0.0, 1e3, xtol=1e-300,
                    rtol=1e-15)
    t0 = {"cold": 0.0, "below": 0.97 * t_true, "above": 1.03 * t_true}[start]
    t = _hertz_in_series(approach, gh, c, t0)
    assert t == pytest.approx(t_true, rel=1e-14)
    assert _hertz_in_series(-1e-6, gh, c, t0) == 0.0  # no approach, no force
