"""Blind-check metrics against closed forms."""

import numpy as np
import pytest

from vtcd.estimation.check import draw_truth, pdf_metrics
from vtcd.fields import make_marginal


def test_wasserstein_and_entropy_of_two_normals():
    """W1 between N(m1, s) and N(m2, s) is |m1 - m2|; H(N(., s2)) - H(N(., s1)) = ln(s2/s1)."""
    a = make_marginal("normal", 4e7, 0.1)
    x = np.linspace(2e7, 6e7, 2001)
    shifted = make_marginal("normal", 4.2e7, 0.1 * 4e7 / 4.2e7)
    m = pdf_metrics(x, shifted.pdf(x), a)
    assert m["wasserstein_1"] == pytest.approx(2e6, rel=1e-3)
    assert m["entropy_difference"] == pytest.approx(0.0, abs=1e-4)
    wider = make_marginal("normal", 4e7, 0.15)
    x = np.linspace(1e7, 7e7, 3001)
    assert pdf_metrics(x, wider.pdf(x), a)["entropy_difference"] == pytest.approx(np.log(1.5),
                                                                                  abs=1e-3)


def test_truths_come_from_the_broad_prior():
    rng = np.random.default_rng(0)
    t = [draw_truth(rng) for _ in range(50)]
    assert {x["distribution"] for x in t} == {"normal", "lognormal", "uniform"}
    assert all(2e7 <= x["mean"] <= 6e7 and 0.03 <= x["cv"] <= 0.3 and
               0 <= x["correlation_length"] <= 5 for x in t)


def test_another_targets_truths_span_the_same_fractions_of_its_nominal_value():
    from vtcd.estimation.check import MEAN_FRACTIONS, PRIOR

    assert tuple(f * 4e7 for f in MEAN_FRACTIONS) == pytest.approx(PRIOR["mean"])
    rng = np.random.default_rng(1)
    cam = (MEAN_FRACTIONS[0] * 2.4e8, MEAN_FRACTIONS[1] * 2.4e8)
    t = [draw_truth(rng, cam) for _ in range(50)]
    assert all(1.2e8 <= x["mean"] <= 3.6e8 for x in t)
    assert max(x["mean"] for x in t) > 3e8 and min(x["mean"] for x in t) < 1.6e8


def test_score_gives_the_maps_errors_in_reported_sd_and_the_far_field_records():
    """Two CAM values 1 sd above and 2 sd below the line's own: standardised RMS sqrt(5/2);
    the far-field count is the last iteration's."""
    from types import SimpleNamespace

    from vtcd.estimation.check import score

    truth = {"distribution": "normal", "mean": 1.5e8, "cv": 0.2, "correlation_length": 0.0}
    marg = make_marginal("normal", 1.5e8, 0.2)
    x = np.linspace(0.5e8, 2.5e8, 2001)
    values = {"mean": 1.5e8, "cv": 0.2, "mean_interval_90": [1.4e8, 1.6e8],
              "cv_interval_90": [0.1, 0.3], "family": "normal", "n_simulations": 1,
              "wall_time_s": 0.0, "history": [{"far_field_records": 3},
                                              {"far_field_records": 7}]}
    arrays = {"pdf_x": x, "pdf": marg.pdf(x), "pad_x": np.array([0.0, 0.65]),
              "cam_stiffness_z": np.array([1.1e8, 1.6e8]),
              "cam_stiffness_z_std": np.array([1e7, 2e7])}
    res = SimpleNamespace(values=values, arrays=arrays, target="cam.stiffness_z")
    out = score(res, truth, np.array([0.0, 0.65, 1.3]), np.array([1e8, 2e8, 3e8]))
    assert out["pad_z_rms"] == pytest.approx(np.sqrt(2.5))
    assert out["pad_rmse"] == pytest.approx(np.sqrt((0.1**2 + 0.2**2) / 2))
    assert out["far_field_records"] == 7
