"""The wheel on the rail between nodes: the coupled model's static equilibrium does not depend
on where the wheels sit in the rail elements, nor on the rail mesh, for either beam theory.

The interdependent Timoshenko (and the Hermite Euler) element is exact in statics at its
nodes, so a mesh with a node under a wheel gives the exact rail deflection there; a coarser
mesh with the wheel inside an element must give the same number through the element's exact
shape functions plus its clamped point compliance in series with the Hertz spring.
"""

import numpy as np
import pytest

from vtcd.contact.wheelrail import ContactMaterial, build_tables
from vtcd.coupled.simulation import RunSettings, Simulation
from vtcd.coupled.variables import O


def _static(vehicle, tables, params, per_bay, x_car):
    sim = Simulation(vehicle, params, tables, None,
                     RunSettings(length=5.0, run_in=1.0, rail_elements_per_bay=per_bay))
    stations = sim.window_stations(sim.line_stations(None, 1), 0)
    X = sim.static_state(stations, x_car, 0.0)
    _, out = sim.system.contact_forces(X, np.zeros_like(X), x_car, 0.0)
    return sim, out[:, :, :, 0]


def _mid_bay_car_position(vehicle, tables, params):
    """A car position near the window's middle with wheelset 1 at mid-bay: a rail node with 2
    elements per bay, the middle of an element with 1, a quarter-point node with 4."""
    sim = Simulation(vehicle, params, tables, None, RunSettings(length=5.0, run_in=1.0))
    lay, ws_x = sim.track.layout, sim.system.ws_x[0]
    pad = int(np.argmin(np.abs(lay.pad_x - (sim.x_start + ws_x))))
    return float(lay.pad_x[pad] + lay.spacing / 2 - ws_x)


@pytest.mark.parametrize("beam", ["timoshenko", "euler"])
@pytest.mark.parametrize("friction, rtol", [(1e-6, 1e-7), (0.3, 5e-5)])
def test_static_wheel_on_rail_is_mesh_independent(vehicle, track_params, beam, friction, rtol):
    """Exact (to the Newton tolerance) for the normal force; with friction, the small vertical
    and lateral components of the creep forces (the spin creep on the inclined contact, about
    3e-4 of the load) act on the element's nodes without the interior compliance."""
    tables = build_tables(material=ContactMaterial(friction=friction))
    params = track_params.with_values({"rail.beam": beam})
    x_car = _mid_bay_car_position(vehicle, tables, params)
    results = {n: _static(vehicle, tables, params, n, x_car)[1] for n in (1, 2, 4)}
    ref = results[2]
    for n in (1, 4):
        np.testing.assert_allclose(results[n][:, :, O["ZR"]], ref[:, :, O["ZR"]], rtol=rtol,
                                   err_msg=f"rail under the wheels, {n} element(s) per bay")
        np.testing.assert_allclose(results[n][:, :, O["N"]], ref[:, :, O["N"]], rtol=rtol)


def test_static_deflection_across_a_bay_is_mesh_independent(vehicle, tables, track_params):
    """The static rail deflection under a wheel moved across one bay at 1 element per bay
    equals the 4-per-bay mesh's everywhere (without the interior compliance the coarse mesh
    would be stiffer mid-element, by several per cent with the Timoshenko rail)."""
    coarse, fine = [], []
    sim = Simulation(vehicle, track_params, tables, None, RunSettings(length=5.0, run_in=1.0))
    x0 = _mid_bay_car_position(vehicle, tables, track_params) - sim.track.layout.spacing / 2
    for frac in np.linspace(0.0, 1.0, 5):
        x_car = x0 + frac * sim.track.layout.spacing
        coarse.append(_static(vehicle, tables, track_params, 1, x_car)[1][0, 0, O["ZR"]])
        fine.append(_static(vehicle, tables, track_params, 4, x_car)[1][0, 0, O["ZR"]])
    np.testing.assert_allclose(coarse, fine, rtol=5e-5)
    # what remains is the discrete support: softer at mid-bay than over a pad
    assert coarse[2] > coarse[0] and coarse[2] > coarse[-1]


@pytest.mark.slow
def test_wheel_rail_force_converges_with_the_rail_mesh(vehicle, tables, track_params):
    """300 km/h on smooth track (Timoshenko rail, 2, 4 and 8 elements per bay) and on TB/T 3352
    track (2 and 8): the pad-passing line and the peak force agree within 3 % and 1 %, and the
    element-passing line of the 2-per-bay mesh (at twice pad passing) is within 15 % of the
    8-per-bay mesh's, where the 2nd pad-passing harmonic is all there is (without the interior
    compliance it was four times larger)."""
    from vtcd.coupled.mesh_study import run_mesh
    from vtcd.irregularity import synthesize

    speed, length, run_in = 300 / 3.6, 30.0, 15.0
    smooth = {n: run_mesh(vehicle, tables, track_params, None, n, length, run_in, speed)
              for n in (2, 4, 8)}
    ref = smooth[8]
    for n in (2, 4):
        assert smooth[n].lines[1] == pytest.approx(ref.lines[1], rel=0.03)
        assert smooth[n].peak == pytest.approx(ref.peak, rel=0.01)
    assert smooth[2].lines[2] == pytest.approx(ref.lines[2], rel=0.15)
    irr = synthesize("tbt3352", length=length + run_in + 120.0, dx=0.1, seed=3)
    from vtcd.coupled.system import RailIrregularity

    rough = RailIrregularity(irr.x0, irr.dx, *irr.rails())
    r2, r8 = (run_mesh(vehicle, tables, track_params, rough, n, length, run_in, speed)
              for n in (2, 8))
    assert r2.std == pytest.approx(r8.std, rel=0.01)
    assert r2.peak == pytest.approx(r8.peak, rel=0.01)


def test_coupled_rail_lookup_uses_the_element_formulas(vehicle, tables, track_params):
    """The reference step's written-out shape functions and point compliance are those of
    ``vtcd.track.elements`` (the compiled step is held to the reference by the parity tests)."""
    from vtcd.track import elements as el

    sim = Simulation(vehicle, track_params, tables, None, RunSettings(length=5.0, run_in=1.0))
    op = sim.op
    for x in np.linspace(op.rail_x0 + 0.01, op.rail_x0 + 3.0, 7):
        Nz, Ny, g, _, _ = sim.system.rail_interp(x)
        e = int((x - op.rail_x0) // op.rail_h)
        s = (x - op.rail_x0 - e * op.rail_h) / op.rail_h
        for side in (0, 1):
            phi, ei = op.rail_phi[side, e], op.rail_ei[side, e]
            np.testing.assert_allclose(Nz[side], el.beam_shape(s, op.rail_h, phi[0]), rtol=1e-12)
            np.testing.assert_allclose(Ny[side], el.beam_shape(s, op.rail_h, phi[1]), rtol=1e-12)
            assert g[side] == pytest.approx(
                el.clamped_point_compliance(s, op.rail_h, ei[0], phi[0]), rel=1e-12)
