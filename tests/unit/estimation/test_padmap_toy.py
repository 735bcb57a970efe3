"""The Gauss-Newton map on a linear toy forward model whose posterior is known exactly.

The toy response under each wheel is y = b(x) + sum_j h(x_wheel - x_j) ln(k_j / k0) with a
compactly supported kernel h inside the influence window: linear in ln k, so the coloured
finite-difference Jacobian is exact, Gauss-Newton converges in one step and the posterior is
the linear-Gaussian one, N(theta_p + (J'WJ + P)^-1 J'W (y - J theta_p ...), (J'WJ + P)^-1).
"""

import numpy as np
import pytest
import xarray as xr

from vtcd.estimation.measured import Channel, Measured
from vtcd.estimation.padmap import MapProblem, MapSettings, estimate_map


def kernel(xi):
    return 1e-4 * np.maximum(0.0, 1.0 - ((xi - 1.0) / 2.5) ** 2) ** 2


class ToyForward:
    pad_spacing, length, speed, k0 = 0.65, 12.0, 80.0, 4e7
    wheel_x = np.array([10.0, 7.5, -7.5, -10.0])
    config_text = cache_key = "toy"

    def __init__(self):
        self.pad_x = np.arange(-16.0, 30.0, self.pad_spacing)
        self.x = np.arange(0.0, self.length + 1e-9, 0.05)

    def record_x(self):
        return self.x

    def nominal(self, key):
        return self.k0

    def design(self, w):
        return kernel(self.x[:, None] + self.wheel_x[w] - self.pad_x[None, :])

    def response(self, values):
        th = np.log(np.atleast_2d(values) / self.k0)
        out = np.empty((th.shape[0], self.x.size, 4, 2))
        for w in range(4):
            y = th @ self.design(w).T + 1e-3 * np.sin(self.x / 3.0)   # + an "irregularity"
            out[:, :, w, :] = y[:, :, None]
        return out

    def simulate(self, key, values, progress=False):
        r = self.response(values)
        dims = ("sample", "time", "wheelset", "side")
        return xr.Dataset({"rail_displacement_z": (dims, r), "wheel_rail_force_z": (dims, r),
                           "run_status": (("sample",), np.zeros(r.shape[0], int))},
                          coords={"wheelset": [1, 2, 3, 4], "side": ["left", "right"]})


def test_map_equals_the_exact_linear_gaussian_posterior():
    fw = ToyForward()
    rng = np.random.default_rng(5)
    truth = fw.k0 * np.exp(0.15 * rng.standard_normal(fw.pad_x.size))
    sigma = 2e-6
    clean = fw.response(truth)[0]
    chans = [Channel("rail_displacement_z", w, "left") for w in (1, 2, 3, 4)]
    y = {c.name: clean[:, c.wheelset - 1, 0] + sigma * rng.standard_normal(fw.x.size)
         for c in chans}
    meas = Measured(fw.x, y, chans, "toy")
    settings = MapSettings(damping=0.0, tol=0.01)   # plain Gauss-Newton, run to convergence
    prob = MapProblem(fw, "pad.stiffness_z", meas, sigma=sigma, settings=settings)
    pm = estimate_map(prob)
    assert_exact_posterior(fw, prob, pm, chans, y, sigma)
    # and the truth lies inside the posterior: standardised errors of unit RMS
    z = (pm.log_k - np.log(truth[pm.pad_index])) / np.sqrt(np.diag(pm.cov))
    assert 0.7 < np.sqrt(np.mean(z**2)) < 1.3


def assert_exact_posterior(fw, prob, pm, chans, values, sigma, rows=None):
    """The map equals the closed-form linear-Gaussian posterior over the same unknowns (the
    active pads) with the same prior, from the record rows ``rows`` (default all): its mean to
    within 2 % of a posterior sd (the stopping rule leaves a step under 1 %; the stored
    responses are float32), its covariance to 1 %."""
    act = prob.active
    rows = slice(None) if rows is None else rows
    J = np.vstack([fw.design(c.wheelset - 1)[:, act] for c in chans])[rows]
    base = np.concatenate([fw.response(np.full(fw.pad_x.size, fw.k0))[0][:, c.wheelset - 1, 0]
                           for c in chans])
    r = (np.concatenate([values[c.name] for c in chans]) - base)[rows]
    p_inv = np.where(prob.passed, 1 / prob.settings.prior_sd**2, 1 / prob.settings.edge_sd**2)
    A = J.T @ J / sigma**2 + np.diag(p_inv)
    post_mean = np.log(fw.k0) + np.linalg.solve(A, J.T @ r / sigma**2)
    post_cov = np.linalg.inv(A)
    keep = np.flatnonzero(prob.reported)
    sd = np.sqrt(np.diag(post_cov))[keep]
    assert np.max(np.abs(pm.log_k - post_mean[keep]) / sd) < 0.02
    np.testing.assert_allclose(pm.cov, post_cov[np.ix_(keep, keep)], rtol=1e-2,
                               atol=1e-3 * post_cov.max())


def test_colouring_keeps_perturbed_pads_apart():
    fw = ToyForward()
    chans = [Channel("rail_displacement_z", 1, "left")]
    meas = Measured(fw.x, {chans[0].name: np.zeros(fw.x.size)}, chans, "toy")
    prob = MapProblem(fw, "pad.stiffness_z", meas, sigma=1e-6)
    lo, hi = prob.settings.window
    assert prob.colours * fw.pad_spacing >= hi - lo
    # pads no measured wheel passes are not unknowns at all (wheelset 1 alone here); the
    # passed ones within edge_margin of the passed stretch's ends are fitted, not reported
    passed_x = fw.pad_x[prob.active[prob.passed]]
    w1 = fw.wheel_x[0]
    assert passed_x.min() >= w1 - 1e-9 and passed_x.min() < w1 + fw.pad_spacing
    assert passed_x.max() <= fw.length + w1 + 1e-9
    reported_x = fw.pad_x[prob.active[prob.reported]]
    assert reported_x.min() >= w1 + prob.settings.edge_margin - 1e-9
    assert reported_x.max() <= fw.length + w1 - prob.settings.edge_margin + 1e-9
    with pytest.raises(Exception, match="one --noise value"):
        MapProblem(fw, "pad.stiffness_z", Measured(fw.x, {
            "rail_displacement_z_w1_left": np.zeros(fw.x.size),
            "wheel_rail_force_z_w1_left": np.zeros(fw.x.size)},
            [Channel("rail_displacement_z", 1, "left"), Channel("wheel_rail_force_z", 1, "left")]),
            sigma=1e-6)


def test_one_wheelset_maps_only_the_pads_it_passes():
    """With the channels of wheelset 1 alone, the map's unknowns are the pads wheelset 1 runs
    over (not those only the other wheelsets pass, which the data cannot see) and the map is
    the exact linear-Gaussian posterior over them."""
    fw = ToyForward()
    rng = np.random.default_rng(8)
    truth = fw.k0 * np.exp(0.15 * rng.standard_normal(fw.pad_x.size))
    sigma = 2e-6
    clean = fw.response(truth)[0]
    chans = [Channel("rail_displacement_z", 1, side) for side in ("left", "right")]
    y = {c.name: clean[:, 0, 0] + sigma * rng.standard_normal(fw.x.size) for c in chans}
    prob = MapProblem(fw, "pad.stiffness_z", Measured(fw.x, y, chans, "toy"), sigma=sigma,
                      settings=MapSettings(damping=0.0, tol=0.01))
    pm = estimate_map(prob)
    w1, margin = fw.wheel_x[0], prob.settings.edge_margin
    # the pads wheelset 1 approaches and leaves within the record
    assert pm.pad_x.min() >= w1 + margin - 1e-9
    assert pm.pad_x.max() <= fw.length + w1 - margin + 1e-9
    assert pm.pad_x.min() < w1 + margin + fw.pad_spacing
    assert pm.pad_x.max() > fw.length + w1 - margin - fw.pad_spacing
    act = prob.active
    J = np.vstack([fw.design(0)[:, act]] * 2)
    base = np.tile(fw.response(np.full(fw.pad_x.size, fw.k0))[0][:, 0, 0], 2)
    r = np.concatenate([y[c.name] for c in chans]) - base
    p_inv = np.where(prob.passed, 1.0, 1 / prob.settings.edge_sd**2)
    A = J.T @ J / sigma**2 + np.diag(p_inv)
    post_mean = np.log(fw.k0) + np.linalg.solve(A, J.T @ r / sigma**2)
    keep = np.flatnonzero(prob.reported)
    sd = np.sqrt(np.diag(np.linalg.inv(A)))[keep]
    assert np.max(np.abs(pm.log_k - post_mean[keep]) / sd) < 0.02
    assert np.all(np.isfinite(np.diag(pm.cov_likelihood)))
    z = (pm.log_k - np.log(truth[pm.pad_index])) / np.sqrt(np.diag(pm.cov))
    assert 0.7 < np.sqrt(np.mean(z**2)) < 1.3


def test_reported_information_is_the_marginal_likelihood_of_a_linear_model():
    """Linear model y = J u + e: whatever the linearisation point u0, the data's information
    vector is J'W y, and the reported pads' (H, b) are those of their marginal likelihood,
    the other pads (with their prior) integrated out: H_r^-1 = [(J'WJ + P_n)^-1]_rr and
    H_r^-1 b_r = [(J'WJ + P_n)^-1 (J'W y + P_n theta_p)]_r."""
    from vtcd.estimation.padmap import reported_information

    rng = np.random.default_rng(4)
    n, n_obs = 10, 40
    J = rng.standard_normal((n_obs, n))
    w = rng.uniform(0.5, 2.0, n_obs)
    y = rng.standard_normal(n_obs)
    H = J.T @ (w[:, None] * J)
    theta_p = np.full(n, 0.3)
    p_inv = np.full(n, 0.25)
    reported = np.zeros(n, bool)
    reported[2:8] = True
    u0 = rng.standard_normal(n)
    g = J.T @ (w * (y - J @ u0)) - p_inv * (u0 - theta_p)
    Hr, br = reported_information(H, g, u0, theta_p, p_inv, reported)
    Pn = np.diag(np.where(reported, 0.0, p_inv))
    full_cov = np.linalg.inv(H + Pn)
    full_mean = full_cov @ (J.T @ (w * y) + Pn @ theta_p)
    np.testing.assert_allclose(np.linalg.inv(Hr), full_cov[2:8, 2:8], rtol=1e-10)
    np.testing.assert_allclose(np.linalg.solve(Hr, br), full_mean[2:8], rtol=1e-10)
