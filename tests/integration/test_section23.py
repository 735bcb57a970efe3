"""The Section 2.3 study: saturated Kalker creep forces against FASTSIM, and its command."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from vtcd.cli.contact_mechanics import compare_fastsim
from vtcd.studies.section23 import fastsim_comparison

pytestmark = pytest.mark.integration


def test_section_2_3_comparison_agrees_without_spin():
    res = fastsim_comparison(n_points=31)
    assert res["rms"]["xi sweep Fx"]["relative_to_muN"] < 0.02
    assert res["rms"]["eta sweep Fy"]["relative_to_muN"] < 0.02
    assert all(np.isfinite(v["newton"]) for v in res["rms"].values())
    assert res["history"]["t"].size == len(res["history"]["fastsim"][0])


def test_cli_compare_fastsim_json_and_plot(tmp_path):
    png = tmp_path / "fig5.png"
    out = CliRunner().invoke(compare_fastsim, ["--json", "--plot", str(png), "--friction", "0.35"])
    assert out.exit_code == 0, out.output
    summary = json.loads(out.output)
    assert summary["inputs"]["friction"] == 0.35 and "history Fy" in summary["rms"]
    assert png.stat().st_size > 10_000
    bad = CliRunner().invoke(compare_fastsim, ["--normal-force", "70"])
    assert bad.exit_code != 0 and "normal_force" in str(bad.exception)
