"""The Section 4.1 study's cases: their random keys and means come from the track parameter set
the cases run on, not from numbers written into the study."""

import pytest

from vtcd.config import RunConfig
from vtcd.ensemble import EnsembleSpec
from vtcd.params import load_set
from vtcd.studies import section41 as S


@pytest.mark.parametrize("name", sorted(S.CASES))
def test_each_case_draws_around_the_nominal_value_of_its_track(name):
    case = S.CASES[name]
    config = RunConfig.from_text(S.case_toml(case))
    key = EnsembleSpec.from_config(config, 1).key(case.key)
    track = config.track_parameters()
    want = case.mean if case.mean is not None else track[case.key]
    assert key.mean == pytest.approx(want, rel=1e-12)
    assert key.table["distribution"] == case.distribution and key.table["cv"] == case.cv


def test_nominal_values_are_those_of_the_default_track_set():
    track = load_set(RunConfig().track.set)
    assert S.NOMINAL == {k: float(track[k]) for k in S.STUDY_KEYS}
    high = S.CASES["pad_lateral_lognormal_high"]
    assert high.mean == pytest.approx(S.HIGH_FACTOR * track["pad.stiffness_y"])
