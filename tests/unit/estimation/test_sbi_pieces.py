"""Summary features, the noise estimate and the simulation bank (with a stand-in forward model)."""

from types import SimpleNamespace

import numpy as np
import pytest
import xarray as xr

from vtcd.errors import VtcdError
from vtcd.estimation.bank import Bank, Prior, default_prior
from vtcd.estimation.sbi import (_round_seed, actual_moments, in_region, refined_region,
                                 region_notes)
from vtcd.estimation.summaries import NAMES, channel_features, noise_from_differences
from vtcd.fields import make_marginal

DX, SPACING = 0.0417, 0.65


def test_noise_from_fourth_differences():
    """White noise of sd 1 on a smooth record (pad-passing sine of amplitude 40): the
    estimate is the noise's sd within sampling error."""
    rng = np.random.default_rng(0)
    x = np.arange(5000) * DX
    smooth = 40.0 * np.sin(2 * np.pi * x / SPACING)
    est = noise_from_differences(smooth + rng.standard_normal(x.size))
    assert est == pytest.approx(1.0, rel=0.05)
    # the sine's own leak: RMS 40/sqrt(2) times (2 sin(pi dx / wavelength))^4 / sqrt(70),
    # 0.087, adding 0.4 % to a unit noise in quadrature
    leak = 40 / np.sqrt(2) * (2 * np.sin(np.pi * DX / SPACING)) ** 4 / np.sqrt(70)
    assert noise_from_differences(smooth) == pytest.approx(leak, rel=0.01)


def test_pad_passing_power_lands_in_its_band():
    dx = SPACING / 16                       # whole periods of both waves on the record
    x = np.arange(192 * 16) * dx
    z0 = np.zeros_like(x)
    pad_wave = np.sin(2 * np.pi * x / SPACING)[None]
    long_wave = np.sin(2 * np.pi * x / (12 * SPACING))[None]
    i_pad = NAMES.index("ln_power_d_0.7-1.5")
    i_long = NAMES.index("ln_power_d_8-inf")
    fp, fl = channel_features(pad_wave, z0, dx, SPACING)[0], \
        channel_features(long_wave, z0, dx, SPACING)[0]
    assert fp[i_pad] - fp[i_long] > 5 and fl[i_long] - fl[i_pad] > 5
    # the level is the mean of d; the spread its std
    f = channel_features(pad_wave + 2.0, z0, dx, SPACING)[0]
    assert f[NAMES.index("level_d")] == pytest.approx(2.0, abs=1e-3)
    assert np.exp(f[NAMES.index("ln_std_d")]) == pytest.approx(np.sqrt(0.5), rel=1e-3)


def test_actual_moments_of_eq18_families():
    for kind in ("normal", "lognormal", "uniform"):
        m = make_marginal(kind, 4e7, 0.2)
        mean, cv = actual_moments(np.array([("normal", "lognormal", "uniform").index(kind)]),
                                  np.array([4e7]), np.array([0.2]),
                                  ("normal", "lognormal", "uniform"))
        assert mean[0] == pytest.approx(m.mean(), rel=1e-3)
        assert cv[0] == pytest.approx(m.std() / m.mean(), rel=2e-3)


class _Forward:
    """Stands in for vtcd.estimation.forward.Forward: one channel, the response is the
    field's values at 50 records (enough for the bank's bookkeeping)."""

    pad_spacing = SPACING

    def __init__(self):
        self.pad_x = np.arange(60) * SPACING
        self.calls = 0
        self.config = SimpleNamespace(replace=lambda **kw: SimpleNamespace(
            to_toml=lambda: "[line]\nlength = 30\n"))

    def nominal(self, key):
        return 4e7

    def simulate(self, key, values):
        self.calls += 1
        v = np.asarray(values)[:, :50, None, None]
        ds = xr.Dataset({"rail_displacement_z": (("sample", "time", "wheelset", "side"), v),
                         "wheel_rail_force_z": (("sample", "time", "wheelset", "side"), -v),
                         "run_status": (("sample",), np.zeros(v.shape[0], int))},
                        coords={"wheelset": [1], "side": ["left"]})
        return ds


def test_bank_is_reused_and_resumed_without_new_simulations(tmp_path):
    fw = _Forward()
    bank = Bank(fw, "pad.stiffness_z", default_prior(4e7), tmp_path, batch=8)
    bank.ensure(20)
    assert bank.size() == 20 and fw.calls == 3
    again = Bank(fw, "pad.stiffness_z", default_prior(4e7), tmp_path, batch=8)
    again.ensure(20)
    assert fw.calls == 3 and again.n_new == 0           # all from disk
    again.ensure(28)                                    # grown by the missing members only
    assert fw.calls == 4 and again.n_new == 8
    got = again.load(28)
    # member i is the same whoever draws it: its stored field equals a fresh draw
    th, field = Bank(fw, "pad.stiffness_z", default_prior(4e7), tmp_path / "x").member(13)
    assert got["rail_displacement_z_w1_left"][13] == pytest.approx(field[:50], rel=1e-6)
    assert got["cv"][13] == pytest.approx(th["cv"])
    # a different prior is a different bank
    other = Bank(fw, "pad.stiffness_z", Prior(mean=(3e7, 5e7)), tmp_path)
    assert other.folder != again.folder and other.size() == 0


def test_prior_checks_its_ranges():
    with pytest.raises(VtcdError, match="cv"):
        Prior(mean=(2e7, 6e7), cv=(0.1, 0.6))
    with pytest.raises(VtcdError, match="mean"):
        Prior(mean=(6e7, 2e7))


def test_a_further_round_draws_in_the_posteriors_box_widened_within_the_prior(tmp_path):
    prior = default_prior(4e7)
    draws = np.array([[3.9e7, 0.05, 0.2], [4.1e7, 0.07, 0.6]])
    kept = np.array([[3.8e7, 0.04, 0.0], [4.0e7, 0.06, 1.0]])
    got = {"draws": draws, "near_theta": kept}
    box = refined_region(prior, got, widen=0.5)
    assert box.mean == pytest.approx((3.65e7, 4.25e7))     # 3.8-4.1e7 widened by 0.15e7
    assert box.cv == pytest.approx((0.03, 0.085))         # the prior's lower edge holds
    assert box.correlation_length == pytest.approx((0.0, 1.5))
    assert box.families == prior.families
    members = {"mean": np.array([3.7e7, 3.6e7, 4.2e7]), "cv": np.array([0.05, 0.05, 0.09]),
               "correlation_length": np.array([1.0, 1.0, 1.0])}
    assert in_region(members, box).tolist() == [True, False, False]
    # the round's members are drawn inside the box, from streams of their own
    fw = _Forward()
    rb = Bank(fw, "pad.stiffness_z", box, tmp_path, seed=_round_seed(0, 1), batch=8)
    rb.ensure(8)
    new = rb.load(8)
    assert in_region(new, box).all()
    first = Bank(fw, "pad.stiffness_z", prior, tmp_path, seed=0).member(0)[1]
    assert not np.allclose(rb.member(0)[1] / rb.member(0)[1].mean(), first / first.mean(),
                           rtol=1e-3)


def test_a_posterior_cut_by_the_rounds_box_is_noted():
    prior = default_prior(4e7)
    box = Prior(mean=(3.5e7, 4.5e7), cv=(0.03, 0.1), correlation_length=(0.0, 2.0))
    w = np.full(100, 0.01)
    inside = np.column_stack([np.linspace(3.8e7, 4.2e7, 100), np.linspace(0.04, 0.06, 100),
                              np.linspace(0.0, 1.0, 100)])
    assert region_notes(prior, box, inside, w) == []      # the cv and L_c at the prior's edge
    cut = inside.copy()
    cut[:, 0] = np.linspace(4.3e7, 4.5e7, 100)
    (note,) = region_notes(prior, box, cut, w)
    assert "mean" in note and "--rounds" in note
