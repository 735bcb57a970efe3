"""The far-field check of the coloured Jacobian on a linear toy whose exact posterior is known.

The toy adds to the compact response of ``test_padmap_toy`` a far-field term that only some
records feel: y += s(x_wheel) sum_j g(x_wheel - x_j) ln(k_j / k0), with g a slowly decaying
oscillation over every pad behind the wheel (as the wheelsets' lateral motion carries a pad's
change on) and s a bump at one place along the line (where the force is sensitive to it). In
those records the coloured difference holds the far pads' changes too, and the map that uses
them is wrong and over-confident. The records outside the bump see only the compact kernel,
where the coloured Jacobian is exact: the map fitted on them must be the exact linear-Gaussian
posterior of those rows.
"""

import numpy as np

from vtcd.estimation.measured import Channel, Measured
from vtcd.estimation.padmap import MapProblem, MapSettings, estimate_map

from .test_padmap_toy import ToyForward, assert_exact_posterior, kernel

SENSITIVE_AT, SENSITIVE_HALF_WIDTH = 16.0, 1.0   # m, wheel position of the bump s


def far_kernel(xi):
    """Far field of a pad at xi = x_wheel - x_pad behind the wheel (xi > 0)."""
    return np.where(xi > 0, 2e-4 * np.sin(2 * np.pi * xi / 17.0) * np.exp(-xi / 40.0), 0.0)


def sensitivity(x_wheel):
    u = (x_wheel - SENSITIVE_AT) / SENSITIVE_HALF_WIDTH
    return np.maximum(0.0, 1.0 - u**2)


class FarFieldToy(ToyForward):
    def design(self, w):
        xw = self.x[:, None] + self.wheel_x[w]
        xi = xw - self.pad_x[None, :]
        return kernel(xi) + sensitivity(xw) * far_kernel(xi)


def _case(seed=5, sigma=2e-7):
    fw = FarFieldToy()
    rng = np.random.default_rng(seed)
    truth = fw.k0 * np.exp(0.15 * rng.standard_normal(fw.pad_x.size))
    clean = fw.response(truth)[0]
    chans = [Channel("rail_displacement_z", w, "left") for w in (1, 2, 3, 4)]
    y = {c.name: clean[:, c.wheelset - 1, 0] + sigma * rng.standard_normal(fw.x.size)
         for c in chans}
    return fw, truth, chans, Measured(fw.x, y, chans, "toy"), sigma


def _map(limit, seed=5):
    fw, truth, chans, meas, sigma = _case(seed)
    settings = MapSettings(damping=0.0, tol=0.01, far_field_limit=limit)
    prob = MapProblem(fw, "pad.stiffness_z", meas, sigma=sigma, settings=settings)
    return fw, truth, chans, meas, sigma, prob, estimate_map(prob)


def _z_rms(pm, truth):
    z = (pm.log_k - np.log(truth[pm.pad_index])) / np.sqrt(np.diag(pm.cov))
    return float(np.sqrt(np.mean(z**2)))


def test_the_far_field_records_mislead_the_unchecked_map():
    """Without the check the first step fits worse and the map stays at the uniform start
    with a posterior sd a seventh of its error (the failure the check mends)."""
    *_, truth, _, _, _, _, pm = _map(float("inf"))
    assert pm.fit_rows.all()
    assert _z_rms(pm, truth) > 3.0


def test_the_far_field_records_are_found_and_left_out():
    fw, truth, chans, meas, sigma, prob, pm = _map(0.3)
    n = fw.x.size
    span = prob.settings.far_field_span * fw.pad_spacing
    for i, c in enumerate(chans):
        xw = fw.x + fw.wheel_x[c.wheelset - 1]
        left_out = ~pm.fit_rows[i * n:(i + 1) * n]
        bump = np.abs(xw - SENSITIVE_AT) < SENSITIVE_HALF_WIDTH
        # only records in the bump (widened by the span) are left out ...
        assert not np.any(left_out & (np.abs(xw - SENSITIVE_AT) > SENSITIVE_HALF_WIDTH + span
                                      + 1e-9))
        # ... and in the bump's core, where the far field is not small, all are
        core = np.abs(xw - SENSITIVE_AT) < 0.5 * SENSITIVE_HALF_WIDTH
        assert np.all(left_out[core])
        if not bump.any():
            assert not left_out.any()
    # the map is the exact linear-Gaussian posterior of the rows it kept
    assert_exact_posterior(fw, prob, pm, chans, meas.values, sigma, rows=pm.fit_rows)
    assert 0.7 < _z_rms(pm, truth) < 1.3
