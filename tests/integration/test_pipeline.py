"""The run pipeline: `vtcd.run` is `vtcd run`; inputs it must accept and inputs it must refuse."""

import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import vtcd
from vtcd.cli import main
from vtcd.errors import ParameterError

README = Path(__file__).parents[2] / "README.md"

pytestmark = pytest.mark.integration  # whole coupled runs
SHORT = ["line.length=6", "line.run_in=2", "random=none", "irregularity.spectrum=none"]


def test_python_api_matches_the_command_line(tmp_path, capsys):
    sets = ["line.length=4", "line.run_in=2", "record.probes=[2.0]"]
    ds = vtcd.run(set=sets)
    nc = tmp_path / "r.nc"
    args = [a for s in sets for a in ("--set", s)]
    assert main(["run", "-o", str(nc), "--quiet", *args]) == 0, capsys.readouterr().err
    cli = xr.open_dataset(nc)
    assert set(cli.data_vars) == set(ds.data_vars)
    for name in ("wheel_rail_force_z", "vehicle_position", "sperling_index_z",
                 "pad_stiffness_z", "probe_rail_displacement_z"):
        np.testing.assert_array_equal(cli[name].values, ds[name].values)
    np.testing.assert_array_equal(cli["x_pad"].values, ds["x_pad"].values)
    assert cli.attrs["config"] == ds.attrs["config"]
    # user line coordinates: the car-body centre runs from 0 to line.length
    pos = ds["vehicle_position"].values
    assert pos[0] == pytest.approx(0.0, abs=1e-9) and pos[-1] == pytest.approx(4.0, abs=0.01)
    assert float(ds["probe"][0]) == pytest.approx(2.0)
    assert vtcd.RunConfig.from_text(ds.attrs["config"]) == vtcd.RunConfig.load(None, sets)


def test_built_run_runs_many_samples_as_single_runs_do():
    built = vtcd.build(set=["line.length=3", "line.run_in=1", "irregularity.spectrum=none"])
    batch = built.run([0, 3])
    one = built.run([3])
    assert batch.sizes["sample"] == 2 and list(batch["sample"].values) == [0, 3]
    np.testing.assert_array_equal(batch["pad_stiffness_z"].sel(sample=3).values,
                                  one["pad_stiffness_z"].sel(sample=3).values)
    np.testing.assert_allclose(batch["wheel_rail_force_z"].sel(sample=3).values,
                               one["wheel_rail_force_z"].sel(sample=3).values, rtol=1e-9)
    assert "sperling_index_z" in batch and batch["sperling_index_z"].dims[0] == "sample"


def test_built_run_pickles_as_its_configuration():
    import pickle

    built = vtcd.build(set=SHORT + ["contact.friction=0.4"])
    data = pickle.dumps(built)
    assert len(data) < 20_000  # the configuration, not the model
    again = pickle.loads(data)
    assert again.config == built.config and again.simulation is not built.simulation
    assert again.simulation.tables.material.friction == 0.4
    np.testing.assert_array_equal(again.line_pad_x, built.line_pad_x)


def test_readme_python_snippet_runs(monkeypatch):
    monkeypatch.chdir(README.parent)  # the snippet names files from the repository root
    text = README.read_text()
    section = text[text.index("## Python API"):text.index("## Layout")]
    namespace = {}
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) == 2
    for code in blocks:
        exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 - our own README
    assert float(namespace["static"]["rail_displacement_z"].max()) > 0
    ds = namespace["ds"]
    assert "[contact]" in ds.attrs["config"] and "sperling_index_z" in ds
    assert float(ds["vehicle_position"][0]) == pytest.approx(0.0, abs=1e-9)


def test_synthesised_irregularity_is_the_seeded_profile_of_the_line():
    from vtcd.irregularity import synthesize

    sets = ["line.length=6", "line.run_in=2", "random=none", "irregularity.wavelength_max=60",
            "irregularity.seed=3"]
    built = vtcd.build(set=sets)
    irr = built.simulation.system.irr
    total = irr.dx * (irr.z.shape[1] - 1)
    ref = synthesize("tbt3352", total, 0.1, 1.0, 60.0, seed=3).on_rails()
    np.testing.assert_array_equal(irr.z, ref.z)
    np.testing.assert_array_equal(irr.y, ref.y)
    assert vtcd.build(set=SHORT).simulation.system.irr.z.max() == 0.0  # smooth track


def _pad_values(x):
    return np.where((x > 2.0) & (x < 4.0), 2e7, 4e7)


@pytest.mark.parametrize("columns", [1, 2])
def test_per_pad_file_with_the_cyclic_window(tmp_path, columns):
    """Values of a file (one per pad station of the whole line, or per station and rail) give
    the run of the expression that generated them."""
    built = vtcd.build(set=SHORT)
    x = built.line_pad_x
    values = _pad_values(x)
    csv = tmp_path / "kz.csv"
    rows = values[:, None].repeat(columns, axis=1)
    np.savetxt(csv, rows, delimiter=",")
    from_file = vtcd.run(set=SHORT + [f'pad.stiffness_z="{csv}"'])
    from_expr = vtcd.run(set=SHORT + ['pad.stiffness_z="where((x > 2) & (x < 4), 2e7, 4e7)"'])
    np.testing.assert_array_equal(from_file["pad_stiffness_z"].values,
                                  from_expr["pad_stiffness_z"].values)
    np.testing.assert_allclose(from_file["wheel_rail_force_z"].values,
                               from_expr["wheel_rail_force_z"].values, rtol=1e-12)
    assert (from_file["pad_stiffness_z"].values < 3e7).sum() > 0


def test_per_pad_file_with_the_wrong_count_names_the_right_one(tmp_path):
    n = vtcd.build(set=SHORT).simulation.n_line_pads
    csv = tmp_path / "kz.csv"
    np.savetxt(csv, np.full(n - 3, 4e7))
    with pytest.raises(ParameterError, match=f"has {n - 3} values; .* has {n} pad stations"):
        vtcd.build(set=SHORT + [f'pad.stiffness_z="{csv}"'])


def _profile(path, x, vertical=None, units=None):
    v = np.zeros_like(x) if vertical is None else vertical
    head = f"# units: {units}\n" if units else ""
    path.write_text(head + "x,vertical\n" + "\n".join(f"{a:.3f},{b:.6g}" for a, b in zip(x, v)))
    return path


def test_irregularity_file_must_cover_the_recorded_line(tmp_path):
    far = _profile(tmp_path / "far.csv", np.arange(100.0, 200.0, 0.25))
    with pytest.raises(ParameterError, match="covers x = 100 to 199.75 m; the recorded line "
                                             "needs x = 0 to 6 m"):
        vtcd.build(set=SHORT + [f'irregularity.file="{far}"'])
    short = _profile(tmp_path / "short.csv", np.arange(0.0, 3.0, 0.25))
    with pytest.raises(ParameterError, match="needs x = 0 to 6 m"):
        vtcd.build(set=SHORT + [f'irregularity.file="{short}"'])
    part = _profile(tmp_path / "part.csv", np.arange(0.0, 8.0, 0.25))
    with pytest.warns(UserWarning, match="end values are held"):
        vtcd.build(set=SHORT + [f'irregularity.file="{part}"'])


def test_measured_profile_shifts_with_the_user_origin(tmp_path):
    """A 1 mm dip at x = 3 m of the file lies under the car-body centre when the vehicle
    position is 3 m (user coordinates), wherever the run-in puts the internal origin."""
    x = np.arange(-12.0, 20.0, 0.05)
    dip = 1e-3 * np.exp(-((x - 3.0) / 0.3) ** 2)
    f = _profile(tmp_path / "dip.csv", x, dip)
    peaks = []
    for run_in in (2, 6):
        sets = ["line.length=6", f"line.run_in={run_in}", "random=none",
                f'irregularity.file="{f}"']
        built = vtcd.build(set=sets)
        assert built.x_origin == built.simulation.x_origin  # one origin of user coordinates
        irr = built.simulation.system.irr
        z = irr.at(3.0 + built.x_origin)[0]
        peaks.append(float(z[0]))
    assert peaks == pytest.approx([1e-3, 1e-3], rel=1e-6)


def test_estimation_adapter_builds_through_the_pipeline():
    from vtcd.estimation.forward import build_forward, load_config

    fw = build_forward(load_config(None, SHORT + ["random.pad.stiffness_z.cv=0.1"]))
    assert isinstance(fw.prepared, vtcd.BuiltRun)
    assert vtcd.RunConfig.from_text(fw.config_text) == fw.config
    assert fw.prior_table("pad.stiffness_z")["cv"] == 0.1
    assert fw.prior_table("cam.stiffness_z") == {}
    np.testing.assert_array_equal(fw.pad_x, fw.prepared.line_pad_x)
    assert fw.truth_fields()["pad.stiffness_z"].shape == (1, fw.pad_x.size)


@pytest.mark.slow
def test_the_contact_table_step_is_a_setting_that_converges():
    """contact.table_step: the equivalent conicity at 1 mm (EN 15302, from the tables) on a
    0.05 mm table lies closer to the 0.025 mm table's than the default 0.25 mm table does
    (measured 0.2851, 0.2749, 0.2717: the near-conformal jump is spread over one step)."""
    from vtcd.vehicle.linear_contact import linear_contact

    def conicity(step):
        tables = vtcd.build(set=["line.length=2", f"contact.table_step={step}"]).simulation.tables
        assert tables.dd == pytest.approx(step)
        return linear_contact(tables, 1.47e5, 1e-3).conicity

    default, finer, finest = conicity(2.5e-4), conicity(5e-5), conicity(2.5e-5)
    assert abs(finer - finest) < 0.5 * abs(default - finest)
