"""Output files: no silent overwrite, a checked path before any computing, writes that an
interruption cannot half-finish; and the command line's split between input errors (one
line) and bugs (their traceback)."""

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from vtcd import pipeline
from vtcd.cli import main
from vtcd.config import write_atomic


def run(capsys, *args):
    code = main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture
def no_compute(monkeypatch):
    """Fail the test if a command starts building the coupled model."""
    def refuse(*a, **k):
        raise AssertionError("the command computed before checking its output path")
    monkeypatch.setattr(pipeline, "BuiltRun", refuse)


COMMANDS = {
    "run": ["run", "--quiet"],
    "track static": ["track", "static", "--json"],
    "irregularity synth": ["irregularity", "synth", "--length", "20", "--json"],
}


@pytest.mark.parametrize("name", COMMANDS)
def test_existing_output_is_kept_without_overwrite(capsys, tmp_path, no_compute, name):
    out = tmp_path / ("x.csv" if "irregularity" in name else "x.nc")
    out.write_text("previous result")
    code, _, err = run(capsys, *COMMANDS[name], "-o", str(out))
    assert code == 2 and "exists; pass --overwrite" in err and err.count("\n") == 1
    assert out.read_text() == "previous result"


@pytest.mark.parametrize("name", ["track static", "irregularity synth"])
def test_overwrite_replaces(capsys, tmp_path, name):
    out = tmp_path / ("x.csv" if "irregularity" in name else "x.nc")
    out.write_text("previous result")
    code, _, err = run(capsys, *COMMANDS[name], "-o", str(out), "--overwrite")
    assert code == 0, err
    assert out.read_bytes() != b"previous result"
    assert [p.name for p in tmp_path.iterdir()] == ["x" + out.suffix]  # no temporary left


@pytest.mark.parametrize("output, match", [
    ("x.txt", "use a name ending in .nc or .zarr"),
    ("folder.nc", "is a folder"),
])
def test_run_checks_its_output_path_first(capsys, tmp_path, no_compute, output, match):
    (tmp_path / "folder.nc").mkdir()
    code, _, err = run(capsys, "run", "--quiet", "-o", str(tmp_path / output))
    assert code == 2 and match in err and err.count("\n") == 1


def test_figure_paths_are_checked_first(capsys, tmp_path, no_compute):
    (tmp_path / "figs").mkdir()
    (tmp_path / "figs" / "run-time-histories.png").write_bytes(b"old")
    code, _, err = run(capsys, "run", "--quiet", "-o", str(tmp_path / "r.nc"), "--plot",
                       str(tmp_path / "figs"))
    assert code == 2 and "run-time-histories.png' exists" in err
    code, _, err = run(capsys, "irregularity", "synth", "-o", str(tmp_path / "i.csv"),
                       "--plot", str(tmp_path / "i.jpg"))
    assert code == 2 and "ending in .png" in err and not (tmp_path / "i.csv").exists()


def test_plot_keeps_an_existing_figure(capsys, tmp_path):
    nc = tmp_path / "s.nc"
    t = np.arange(0, 1, 0.01)
    xr.Dataset({"rail_displacement_z": ("time", np.sin(t), {"units": "m"})},
               coords={"time": t}).to_netcdf(nc)
    png = tmp_path / "fig.png"
    png.write_bytes(b"old")
    code, _, err = run(capsys, "plot", str(nc), "rail_displacement_z", "-o", str(png))
    assert code == 2 and "exists; pass --overwrite" in err and png.read_bytes() == b"old"
    code, _, err = run(capsys, "plot", str(nc), "rail_displacement_z", "-o", str(png),
                       "--overwrite")
    assert code == 0, err
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_an_interrupted_write_keeps_the_previous_file(tmp_path):
    target = tmp_path / "r.nc"
    target.write_text("previous result")

    def half_then_killed(tmp):
        tmp.write_text("half a new fi")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_atomic(target, half_then_killed)
    assert target.read_text() == "previous result"
    assert [p.name for p in tmp_path.iterdir()] == ["r.nc"]


def test_a_written_file_has_the_usual_mode_not_the_temporary_files(tmp_path):
    import os

    umask = os.umask(0o022)
    try:
        new = write_atomic(tmp_path / "new.nc", lambda tmp: tmp.write_text("x"))
        assert new.stat().st_mode & 0o777 == 0o644
        old = tmp_path / "old.nc"
        old.write_text("y")
        old.chmod(0o640)
        write_atomic(old, lambda tmp: tmp.write_text("z"))
        assert old.stat().st_mode & 0o777 == 0o640 and old.read_text() == "z"
    finally:
        os.umask(umask)


def test_a_run_too_short_for_a_ride_index_still_prints_its_summary(capsys, tmp_path):
    out = tmp_path / "short.nc"
    code, stdout, err = run(capsys, "run", "-o", str(out), "--set", "line.length=2",
                            "--set", "line.run_in=1", "--set", "random=none",
                            "--set", "irregularity.spectrum=none")
    assert code == 0, err
    assert "undefined" in stdout and out.exists()


def test_run_writes_zarr_for_a_zarr_name(capsys, tmp_path):
    out = tmp_path / "r.zarr"
    code, _, err = run(capsys, "run", "--quiet", "-o", str(out), "--set", "line.length=2",
                       "--set", "line.run_in=1", "--set", "random=none",
                       "--set", "irregularity.spectrum=none")
    assert code == 0, err
    assert "warning" not in err  # no zarr-format warnings for the user
    ds = xr.open_zarr(out)
    assert "wheel_rail_force_z" in ds and "[contact]" in ds.attrs["config"]


def test_bugs_keep_their_traceback(monkeypatch, tmp_path):
    def bug(*a, **k):
        raise KeyError("an internal slip")
    monkeypatch.setattr(pipeline, "BuiltRun", bug)
    with pytest.raises(KeyError, match="internal slip"):
        main(["run", "--quiet", "-o", str(tmp_path / "r.nc")])


def test_unwritable_folder_is_one_line(capsys, tmp_path):
    (tmp_path / "notes").write_text("a file, not a folder")
    code, _, err = run(capsys, "track", "static", "-o", str(tmp_path / "notes" / "s.nc"))
    assert code == 2 and "cannot write into" in err and err.count("\n") == 1


@pytest.mark.parametrize("name", COMMANDS)
def test_a_folder_that_refuses_new_files_is_refused_first(capsys, no_compute, name):
    # /proc refuses new files whatever its permission bits say (also to the superuser)
    proc = Path("/proc")
    if not proc.is_dir():
        pytest.skip("needs a /proc file system")
    out = proc / ("x.csv" if "irregularity" in name else "x.nc")
    code, _, err = run(capsys, *COMMANDS[name], "-o", str(out))
    assert code == 2 and "cannot write into '/proc'" in err and err.count("\n") == 1


def test_demo_keeps_existing_results_without_overwrite(capsys, tmp_path, no_compute):
    (tmp_path / "track-modes.png").write_text("previous figure")
    code, _, err = run(capsys, "demo", "--out", str(tmp_path), "--length", "10")
    assert code == 2 and "track-modes.png' exists; pass --overwrite" in err
    assert (tmp_path / "track-modes.png").read_text() == "previous figure"
    assert [p.name for p in tmp_path.iterdir()] == ["track-modes.png"]


@pytest.mark.integration
def test_a_run_killed_while_replacing_its_result_leaves_a_complete_file(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    import numpy as np
    import xarray as xr

    out = tmp_path / "prev.nc"
    args = [sys.executable, "-m", "vtcd", "run", "--quiet", "-o", str(out), "--set",
            "line.length=2", "--set", "line.run_in=1", "--set", "random=none",
            "--set", "irregularity.spectrum=none"]
    subprocess.run(args, check=True, capture_output=True, cwd=tmp_path)
    for delay in np.random.default_rng(8).uniform(0.5, 5.0, 2):
        proc = subprocess.Popen([*args, "--overwrite"], cwd=tmp_path,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        with xr.open_dataset(out) as ds:  # the previous result or a complete new one
            assert ds.sizes["time"] > 0 and "wheel_rail_force_z" in ds
