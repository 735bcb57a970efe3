"""Long checks, run with `make test-slow`."""

import numpy as np
import pytest

from vtcd.pipeline import build


@pytest.mark.slow
def test_cyclic_window_equals_full_line_over_300_m():
    """The paper's case over 300 m: the 8-slab cyclic window against the whole line in
    memory, on wheel-rail force RMS and peak and rail displacement peak (within 0.1 %)."""
    res = {}
    for window in ("cyclic", "full"):
        prep = build(None, ["line.length=300", f'line.window="{window}"'])
        ds = prep.simulation.run(prep.random_fields([0]))
        res[window] = (ds["wheel_rail_force_z"].values[0], ds["rail_displacement_z"].values[0])
    (pc, zc), (pf, zf) = res["cyclic"], res["full"]
    rms = lambda p: np.sqrt(((p - p.mean(0)) ** 2).mean(0))  # noqa: E731
    assert np.all(np.abs(rms(pc) / rms(pf) - 1) < 1e-3)
    assert np.all(np.abs(pc.max(0) / pf.max(0) - 1) < 1e-3)
    assert np.all(np.abs(zc.max(0) / zf.max(0) - 1) < 1e-3)
