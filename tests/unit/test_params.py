"""Parameter sets: built-in values in SI, validation, overrides, files."""

import json

import numpy as np
import pytest

from vtcd.config import track_parameters
from vtcd.errors import ParameterError
from vtcd.params import builtin_names, load_set, parse_assignment


def test_builtin_track_set_holds_table_2_in_si(track_params):
    assert "seed-paper-slab-track" in builtin_names()
    # paper Table 2
    assert track_params["rail.youngs_modulus"] == 2.059e11
    assert track_params["rail.mass_per_length"] == 60.64
    assert track_params["pad.stiffness_z"] == 4.0e7
    assert track_params["pad.stiffness_y"] == 1.5e7
    assert track_params["cam.stiffness_z"] == 2.4e8
    assert track_params["cam.damping_y"] == 3.1e4
    # every key has a source
    assert set(track_params.sources) == set(track_params.values)


def test_json_has_groups_units_and_sources(track_params):
    doc = json.loads(track_params.to_json())
    assert doc["pad"]["stiffness_z"] == 4.0e7
    assert doc["units"]["pad.stiffness_z"] == "N/m"
    assert "Table 2" in doc["sources"]["rail.second_moment_y"]


def test_unknown_key_suggests_closest(track_params):
    with pytest.raises(ParameterError, match="did you mean pad.stiffness_z"):
        track_params.with_values({"pad.stifness_z": 4e7})


@pytest.mark.parametrize("key,value,hint", [
    ("pad.stiffness_z", 40.0, "MN/m"), ("pad.damping_z", 50.0, "kN s/m"),
    ("slab.length", 6450.0, "mm"), ("rail.youngs_modulus", 2.059e5, "MPa")])
def test_unit_slips_are_named(track_params, key, value, hint):
    with pytest.raises(ParameterError) as err:
        track_params.with_values({key: value})
    msg = str(err.value)
    assert key in msg and hint in msg and "plausible range" in msg and "\n" not in msg


def test_zero_damping_allowed_and_arrays_checked(track_params):
    assert track_params.with_values({"pad.damping_z": 0.0})["pad.damping_z"] == 0.0
    with pytest.raises(ParameterError, match="at index 2"):
        track_params.with_values({"pad.stiffness_z": np.array([4e7, 4e7, -1.0])})
    with pytest.raises(ParameterError, match="choose one of"):
        track_params.with_values({"rail.beam": "rayleigh"})


def test_set_assignments_and_user_file(tmp_path, track_params):
    assert parse_assignment("rail.beam=euler") == ("rail.beam", "euler")
    assert parse_assignment("pad.stiffness_z=3e7") == ("pad.stiffness_z", 3e7)
    over = track_parameters(None, ["pad.stiffness_z=3e7", "rail.beam=euler"])
    assert over["pad.stiffness_z"] == 3e7 and over.sources["rail.beam"] == "configuration"
    f = tmp_path / "soft.toml"
    f.write_text('name = "soft"\nkind = "track"\nbase = "seed-paper-slab-track"\n'
                 '[pad]\nstiffness_z = { value = 2.0e7, source = "my measurement" }\n')
    soft = load_set(f)
    assert soft["pad.stiffness_z"] == 2e7 and soft["pad.stiffness_y"] == 1.5e7
    with pytest.raises(ParameterError, match="no built-in parameter set"):
        load_set("seed-paper-slab-trak")
