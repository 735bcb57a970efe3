"""Estimation on the coupled model: cases whose answer is known (short lines, small batches)."""

import json

import numpy as np
import pytest

from vtcd.estimation.api import estimate
from vtcd.estimation.forward import build_forward, load_config
from vtcd.estimation.measured import export_measured, read_measured

SHORT = ["line.length=12", "line.run_in=10", "irregularity.spectrum=none", "run.seed=4"]


def _measure(tmp_path, settings, variable="rail_displacement_z", noise=0.0, seed=0):
    """A synthetic measurement: the model's own response to its sample-0 field, exported
    through the measured CSV and read back (with optional white noise)."""
    fw = build_forward(load_config(None, settings))
    truth = fw.truth_fields()["pad.stiffness_z"][0]
    ds = fw.simulate("pad.stiffness_z", truth[None]).isel(sample=0)
    m = read_measured(export_measured(ds, tmp_path / "m.csv", [variable]))
    rng = np.random.default_rng(seed)
    for n in m.values:
        m.values[n] = m.values[n] + noise * rng.standard_normal(m.x.size)
    return fw, truth, m


@pytest.mark.slow
def test_map_recovers_the_noise_free_truth_pad_by_pad(tmp_path):
    """Without irregularity and noise the response is the pads' alone: the Gauss-Newton map
    must return the truth on every pad a wheel passes (sub-percent: the finite-difference
    Jacobian and its 13 m window are the only approximations)."""
    settings = SHORT + ["random.pad.stiffness_z.cv=0.15"]
    fw, truth, m = _measure(tmp_path, settings)
    res = estimate(m, None, assignments=[s for s in settings if not s.startswith("random")],
                   cache_dir=tmp_path / "cache")
    a = res.arrays
    idx = np.searchsorted(fw.pad_x, a["pad_x"] - 1e-9)
    err = a["pad_stiffness_z"] / truth[idx] - 1
    assert np.median(np.abs(err)) < 0.002
    assert np.sqrt(np.mean(err**2)) < 0.02      # the first pads, seen by one wheel only
    assert res.values["n_simulations"] > 20
    # the fit leaves (almost) nothing of the response to the pads
    pc = res.values["predictive_check"]["rail_displacement_z"]
    assert pc["rms_vs_map"] < 0.02 * pc["rms_vs_uniform_pads"]


@pytest.mark.slow
def test_paper_method_returns_its_generator(tmp_path):
    """The paper's method where its assumptions hold (truth drawn from the generator) returns
    the generator's CV; fed a generator CV of half the truth it returns that half: the weights
    of eq. 16 choose among the generator's own draws (prior dominance)."""
    settings = SHORT[:-1] + ["line.length=30", "run.seed=9", "random.pad.stiffness_z.cv=0.12"]
    _, _, m = _measure(tmp_path, settings)
    base = [s for s in settings if not s.startswith("random")]
    kw = dict(assignments=base, method="paper", n_samples=8, segments=3, diagnose=False,
              cache_dir=tmp_path / "c")
    right = estimate(m, None, generator_cv=0.12, **kw).values
    wrong = estimate(m, None, generator_cv=0.06, **kw).values
    assert right["cv"] == pytest.approx(0.12, rel=0.25)
    assert wrong["cv"] == pytest.approx(0.06, rel=0.25)    # the truth is 0.12


@pytest.mark.slow
def test_cli_run_export_and_estimate_json(tmp_path):
    from click.testing import CliRunner

    from vtcd.cli import cli

    r = CliRunner()
    sets = sum((["--set", s] for s in SHORT + ["random.pad.stiffness_z.cv=0.1"]), [])
    out = r.invoke(cli, ["run", "-o", str(tmp_path / "r.nc"), "--quiet", "--export-measured",
                         str(tmp_path / "m.csv"), *sets])
    assert out.exit_code == 0, out.output
    est = r.invoke(cli, ["estimate", str(tmp_path / "m.csv"), *sets, "--json", "--channel",
                         "rail_displacement_z_w1_left", "--channel", "rail_displacement_z_w4_right",
                         "--cache", str(tmp_path / "c"), "-o", str(tmp_path / "e.nc")])
    assert est.exit_code == 0, est.output
    d = json.loads(est.stdout)
    for key in ("method", "family", "family_probabilities", "mean", "cv", "correlation_length",
                "mean_interval_90", "cv_interval_90", "mean_eq18_interval_90",
                "cv_eq18_interval_90", "pdf_x", "pdf", "pad_x", "pad_stiffness_z",
                "pad_stiffness_z_std", "n_simulations", "wall_time_s", "prior"):
        assert key in d
    assert d["mean_interval_90"][0] < d["mean"] < d["mean_interval_90"][1]
    # the truth's own random table was given: the note says how the map method uses it
    assert 'note: CONFIG\'s [random."pad.stiffness_z"] table' in est.stderr
    assert d["prior"]["centre"] == pytest.approx(4e7)
    # wheelsets 1 and 4 only: the map holds the pads those two pass, nothing between
    wx = build_forward(load_config(None, SHORT)).wheel_x
    px = np.asarray(d["pad_x"])
    assert np.all((px >= wx[3] - 1e-9) & (px <= 12 + wx[3] + 1e-9)
                  | (px >= wx[0] - 1e-9) & (px <= 12 + wx[0] + 1e-9))
    bad = r.invoke(cli, ["estimate", str(tmp_path / "m.csv"), "--set", "line.length=200"])
    assert bad.exit_code != 0


SBI_LINE = ["line.length=12", "line.run_in=10", "run.seed=4"]


@pytest.mark.integration
def test_sbi_on_the_coupled_model_reuses_its_bank(tmp_path):
    """A short line, a small bank: the result carries every field, the added noise is found,
    the mean lands near the truth (the prior spans +-50 %), and a second estimate from the
    same configuration simulates nothing new and returns the same posterior."""
    truth = SBI_LINE + ["random.pad.stiffness_z.cv=0.15", "pad.stiffness_z=3.2e7"]
    _, field, m = _measure(tmp_path, truth, noise=1e-5, seed=3)
    kw = dict(assignments=SBI_LINE + ["pad.stiffness_z=4e7"], method="sbi",
              cache_dir=tmp_path / "cache", n_simulations=48)
    first = estimate(m, None, **kw)
    v = first.values
    assert v["n_simulations"] == 49 and v["n_new_simulations"] == 49
    for key in ("mean_interval_90", "cv_interval_90", "correlation_length_interval_90"):
        lo, hi = v[key]
        assert lo <= v[key.replace("_interval_90", "")] <= hi
    assert sum(v["family_probabilities"].values()) == pytest.approx(1.0)
    assert v["noise_sigma"]["rail_displacement_z"] == pytest.approx(1e-5, rel=0.2)
    assert v["mean"] == pytest.approx(field.mean(), rel=0.15)
    assert np.trapezoid(first.arrays["pdf"], first.arrays["pdf_x"]) == pytest.approx(1, abs=1e-2)
    again = estimate(m, None, **kw).values
    assert again["n_new_simulations"] == 0
    assert again["mean"] == v["mean"] and again["cv_interval_90"] == v["cv_interval_90"]


def test_a_further_sbi_round_simulates_in_the_posteriors_box(tmp_path):
    """rounds=2: 40 members drawn in the box of the first posterior (inside the prior), the
    inference repeated on them and the bank's members in the box; resumed, nothing new."""
    truth = SBI_LINE + ["random.pad.stiffness_z.cv=0.15", "pad.stiffness_z=3.2e7"]
    _, field, m = _measure(tmp_path, truth, noise=1e-5, seed=3)
    kw = dict(assignments=SBI_LINE + ["pad.stiffness_z=4e7"], method="sbi",
              cache_dir=tmp_path / "cache", n_simulations=48, rounds=2, round_simulations=40)
    v = estimate(m, None, **kw).values
    assert v["n_simulations"] == 89 and v["n_new_simulations"] == 89
    (box,) = v["round_regions"]
    assert 2e7 <= box["mean"][0] < box["mean"][1] <= 6e7
    assert box["mean"][0] <= v["mean"] <= box["mean"][1]
    assert 0.03 <= box["cv"][0] <= v["cv"] <= box["cv"][1] <= 0.3
    assert v["mean"] == pytest.approx(field.mean(), rel=0.15)
    again = estimate(m, None, **kw).values
    assert again["n_new_simulations"] == 0 and again["mean"] == v["mean"]


@pytest.mark.slow
def test_cam_distribution_under_noise_from_a_map_the_slab_smooths(tmp_path):
    """30 m, CAM normal CV 0.1 per pad position, 5 % white noise on the 8 rail-displacement
    channels: the per-position CAM is not resolved through the slab, but the information-form
    hierarchical step must still return the generator's CV and mean inside its 90 % intervals
    and the line's own CV within 20 % (the moments returned CV 0.05 with interval 0-0.28 on
    such a case); the reported map (each value's posterior under the estimate) closer to the
    truth than the line's mean is (RMSE below 0.6 of the line's own CV; measured 0.36)."""
    base = ["line.length=30", "run.seed=7", "random=none"]
    fw = build_forward(load_config(None, base + ["random.cam.stiffness_z.cv=0.1"]))
    truth = fw.truth_fields()["cam.stiffness_z"][0]
    ds = fw.simulate("cam.stiffness_z", truth[None]).isel(sample=0)
    m = read_measured(export_measured(ds, tmp_path / "m.csv", ["rail_displacement_z"]))
    rng = np.random.default_rng(1)
    for n, v in m.values.items():
        m.values[n] = v + 0.05 * np.std(v) * rng.standard_normal(v.size)
    res = estimate(m, None, assignments=base, target="cam.stiffness_z",
                   cache_dir=tmp_path / "cache")
    v, a = res.values, res.arrays
    seen = truth[np.searchsorted(fw.pad_x, a["pad_x"] - 1e-9)]
    generator = fw.nominal("cam.stiffness_z")
    assert v["mean_interval_90"][0] < generator < v["mean_interval_90"][1]
    assert v["cv_interval_90"][0] < 0.1 < v["cv_interval_90"][1]
    assert v["cv"] == pytest.approx(seen.std() / seen.mean(), rel=0.2)
    rmse = np.sqrt(np.mean((a["cam_stiffness_z"] / seen - 1) ** 2))
    assert rmse < 0.6 * seen.std() / seen.mean()


@pytest.mark.slow
def test_cam_map_converges_on_a_noise_free_case(tmp_path):
    """The CAM under the slab, noise-free and without irregularity: the map (adaptive damping,
    the wider window) must reproduce the CAM field under the record, and the hierarchical step
    its mean and CV (against the seen pads' own values: what the data can tell).

    What the rail cannot see: every slab Gauss point takes its nearest pad's CAM value and the
    slab is stiff, so a pattern alternating from pad to pad is smoothed away (on this 12 m line
    it was left at +-3 %); the map is compared pad by pad after averaging neighbours, which
    removes that one pattern, and its raw errors must alternate in sign."""
    settings = SHORT + ["random=none", "random.cam.stiffness_z.cv=0.2"]
    fw = build_forward(load_config(None, settings))
    truth = fw.truth_fields()["cam.stiffness_z"][0]
    ds = fw.simulate("cam.stiffness_z", truth[None]).isel(sample=0)
    m = read_measured(export_measured(ds, tmp_path / "m.csv", ["rail_displacement_z"]))
    res = estimate(m, None, assignments=SHORT + ["random=none"], target="cam.stiffness_z",
                   cache_dir=tmp_path / "cache")
    a, v = res.arrays, res.values
    seen = truth[np.searchsorted(fw.pad_x, a["pad_x"] - 1e-9)]
    err = a["cam_stiffness_z"] / seen - 1
    pair = lambda z: 0.5 * (z[1:] + z[:-1])  # noqa: E731
    smooth_err = pair(a["cam_stiffness_z"]) / pair(seen) - 1
    assert np.median(np.abs(smooth_err)) < 0.01, smooth_err
    assert np.sqrt(np.mean(smooth_err**2)) < 0.03, smooth_err   # the ends: one wheel only
    alternating = np.mean(np.sign(err[1:]) != np.sign(err[:-1]))
    assert np.sqrt(np.mean(err**2)) < 0.01 or alternating > 0.8, err
    assert v["mean"] == pytest.approx(seen.mean(), rel=0.01)
    assert v["cv"] == pytest.approx(seen.std() / seen.mean(), rel=0.1)
    assert v["iterations"] >= 3


@pytest.mark.integration
def test_a_sample_without_static_equilibrium_leaves_the_rest_of_its_batch(monkeypatch):
    """One sample of a batch whose static start fails (as a field on a kink of the two-point
    contact law did, at 1.3e-2 of the weight) comes back as NaN with run_status 2; the others
    are run and equal their run without it; a lone failing sample still raises."""
    from vtcd.coupled.simulation import Simulation
    from vtcd.errors import ModelError, StaticStallError

    fw = build_forward(load_config(None, SBI_LINE))
    rng = np.random.default_rng(2)
    values = 4e7 * np.exp(0.1 * rng.standard_normal((3, fw.pad_x.size)))
    alone = fw.simulate("pad.stiffness_z", values[[0, 2]])
    real = Simulation._static_newton
    calls = []

    def second_fails(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise ModelError("static initialisation stalled (test)")
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Simulation, "_static_newton", second_fails)
    ds = fw.simulate("pad.stiffness_z", values)
    assert ds["run_status"].values.tolist() == [0, 2, 0]
    force = ds["wheel_rail_force_z"].values
    assert np.all(np.isnan(force[1]))
    np.testing.assert_array_equal(force[[0, 2]], alone["wheel_rail_force_z"].values)
    calls.clear()
    calls.append(1)                      # the next call is the second: the lone sample fails
    with pytest.raises(StaticStallError, match="stalled"):
        fw.simulate("pad.stiffness_z", values[[1]])
