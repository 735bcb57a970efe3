"""`vtcd study`: the Section 4.1 figures on tiny settings (4 samples, 10 m line).

Checks that every figure command writes its stores, PNGs and summaries; that the summary's
numbers are those of vtcd.stats recomputed from the stores; that complete stores are reused and
an interrupted one is refused without --resume and completed with it; and that the example
configurations are the ones the command runs.
"""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

from vtcd.cli import main
from vtcd.cli.study import group as study_group
from vtcd.studies import section41 as S
from vtcd.fields import make_marginal
from vtcd.stats import convergence_count, open_store, response_statistics, summarize

pytestmark = pytest.mark.integration

N, LENGTH, BATCH = 4, 10.0, 4
OPTS = ["--samples", str(N), "--length", str(LENGTH), "--batch", str(BATCH), "--run-in", "5"]
EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "section41"


def study(*args):
    from vtcd.cli.study import group

    res = CliRunner().invoke(group, [*args], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return res.output


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    path = tmp_path_factory.mktemp("section41")
    for fig in ("figure6", "figure7", "figure8", "figure10", "figure11"):
        study(fig, *OPTS, "-o", str(path))
    return path


def load(out, fig):
    return json.loads((out / f"{fig}.json").read_text())


def test_products(out):
    for fig in ("figure6", "figure7", "figure8", "figure9", "figure10", "figure11"):
        png = out / f"{fig}.png"
        assert png.stat().st_size > 10_000, png
    for fig in ("figure6", "figure7", "figure8", "figure10", "figure11"):
        assert (out / f"{fig}.md").read_text().startswith(f"# {fig}")
        doc = load(out, fig)
        assert doc["settings"]["samples"] == N and doc["settings"]["length_m"] == LENGTH
        for case, d in doc["cases"].items():
            assert (out / f"{case}.zarr").is_dir()
            want = min(N, S.NOMINAL_SAMPLES) if case == "nominal" else N
            assert d["n_ok"] == want and d["n_failed"] == 0 and d["n_not_run"] == 0
    assert set(load(out, "figure6")["responses"]) == set(S.VERTICAL)
    assert set(load(out, "figure8")["figure9"]) == set(S.PAD_Y)


@pytest.mark.parametrize("fig", ["figure6", "figure7", "figure8", "figure10", "figure11"])
def test_summary_is_vtcd_stats_of_the_stores(out, fig):
    doc = load(out, fig)
    for r, block in doc["responses"].items():
        var = S.RESPONSES[r].variable
        for case, s in block["by_case"].items():
            res = response_statistics(open_store(out / f"{case}.zarr"), var,
                                      select=S.selection_for_xarray(s["select"]))
            ref = summarize(res)
            for key in ("n_samples", "n_excluded", "mean_entropy_nat", "std_entropy_nat",
                        "final_running_mean_entropy_nat", "mean_cv", "convergence_n_samples"):
                assert s[key] == pytest.approx(ref[key], rel=1e-12, abs=1e-15), (r, case, key)
            ent = res["entropy"].values
            shift = math.log(S.RESPONSES[r].scale)
            assert s["mean_entropy_nat_display_unit"] == pytest.approx(ent.mean() + shift)
            run = res["running_mean_entropy"].values
            assert s["convergence_n_samples_abs"] == convergence_count(
                run, S.ABS_TOL_NAT / abs(run[-1]))
            assert s["mean_response_std"] == pytest.approx(res["response_std"].values.mean())
        for pair, d in block["relative_differences"].items():
            a, b = pair.split(" vs ")
            ha = block["by_case"][a]["mean_entropy_nat"]
            hb = block["by_case"][b]["mean_entropy_nat"]
            assert d["dH_nat"] == pytest.approx(ha - hb)
            assert d["relative_SI"] == pytest.approx((ha - hb) / abs(hb))


def test_selection_is_one_wheel_and_the_middle_probe(out):
    doc = load(out, "figure6")["responses"]
    assert doc["wheel_rail_force_z"]["by_case"]["pad_vertical_normal"]["select"] == \
        {"wheelset": 1, "side": "right"}
    sel = doc["probe_slab_displacement_z"]["by_case"]["pad_vertical_normal"]["select"]
    assert sel["side"] == "right" and sel["probe"] == pytest.approx(LENGTH / 2)
    # the passage: car-body centre within 12.5 m of the probe
    with xr.open_zarr(out / "pad_vertical_normal.zarr") as ds:
        t = ds["time"].values
        x = ds["vehicle_position"].values[0]
    inside = t[abs(x - LENGTH / 2) <= S.PASSAGE_HALF]
    assert sel["time"] == {"start": inside[0], "stop": inside[-1]}


def test_drawn_fields_follow_eq18(out):
    """The stored fields: the case's key random, the lateral log-normal at twice the mean."""
    doc = load(out, "figure8")["cases"]
    nominal = S.NOMINAL["pad.stiffness_y"]
    assert doc["pad_lateral_normal"]["field"]["mean"] == pytest.approx(nominal, rel=0.05)
    # eq. 18 log-normal of mean parameter 2 M: its own mean is below 2 M (same quantiles)
    high = make_marginal("lognormal", S.HIGH_FACTOR * nominal, S.CV)
    assert high.mean() < 0.95 * S.HIGH_FACTOR * nominal
    assert doc["pad_lateral_lognormal_high"]["field"]["mean"] == pytest.approx(high.mean(),
                                                                              rel=0.02)
    with xr.open_zarr(out / "pad_lateral_uniform.zarr") as ds:
        v = ds["pad_stiffness_y"].values
        np.testing.assert_allclose(doc["pad_lateral_uniform"]["field"]["cv"], v.std() / v.mean())
        # eq. 18: the uniform is U(M - z s / 0.98, M + z s / 0.98), z = 2.326, s = 0.2 M
        half = 2.3263 * 0.2 * nominal / 0.98
        assert v.min() >= nominal - half - 1 and v.max() <= nominal + half + 1
    fig9 = load(out, "figure8")["figure9"]["pad_lateral_uniform"]
    assert len(fig9["pad_values"]) == N and abs(fig9["pad_x"] - LENGTH / 2) < 0.65


def test_complete_stores_are_reused_and_interrupted_ones_need_resume(out, tmp_path):
    text = study("figure7", *OPTS, "-o", str(out))
    assert text.count("reusing the complete store") == 3
    for case in S.PAD_Z:
        shutil.copytree(out / f"{case}.zarr", tmp_path / f"{case}.zarr")
    store = tmp_path / "pad_vertical_normal.zarr"
    status = xr.open_zarr(store)["run_status"].values.copy()
    status[:] = -1  # as if interrupted before its (only) batch was written
    xr.Dataset({"run_status": (("sample",), status)}).to_zarr(
        store, region={"sample": slice(0, N)}, consolidated=False, zarr_format=2)
    res = CliRunner().invoke(study_group, ["figure7", *OPTS, "-o", str(tmp_path)])
    assert res.exit_code != 0 and "pass --resume" in str(res.exception)
    text = study("figure7", *OPTS, "-o", str(tmp_path), "--resume")
    assert f"computed {N} samples" in text
    a = load(out, "figure7")["responses"]["wheel_rail_force_z"]["by_case"]
    b = load(tmp_path, "figure7")["responses"]["wheel_rail_force_z"]["by_case"]
    assert a["pad_vertical_normal"]["mean_entropy_nat"] == \
        b["pad_vertical_normal"]["mean_entropy_nat"]
    chunk = next((tmp_path / "pad_vertical_uniform.zarr" / "wheel_rail_force_z").glob("0.*"))
    chunk.unlink()  # a complete store, damaged: not reused as it is
    res = CliRunner().invoke(study_group, ["figure7", *OPTS, "-o", str(tmp_path)])
    assert res.exit_code != 0 and "is damaged" in str(res.exception)
    assert "--repair" in str(res.exception)


def test_other_settings_are_refused(out):
    res = CliRunner().invoke(study_group, ["figure7", *OPTS[2:], "--samples", "3", "-o", str(out)])
    assert res.exit_code != 0 and "other settings" in str(res.exception)


def test_examples_are_the_configurations_the_study_runs():
    files = sorted(p.stem for p in EXAMPLES.glob("*.toml"))
    assert files == sorted(S.CASES)
    for name in files:
        assert (EXAMPLES / f"{name}.toml").read_text() == S.case_toml(name, 500.0), name


def test_registered_command():
    assert main(["study", "--help"]) == 0
