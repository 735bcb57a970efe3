"""`vtcd estimate`: bad options, unreadable inputs and existing outputs give one-line errors
before any simulation runs."""

import pytest

from vtcd import cli


def run(capsys, *args):
    code = cli.main(list(args))
    return code, capsys.readouterr().err


@pytest.fixture
def measured(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text("x,rail_displacement_z_w1_left\n0.0,1e-3\n0.1,1e-3\n")
    return path


@pytest.mark.parametrize("noise", ["fast", "-1", "nan", "rail_displacement_z=0"])
def test_noise_must_be_a_positive_number(capsys, measured, noise):
    code, err = run(capsys, "estimate", str(measured), "--quiet", "--noise", noise)
    assert code == 2 and "--noise" in err and "Traceback" not in err


def test_an_unreadable_netcdf_is_one_line(capsys, tmp_path):
    bad = tmp_path / "bad.nc"
    bad.write_bytes(b"not a netCDF file")
    code, err = run(capsys, "estimate", str(bad), "--quiet")
    assert code == 2 and "cannot be read as netCDF" in err and err.count("\n") == 1


@pytest.mark.parametrize("name, hint", [("keep.nc", "--overwrite"), ("out.csv", ".nc")])
def test_output_checked_before_estimating(capsys, measured, tmp_path, name, hint):
    out = tmp_path / name
    if name == "keep.nc":
        out.write_bytes(b"previous result")
    code, err = run(capsys, "estimate", str(measured), "--quiet", "-o", str(out))
    assert code == 2 and hint in err
    assert not out.exists() or out.read_bytes() == b"previous result"


@pytest.mark.parametrize("args", [["--cases", "0"], ["--noise", "nan"], ["--length", "-5"]])
def test_check_refuses_empty_or_meaningless_settings(capsys, tmp_path, args):
    code, err = run(capsys, "estimate", "check", "--quiet", "--out", str(tmp_path / "c"), *args)
    assert code == 2 and args[0] in err
    assert not (tmp_path / "c").exists()


def test_sbi_needs_a_bank_of_forty_simulations(capsys, measured):
    code, err = run(capsys, "estimate", str(measured), "--quiet", "--method", "sbi",
                    "--simulations", "10")
    assert code == 2 and "--simulations" in err and "Traceback" not in err


def test_sbi_refuses_options_it_does_not_take():
    from vtcd.errors import VtcdError
    from vtcd.estimation.sbi import sbi_method

    with pytest.raises(VtcdError, match="does not take segments"):
        sbi_method(None, None, "pad.stiffness_z", segments=4)


@pytest.mark.parametrize("value", ["0", "-0.3", "nan"])
def test_far_field_limit_must_be_positive(capsys, measured, value):
    code, err = run(capsys, "estimate", str(measured), "--quiet", "--far-field-limit", value)
    assert code == 2 and "--far-field-limit" in err and "positive fraction" in err


def test_far_field_limit_is_a_map_option(capsys, measured):
    code, err = run(capsys, "estimate", str(measured), "--quiet", "--method", "paper",
                    "--far-field-limit", "0.5")
    assert code == 2 and "--far-field-limit" in err and "--method map" in err


@pytest.mark.parametrize("value, expected", [("0.5", 0.5), ("inf", float("inf"))])
def test_far_field_limit_reaches_the_map(capsys, measured, monkeypatch, value, expected):
    import vtcd.estimation.api as api
    from vtcd.errors import VtcdError

    seen = {}

    def fake(*args, **kwargs):
        seen.update(kwargs)
        raise VtcdError("stopped before simulating")

    monkeypatch.setattr(api, "estimate", fake)
    code, err = run(capsys, "estimate", str(measured), "--quiet", "--far-field-limit", value)
    assert code != 0 and "stopped before simulating" in err
    assert seen["method"] == "map" and seen["far_field_limit"] == expected


@pytest.mark.parametrize("args, hint", [(["--rounds", "2"], "--rounds"),
                                        (["--simulations", "64"], "--simulations"),
                                        (["--method", "sbi", "--rounds", "0"], "--rounds")])
def test_sbi_options_belong_to_sbi(capsys, measured, args, hint):
    code, err = run(capsys, "estimate", str(measured), "--quiet", *args)
    assert code == 2 and hint in err and "Traceback" not in err
