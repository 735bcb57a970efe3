import pytest

from vtcd.params import load_set


@pytest.fixture(scope="session")
def track_params():
    return load_set("seed-paper-slab-track")


def _compare_stores(a, b, everything: bool) -> None:
    """Two Zarr stores hold the same data variables, bit for bit (run_time aside); with
    `everything`, also the same coordinates and attributes (creation time and id aside)."""
    import numpy as np
    import xarray as xr

    with xr.open_zarr(a) as x, xr.open_zarr(b) as y:
        assert sorted(x.data_vars) == sorted(y.data_vars)
        for name in x.data_vars:
            if name != "run_time":
                np.testing.assert_array_equal(x[name].values, y[name].values, err_msg=name)
        if not everything:
            return
        for name in x.coords:
            np.testing.assert_array_equal(x[name].values, y[name].values, err_msg=name)
        drop = {"created", "store_id"}
        assert {k: v for k, v in x.attrs.items() if k not in drop} == \
            {k: v for k, v in y.attrs.items() if k not in drop}


@pytest.fixture(scope="session")
def assert_same_store():
    """Every stored value, coordinate and attribute equal (see _compare_stores)."""
    return lambda a, b: _compare_stores(a, b, everything=True)


@pytest.fixture(scope="session")
def same_values():
    """Every stored data variable equal, bit for bit."""
    return lambda a, b: _compare_stores(a, b, everything=False)
