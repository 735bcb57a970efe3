"""The run configuration: sections, defaults, --set, TOML round trip, and every bad input as a
one-line error naming the key."""

import pickle
import tomllib

import numpy as np
import pytest

from vtcd.config import RunConfig, as_config
from vtcd.errors import ParameterError, VtcdError


def load(tmp_path, text, name="c.toml", encoding="utf-8", bom=False):
    p = tmp_path / name
    data = text.encode(encoding)
    p.write_bytes((b"\xef\xbb\xbf" if bom else b"") + data)
    return RunConfig.load(p)


def test_contact_section_and_set_are_accepted(tmp_path):
    cfg = load(tmp_path, '[contact]\nfriction = 0.4\nwheel = "s1002"\n')
    assert cfg.contact.friction == 0.4
    assert RunConfig.load(None, ["contact.friction=0.45"]).contact.friction == 0.45
    assert RunConfig.load(None, ["contact.poisson_ratio=0.3"]).contact.poisson_ratio == 0.3


@pytest.mark.parametrize("text, match", [
    ("[run]\nsped = 80\n", r"\[run\] has no key 'sped'; did you mean speed"),
    ("[line]\nspeed = 70\n", r"\[line\] has no key 'speed'; 'speed' belongs in \[run\]"),
    ("speed = 70\n", r"'speed' is a key of \[run\]"),
    ("[runn]\nspeed = 70\n", r"unknown section \[runn\]"),
    ("[contact]\nfrition = 0.4\n", "did you mean friction"),
    ("[track]\npad.stifness_z = 3e7\n", "did you mean pad.stiffness_z"),
    ("[vehicle]\ncarbody.mas = 1\n", r"\[vehicle\] has no key 'carbody.mas'"),
    ('[random."pad.stiffness_z"]\ncv = 0.2\ncorelation_length = 1\n',
     "did you mean correlation_length"),
    ('[random."pad.stifness_z"]\ncv = 0.2\n', "did you mean pad.stiffness_z"),
])
def test_misspelt_and_misplaced_keys_are_refused(tmp_path, text, match):
    with pytest.raises(ParameterError, match=match) as info:
        load(tmp_path, text)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("item, match", [
    ("run.dt=0", r"\[run\] dt = 0 is not valid; give a number in \[1e-07, 0.001\] s"),
    ("line.length=inf", r"\[line\] length = inf"),
    ("line.length=1e9", r"\[line\] length = 1000000000.0 is not valid"),
    ("line.length=-5", r"\[line\] length = -5"),
    ('run.speed="fast"', r"\[run\] speed = 'fast' is not valid; give a number"),
    ("run.speed=fast", r"\[run\] speed = 'fast'"),
    ("run.speed=[80, 90]", r"\[run\] speed = \[80, 90\]"),
    ("run.speed={a = 1}", r"\[run\] speed = a table"),
    ("run.speed=true", r"\[run\] speed = True"),
    ("record.every=2.5", r"\[record\] every = 2.5 is not valid; give a whole number"),
    ("record.every=nan", r"\[record\] every = nan"),
    ("record.every=0", r"\[record\] every = 0"),
    ("record.every=200000", r"\[record\] every = 200000 .* has only 1\d{5} steps; give every"),
    ("run.seed=1.7", r"\[run\] seed = 1.7"),
    ("run.seed=-1", r"\[run\] seed = -1"),
    ("line.window_slabs=8.7", r"\[line\] window_slabs = 8.7"),
    ("line.window=moving", r"\[line\] window = 'moving' is not valid; give one of 'cyclic'"),
    ("record.probes=[600.0]", r"probes = 600 m lies off the recorded line"),
    ('record.probes=["a"]', r"\[record\] probes\[0\] = 'a'"),
    ("contact.friction=0", r"\[contact\] friction = 0 is not valid; give a number in \(0, 1\]"),
    ("contact.table_step=0.01", r"\[contact\] table_step = 0.01 is not valid"),
    ("irregularity.spectrum=pink", r"\[irregularity\] spectrum = 'pink'"),
    ("irregularity.wavelength_min=200", "must be below wavelength_max"),
    ("random.pad.stiffness_z.cv=fast", r'\[random."pad.stiffness_z"\] cv = \'fast\''),
    ("random.pad.stiffness_z.cvv=0.1", "ENTRY one of distribution"),
    ("random=all", "random=none is the only"),
    ("speed=80", r"'speed' is a key of \[run\]; write run.speed=80"),
    ("pad.stifness_z=3e7", "did you mean pad.stiffness_z"),
    ("novalue", "expected group.key=value"),
    ("pad.stiffness_z={a = 1}", r"\[track\] has no key 'pad.stiffness_z.a'"),
])
def test_bad_values_are_one_line_errors_naming_the_key(item, match):
    with pytest.raises(ParameterError, match=match) as info:
        RunConfig.load(None, [item])
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("item, match", [
    ("pad.stiffness_z=fast", "pad.stiffness_z"),
    ("pad.stiffness_z=[1e7, \"a\"]", "a list must hold numbers"),
    ("pad.spacing=\"x + 1\"", "pad.spacing = 'x \\+ 1': pad.spacing is one number"),
    ("pad.stiffness_z=40", "outside the plausible range"),
])
def test_bad_track_values_name_the_key(item, match):
    cfg = RunConfig.load(None, [item])
    with pytest.raises(VtcdError, match=match) as info:
        cfg.track_parameters()
    assert "\n" not in str(info.value)


def test_file_encodings(tmp_path):
    assert load(tmp_path, "[run]\nspeed = 70.0\n", bom=True).run.speed == 70.0
    with pytest.raises(ParameterError, match=r"c.toml: not UTF-8 text") as info:
        load(tmp_path, '# Geschwindigkeit \u00e4\n[run]\nspeed = 70.0\n', encoding="latin-1")
    assert "\n" not in str(info.value)
    with pytest.raises(ParameterError, match="not valid TOML"):
        load(tmp_path, "[run\nspeed = 70\n")
    with pytest.raises(ParameterError, match="does not exist"):
        RunConfig.load(tmp_path / "missing.toml")
    with pytest.raises(ParameterError, match="is a folder"):
        RunConfig.load(tmp_path)


def test_defaults_are_the_papers_case():
    cfg = RunConfig()
    assert cfg == RunConfig.load(None)
    assert cfg.run.speed == pytest.approx(300 / 3.6) and cfg.line.length == 500.0
    assert cfg.irregularity.spectrum == "tbt3352" and cfg.contact.friction == 0.3
    assert [t.key for t in cfg.random] == ["pad.stiffness_z"] and cfg.random[0].cv == 0.2
    assert cfg.probes == (250.0,)  # the middle of the line unless given
    assert RunConfig.load(None, ["line.length=40"]).probes == (20.0,)


def test_set_items_route_to_their_sections(tmp_path):
    csv = tmp_path / "irr.csv"
    cfg = RunConfig.load(None, [
        "pad.stiffness_z=3e7", "track.cam.stiffness_z=1e9", "vehicle.primary.stiffness_z=1e6",
        "run.speed=70", f'irregularity.file="{csv}"', "random=none",
        "random.cam.stiffness_z.cv=0.1"])
    assert cfg.track.values == {"pad.stiffness_z": 3e7, "cam.stiffness_z": 1e9}
    assert cfg.vehicle.values == {"primary.stiffness_z": 1e6}
    assert cfg.irregularity.file == str(csv) and cfg.irregularity.spectrum is None
    assert [(t.key, t.cv, t.distribution) for t in cfg.random] == [("cam.stiffness_z", 0.1,
                                                                    "normal")]
    back = cfg.with_assignments(["irregularity.spectrum=german-low"]).irregularity
    assert back.spectrum == "german-low" and back.file is None


def test_random_tables_nested_or_quoted(tmp_path):
    a = load(tmp_path, '[random."pad.stiffness_z"]\ndistribution = "lognormal"\ncv = 0.1\n')
    b = load(tmp_path, '[random.pad.stiffness_z]\ndistribution = "lognormal"\ncv = 0.1\n',
             name="d.toml")
    assert a.random == b.random and a.random[0].spec() == {"distribution": "lognormal",
                                                            "cv": 0.1}
    c = b.with_assignments(["random.pad.stiffness_z.correlation_length=2.0"])
    assert c.random[0].correlation_length == 2.0 and len(c.random) == 1
    assert load(tmp_path, "random = {}\n", name="e.toml").random == ()


def test_effective_configuration_round_trips_through_toml(tmp_path):
    (tmp_path / "kz.csv").write_text("4e7\n3e7\n")
    cfg = load(tmp_path, """
[vehicle]
primary.stiffness_z = 1.1e6
[track]
pad.stiffness_z = "where((x > 10) & (x < 12), 2e7, 4e7)"
cam.stiffness_z = "kz.csv"
pad.damping_z = [5e4, 6e4]
[line]
length = 80.0
window = "full"
[run]
speed = 70.0
seed = 7
[irregularity]
spectrum = "german-low"
wavelength_max = 60.0
[random."cam.stiffness_y"]
distribution = "gamma"
params = {a = 25.0, scale = 1.6e6}
[random."pad.stiffness_z"]
cv = 0.1
r0 = 0.2
r1 = 0.8
n = 5
[record]
every = 5
probes = [10.0, 20.0]
[contact]
friction = 0.35
""")
    text = cfg.to_toml()
    tomllib.loads(text)  # valid TOML
    again = RunConfig.from_text(text, base_dir=tmp_path)
    assert again == cfg and again.to_toml() == text
    assert [t.key for t in again.random] == ["cam.stiffness_y", "pad.stiffness_z"]
    assert pickle.loads(pickle.dumps(cfg)) == cfg
    kz = again.track_parameters()["cam.stiffness_z"]  # the file, relative to base_dir
    np.testing.assert_array_equal(kz, [4e7, 3e7])


def test_parameter_files_stand_for_their_section(tmp_path):
    track = tmp_path / "soft.toml"
    track.write_text('name = "soft"\nkind = "track"\nbase = "seed-paper-slab-track"\n'
                     "[pad]\nstiffness_z = 2e7\n")
    cfg = RunConfig.load(track)
    assert cfg.track_parameters()["pad.stiffness_z"] == 2e7
    with pytest.raises(ParameterError, match="is a track parameter set; give a vehicle set"):
        as_config({"vehicle": {"set": str(track)}}).vehicle_parameters()


def test_readme_configuration_block_is_the_defaults():
    from pathlib import Path

    readme = (Path(__file__).parents[2] / "README.md").read_text()
    block = readme.split("these are the defaults", 1)[1].split("```toml\n", 1)[1]
    documented = RunConfig.from_text(block.split("```", 1)[0])
    assert documented.run.speed == pytest.approx(RunConfig().run.speed, rel=1e-5)
    assert documented.probes == RunConfig().probes  # the middle of the 500 m line
    assert documented.replace(run=RunConfig().run, record=RunConfig().record) == RunConfig()


def test_docstring_examples_run():
    import doctest

    import vtcd.config.model
    import vtcd.pipeline

    for module in (vtcd.pipeline, vtcd.config.model):
        result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
        assert result.attempted > 0 and result.failed == 0, module.__name__


# -------------------------------------------------------------------------------- fuzzing

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from vtcd.config.sections import TYPED_SECTIONS  # noqa: E402
from vtcd.config.values import section_keys  # noqa: E402

SCALARS = (st.integers(-10**12, 10**12) | st.floats(allow_nan=True, allow_infinity=True)
           | st.booleans() | st.text(max_size=12))
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=3)
                      | st.dictionaries(st.text(max_size=5), inner, max_size=2), max_leaves=5)
KEYS = st.sampled_from(sorted({(s, k) for s, c in TYPED_SECTIONS.items()
                               for k in section_keys(c)}))


@settings(max_examples=300, deadline=None)
@given(KEYS, VALUES)
def test_any_value_of_any_key_is_accepted_or_a_one_line_error(key, value):
    section, name = key
    try:
        cfg = RunConfig.from_mapping({section: {name: value}})
    except ParameterError as exc:
        assert "\n" not in str(exc) and name in str(exc)
        return
    assert RunConfig.from_text(cfg.to_toml()) == cfg


@settings(max_examples=200, deadline=None)
@given(st.text(min_size=1, max_size=40))
def test_any_set_item_is_accepted_or_a_one_line_error(item):
    try:
        cfg = RunConfig.load(None, [item])
    except ParameterError as exc:
        assert "\n" not in str(exc)
        return
    assert RunConfig.from_text(cfg.to_toml()) == cfg


SECTION_NAMES_OR_TEXT = st.sampled_from(["line", "run", "irregularity", "record", "contact",
                                         "track", "vehicle", "random"]) | st.text(max_size=8)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(SECTION_NAMES_OR_TEXT,
                       st.dictionaries(st.text(max_size=12), VALUES, max_size=3) | VALUES,
                       max_size=3))
def test_any_table_is_accepted_or_a_one_line_error(raw):
    try:
        cfg = RunConfig.from_mapping(raw)
        cfg.track_parameters()
    except ParameterError as exc:
        assert "\n" not in str(exc)
        return
    except VtcdError as exc:  # a track value out of its range, from the parameter set
        assert "\n" not in str(exc)
        return
    assert RunConfig.from_text(cfg.to_toml()) == cfg


@pytest.mark.parametrize("name", ["\x7f", "a\x00b", "tab\there", 'quote"s', "back\\slash", "é"])
def test_any_text_value_round_trips_through_toml(name):
    import tomllib

    from vtcd.config.toml_text import dumps

    assert tomllib.loads(dumps({"contact": {"rail": name}})) == {"contact": {"rail": name}}
