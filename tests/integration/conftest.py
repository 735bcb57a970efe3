import pytest

from vtcd.contact.wheelrail import build_tables
from vtcd.vehicle import build_vehicle


@pytest.fixture(scope="session")
def vehicle():
    return build_vehicle("seed-paper-vehicle")


@pytest.fixture(scope="session")
def tables():
    return build_tables()


@pytest.fixture(scope="session")
def kernel_forces_match():
    """A check that the compiled kernel's generalised forces and contact outputs for states
    (X, V) equal the NumPy reference's (``CoupledSystem.accelerations``); returns the
    reference outputs."""
    import numpy as np

    from vtcd.coupled.kernels import CompiledStepper
    from vtcd.coupled.variables import OUT

    def check(model, X, V, x_car):
        sysm = model.system
        gw = model.window_stations(model.line_stations(None, X.shape[1]), 0)
        ref_A, ref_out = sysm.accelerations(X, V, gw, x_car, 0.0)
        F, got_out = CompiledStepper(model).forces(X, V, gw, x_car, 0.0)
        np.testing.assert_allclose(F * sysm.m_inv[:, None], ref_A, rtol=1e-8,
                                   atol=1e-8 * np.abs(ref_A).max())
        for i, name in enumerate(OUT):
            scale = np.abs(ref_out[:, :, i]).max() + 1e-30
            np.testing.assert_allclose(got_out[:, :, i], ref_out[:, :, i], rtol=1e-8,
                                       atol=1e-10 * scale, err_msg=name)
        return ref_out

    return check
