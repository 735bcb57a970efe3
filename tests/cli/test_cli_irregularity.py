"""`vtcd irregularity` as a user runs it: synthesis to CSV and figure, checking a file."""

import json

import numpy as np
import pytest

from vtcd import irregularity as ir
from vtcd.irregularity import COMPONENTS


def write(tmp_path, text, name="m.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture
def cli(monkeypatch, capsys):
    from vtcd.cli import COMMANDS, main

    monkeypatch.setitem(COMMANDS, "irregularity", "vtcd.cli.irregularity")

    def run(*args):
        code = main(list(args))
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


def test_cli_synth_json_csv_and_plot(cli, tmp_path):
    out, png = tmp_path / "irr.csv", tmp_path / "irr.png"
    code, stdout, _ = cli("irregularity", "synth", "--length", "500", "--dx", "0.25",
                          "--seed", "9", "-o", str(out), "--plot", str(png), "--json")
    assert code == 0
    doc = json.loads(stdout)
    assert doc["spectrum"] == "tbt3352" and doc["n_points"] == 2001
    for c in COMPONENTS:
        assert doc["rms"][c] == pytest.approx(doc["rms_target"][c], rel=1e-6)
    irr = ir.read_csv(out)
    ref = ir.synthesize("tbt3352", 500.0, 0.25, 1.0, 120.0, seed=9)
    np.testing.assert_array_equal(irr.cross_level, ref.cross_level)
    assert png.stat().st_size > 20_000


def test_cli_check_and_one_line_error(cli, tmp_path):
    good = write(tmp_path, "x,vertical,gauge\n0,1.0,0.5\n0.5,-1.0,0.2\n1.0,0.5,0.0\n", "g.csv")
    code, stdout, _ = cli("irregularity", "check", str(good), "--units", "mm", "--json")
    assert code == 0
    assert json.loads(stdout)["max_abs"]["vertical"] == pytest.approx(1e-3)
    code, _, err = cli("irregularity", "check", str(good))
    assert code == 2
    assert err.count("\n") == 1 and "looks like millimetres" in err and "line 2" in err
