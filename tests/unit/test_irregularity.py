"""Track irregularities: spectra against their published tables, synthesis, files, CLI."""


import numpy as np
import pytest
from scipy.integrate import quad

from vtcd import irregularity as ir
from vtcd.errors import VtcdError
from vtcd.irregularity import COMPONENTS, Irregularity

# TB/T 3352-2014, table of fitting coefficients, S(f) = A / f^k in mm^2/(1/m), f in 1/m
# (typed here from the standard's table, as tabulated in Zhai, Vehicle-Track Coupled Dynamics,
# Springer 2020, ch. 3): (inner breakpoints, A per segment, k per segment)
TBT_TABLE = {
    "vertical": ([0.0187, 0.0474, 0.1533], [1.0544e-5, 3.5588e-3, 1.9784e-2, 3.9488e-4],
                 [3.3891, 1.9271, 1.3643, 3.4516]),
    "alignment": ([0.0450, 0.1234], [3.9513e-3, 1.1047e-2, 7.5633e-4], [1.8670, 1.5354, 2.8171]),
    "cross_level": ([0.0258, 0.1163], [3.6148e-3, 4.3685e-2, 4.5867e-3], [1.7278, 1.0461, 2.0939]),
    "gauge": ([0.1090, 0.2938], [5.4978e-2, 5.0701e-3, 1.8778e-4], [0.8282, 1.9037, 4.5948]),
}

# German high-speed spectra (Zhai 2020, ch. 3): Oc, Or, Os in rad/m, A in m rad, b = 0.75 m
GERMAN_TABLE = {"german-low": dict(Av=4.032e-7, Aa=2.119e-7, Ag=0.532e-7),
                "german-high": dict(Av=10.80e-7, Aa=6.125e-7, Ag=1.032e-7)}
OC, OR, OS, B = 0.8246, 0.0206, 0.4380, 0.75


def german_by_hand(name, component, omega):
    """The published formulas, S(Omega) in m^2/(rad/m); cross-level as published (angle)."""
    t = GERMAN_TABLE[name]
    o2 = omega ** 2
    base = OC ** 2 / ((o2 + OR ** 2) * (o2 + OC ** 2))
    return {"vertical": t["Av"] * base, "alignment": t["Aa"] * base,
            "cross_level": t["Av"] / B ** 2 * base * o2 / (o2 + OS ** 2),
            "gauge": t["Ag"] * base * o2 / (o2 + OS ** 2)}[component]


# ---------------------------------------------------------------------------------------------
# Spectra
# ---------------------------------------------------------------------------------------------

# S in mm^2/(1/m) at f = 0.01, 0.03, 0.1, 0.3 1/m, worked out from TBT_TABLE by hand, e.g.
# vertical at 0.01 (segment 1): 1.0544e-5 * 0.01^-3.3891 = 1.0544e-5 * 6.0007e6 = 63.27
TBT_VALUES = {
    "vertical": [63.271, 3.0623, 0.45773, 0.025190],
    "alignment": [21.416, 2.7539, 0.37900, 0.022476],
    "cross_level": [10.320, 1.7117, 0.48577, 0.057063],
    "gauge": [2.4922, 1.0033, 0.37016, 0.047443],
}


@pytest.mark.parametrize("component", COMPONENTS)
def test_tbt3352_values_from_the_table_in_si(component):
    f = np.array([0.01, 0.03, 0.1, 0.3])
    s = ir.TBT3352.psd(component, f)  # m^2/(1/m)
    np.testing.assert_allclose(s / 1e-6, TBT_VALUES[component], rtol=2e-4)
    bp, a, k = TBT_TABLE[component]
    seg = np.searchsorted(bp, f, side="right")
    by_hand = np.array([a[j] / fi ** k[j] for fi, j in zip(f, seg)]) * 1e-6
    np.testing.assert_allclose(s, by_hand, rtol=1e-12)


@pytest.mark.parametrize("component", COMPONENTS)
def test_tbt3352_fit_is_continuous_at_breakpoints_to_half_a_percent(component):
    bp, a, k = TBT_TABLE[component]
    for j, f in enumerate(bp):
        below = ir.TBT3352.psd(component, f * (1 - 1e-12))
        above = ir.TBT3352.psd(component, f)
        assert below == pytest.approx(a[j] / f ** k[j] * 1e-6, rel=1e-9)
        assert above == pytest.approx(a[j + 1] / f ** k[j + 1] * 1e-6, rel=1e-9)
        assert abs(above / below - 1) < 0.005  # the published fit: largest jump 0.40 %


@pytest.mark.parametrize("name", ["german-low", "german-high"])
@pytest.mark.parametrize("component", COMPONENTS)
def test_german_spectra_published_form_and_conversion(name, component):
    spec = ir.get_spectrum(name)
    omega = np.array([0.05, 0.3, 1.0, 3.0])
    hand = german_by_hand(name, component, omega)
    if component == "cross_level":
        hand = hand * (2 * B) ** 2  # angle phi = c/(2b) -> height difference c
    np.testing.assert_allclose(spec.psd_omega(component, omega), hand, rtol=1e-12)
    # one-sided in Omega: S(f) = 2 pi S(Omega = 2 pi f), so both integrate to the same variance
    f = omega / (2 * np.pi)
    np.testing.assert_allclose(spec.psd(component, f), 2 * np.pi * hand, rtol=1e-12)
    v_omega = quad(lambda o: german_by_hand(name, component, o), 2 * np.pi / 120, 2 * np.pi,
                   epsabs=0, epsrel=1e-10, limit=200)[0]
    if component == "cross_level":
        v_omega *= (2 * B) ** 2
    assert spec.variance(component, 1.0, 120.0) == pytest.approx(v_omega, rel=1e-8)


def test_german_low_vertical_by_hand_at_one_rad_per_m():
    # 4.032e-7 * 0.8246^2 / ((1 + 0.0206^2)(1 + 0.8246^2)) = 2.7416e-7 / 1.68067 = 1.6313e-7
    assert ir.GERMAN_LOW.psd_omega("vertical", 1.0) == pytest.approx(1.6313e-7, rel=1e-4)


@pytest.mark.parametrize("name", list(ir.SPECTRA))
@pytest.mark.parametrize("component", COMPONENTS)
def test_band_integrals_match_quadrature(name, component):
    spec = ir.get_spectrum(name)
    pts = getattr(spec, "breakpoints", {}).get(component)
    for lmin, lmax in ((1.0, 120.0), (2.0, 200.0), (3.0, 25.0)):
        q = quad(lambda f: float(spec.psd(component, f)), 1 / lmax, 1 / lmin, points=pts,
                 epsabs=0, epsrel=1e-11, limit=400)[0]
        assert spec.variance(component, lmin, lmax) == pytest.approx(q, rel=1e-8)


def test_spectrum_errors():
    with pytest.raises(VtcdError, match="not known"):
        ir.get_spectrum("sncf")
    with pytest.raises(VtcdError, match="waveband"):
        ir.TBT3352.variance("vertical", 120.0, 1.0)
    with pytest.raises(VtcdError, match="not known"):
        ir.TBT3352.psd("twist", 0.1)


# ---------------------------------------------------------------------------------------------
# Synthesis
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(ir.SPECTRA))
def test_synthesised_variance_equals_band_integral(name):
    irr = ir.synthesize(name, 1000.0, 0.1, 1.0, 120.0, seed=7)
    spec = ir.get_spectrum(name)
    assert irr.n == 10001 and irr.dx == pytest.approx(0.1) and irr.length == pytest.approx(1000)
    for c in COMPONENTS:
        v = irr.component(c)
        pts = getattr(spec, "breakpoints", {}).get(c)
        target = quad(lambda f: float(spec.psd(c, f)), 1 / 120, 1.0, points=pts, epsabs=0,
                      epsrel=1e-11, limit=400)[0]
        # the line is one whole period of the harmonic sum: the variance is exact
        assert np.mean(v ** 2) == pytest.approx(target, rel=1e-7)
        assert abs(np.mean(v)) < 1e-12
        assert irr.attrs["variance_target"][c] == pytest.approx(target, rel=1e-8)


def test_short_line_variance_within_sampling_error():
    # 100 m line, 120 m longest wave: the period is padded to 240 m and the line is a part of it
    ratios = []
    for seed in range(40):
        irr = ir.synthesize("tbt3352", 100.0, 0.1, 1.0, 120.0, seed=seed)
        assert irr.attrs["period"] >= 240.0
        ratios.append(np.mean(irr.gauge ** 2) / irr.attrs["variance_target"]["gauge"])
    assert np.mean(ratios) == pytest.approx(1.0, abs=0.1)


@pytest.mark.parametrize("name", ["tbt3352", "german-low"])
def test_welch_psd_matches_target_in_band(name):
    spec = ir.get_spectrum(name)
    irr = ir.synthesize(name, 20000.0, 0.25, 1.0, 120.0, seed=3)
    for c in COMPONENTS:
        f, s = irr.psd(c, nperseg=4096)
        band = (f > 2 / 120) & (f < 0.8)  # away from the band edges, where the window leaks
        err_db = 10 * np.log10(s[band] / spec.psd(c, f[band]))
        assert abs(err_db.mean()) < 0.2
        assert np.abs(err_db).max() < 2.0
        # outside the band the profile has (almost) no power
        out = (f > 1.2) & (f < 1.8)
        assert np.all(s[out] < 1e-3 * spec.psd(c, f[out]))


def test_same_seed_same_profile_other_seed_other_profile():
    a = ir.synthesize("german-high", 300.0, 0.2, 1.0, 120.0, seed=11)
    b = ir.synthesize("german-high", 300.0, 0.2, 1.0, 120.0, seed=11)
    c = ir.synthesize("german-high", 300.0, 0.2, 1.0, 120.0, seed=12)
    for comp in COMPONENTS:
        np.testing.assert_array_equal(a.component(comp), b.component(comp))
        # another seed: another realisation (independent ones differ by sqrt(2) sigma)
        assert np.std(a.component(comp) - c.component(comp)) > 0.5 * np.std(a.component(comp))
    # the components are drawn independently of each other (same spectrum shape, other phases)
    assert np.std(a.vertical / a.attrs["variance_target"]["vertical"] ** 0.5
                  - a.alignment / a.attrs["variance_target"]["alignment"] ** 0.5) > 0.5


def test_synthesis_input_errors():
    with pytest.raises(VtcdError, match="dx <= wavelength_min/2"):
        ir.synthesize("tbt3352", 100.0, 0.6, 1.0, 120.0)
    with pytest.raises(VtcdError, match="waveband"):
        ir.synthesize("tbt3352", 100.0, 0.1, 5.0, 2.0)
    with pytest.raises(VtcdError, match="positive length"):
        ir.synthesize("tbt3352", -1.0)
    with pytest.raises(VtcdError, match="non-negative"):
        ir.synthesize("tbt3352", 10.0, seed=-3)


# ---------------------------------------------------------------------------------------------
# The Irregularity object
# ---------------------------------------------------------------------------------------------


def test_per_rail_convention():
    irr = ir.synthesize("tbt3352", 50.0, 0.1, 1.0, 120.0, seed=2)
    np.testing.assert_allclose(irr.z("left"), irr.vertical - irr.cross_level / 2)
    np.testing.assert_allclose(irr.z("right"), irr.vertical + irr.cross_level / 2)
    np.testing.assert_allclose(irr.y(0), irr.alignment - irr.gauge / 2)
    np.testing.assert_allclose(irr.y(1), irr.alignment + irr.gauge / 2)
    z, y = irr.rails()
    assert z.shape == y.shape == (2, irr.n)
    np.testing.assert_allclose(z[1] - z[0], irr.cross_level)
    np.testing.assert_allclose(y[1] - y[0], irr.gauge)
    with pytest.raises(VtcdError, match="side"):
        irr.z("middle")


def test_interpolation_and_the_coupled_equations_table_agree():
    irr = ir.synthesize("german-low", 40.0, 0.1, 1.0, 120.0, seed=4)
    xg = irr.x[5:9]
    np.testing.assert_allclose(irr.interp(xg, "z_left"), irr.z("left")[5:9], rtol=1e-12)
    # at the midpoints of the inner cells the cubic with central-difference slopes is
    # (-g[k-1] + 9 g[k] + 9 g[k+1] - g[k+2]) / 16, its slope (11 (g[k+1] - g[k]) - (g[k+2] -
    # g[k-1])) / (8 dx)
    xm = 0.5 * (irr.x[1:-2] + irr.x[2:-1])
    g = irr.gauge
    np.testing.assert_allclose(irr.interp(xm, "gauge"),
                               (-g[:-3] + 9 * g[1:-2] + 9 * g[2:-1] - g[3:]) / 16,
                               rtol=1e-9, atol=1e-15)
    v = irr.vertical
    np.testing.assert_allclose(irr.interp(xm, "vertical", derivative=True),
                               (11 * (v[2:-1] - v[1:-2]) - (v[3:] - v[:-3])) / (8 * irr.dx),
                               rtol=1e-9, atol=1e-12)
    with pytest.raises(VtcdError, match="outside"):
        irr.interp([41.0])
    shift = 28.6  # user line coordinates -> the simulation's internal ones
    rails = irr.on_rails(shift)
    xq = np.array([0.0, 0.03, 12.345, 39.97])
    z, y, dz, dy = rails.at(xq + shift)
    for side, name in enumerate(("left", "right")):
        np.testing.assert_allclose(z[side], irr.interp(xq, f"z_{name}"), rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(y[side], irr.interp(xq, f"y_{name}"), rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(dz[side], irr.interp(xq, f"z_{name}", derivative=True),
                                   rtol=1e-7, atol=1e-12)
        np.testing.assert_allclose(dy[side], irr.interp(xq, f"y_{name}", derivative=True),
                                   rtol=1e-7, atol=1e-12)


def test_none_is_smooth_track():
    irr = Irregularity.none(12.0, 0.5)
    assert irr.n == 25 and irr.length == 12.0
    assert all(np.all(v == 0) for v in irr.components().values())
    assert np.all(irr.interp([3.3], "y_right") == 0)


def test_arrays_are_read_only():
    irr = Irregularity.none(1.0, 0.5)
    with pytest.raises(ValueError):
        irr.vertical[0] = 1.0


# ---------------------------------------------------------------------------------------------
# CSV files
# ---------------------------------------------------------------------------------------------


def test_csv_round_trip_is_exact(tmp_path):
    irr = ir.synthesize("tbt3352", 30.0, 0.25, 1.0, 120.0, seed=5)
    p = irr.to_csv(tmp_path / "irr.csv")
    back = Irregularity.from_csv(p)
    np.testing.assert_array_equal(back.x, irr.x)
    for c in COMPONENTS:
        np.testing.assert_array_equal(back.component(c), irr.component(c))
    assert back.attrs["units_in_file"] == "m" and not back.attrs["resampled"]
    assert "seed=5" in p.read_text().splitlines()[1]


def write(tmp_path, text, name="m.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_measured_per_rail_mm_and_resampling(tmp_path):
    p = write(tmp_path, "# recorded 2024\n# units: mm\nx,z_left,z_right,y_left,y_right\n"
                        "0.0,1.0,3.0,-1.0,1.0\n0.5,2.0,2.0,0.0,0.0\n1.5,0.0,4.0,1.0,2.0\n")
    irr = ir.read_csv(p, dx=0.5)
    assert irr.attrs["resampled"] and irr.attrs["units_in_file"] == "mm"
    np.testing.assert_allclose(irr.x, [0.0, 0.5, 1.0, 1.5])
    np.testing.assert_allclose(irr.vertical, [2e-3, 2e-3, 2e-3, 2e-3])
    np.testing.assert_allclose(irr.cross_level, [2e-3, 0.0, 2e-3, 4e-3])
    np.testing.assert_allclose(irr.alignment, [0.0, 0.0, 0.75e-3, 1.5e-3])
    np.testing.assert_allclose(irr.gauge, [2e-3, 0.0, 0.5e-3, 1e-3])
    np.testing.assert_allclose(irr.z("left"), [1e-3, 2e-3, 1e-3, 0.0])
    # components not given are zero; units may come from the caller
    q = write(tmp_path, "x,vertical\n0,1.5\n1,-2.5\n2,0\n", "v.csv")
    irr = ir.read_csv(q, units="mm")
    np.testing.assert_allclose(irr.vertical, [1.5e-3, -2.5e-3, 0.0])
    assert np.all(irr.gauge == 0)


BAD = [
    ("1.0,2.0\n2.0,3.0\n", "column '1.0' is not known (is the header row missing?)"),
    ("x,vertical,twist\n0,0,0\n1,0,0\n", "line 1: column 'twist' is not known"),
    ("vertical,gauge\n0,0\n1,0\n", "line 1: missing column 'x'"),
    ("x,z_left\n0,0\n1,0\n", "column 'z_left' without 'z_right'"),
    ("x,vertical\n0,0.001\n1,0.002\n1,0.001\n", "line 4: x = 1 m does not increase"),
    ("x,vertical\n0,0.001\n1,nan\n2,0\n", "line 3, column 'vertical': nan is not a finite"),
    ("x,vertical\n0,0.001\n1,abc\n", "line 3, column 'vertical': 'abc' is not a number"),
    ("x,vertical,gauge\n0,0.001\n1,0,0\n", "line 2: 2 values, the header has 3 columns"),
    ("# comment\nx,vertical\n0,0.001\n1,2.5\n", "line 4, column 'vertical': 2.5 exceeds 0.05 m"),
    ("x,vertical\n0,0.001\n", "1 data row(s)"),
    ("# units: mm\n# units: m\nx,vertical\n0,1\n1,2\n", "line 2: units declared twice"),
    ("# only comments\n", "no header row"),
    ("x,vertical,z_left,z_right\n0,0.001,0,0.002\n1,0.003,0.001,0.001\n",
     "line 3: column 'vertical' disagrees with z_left/z_right"),
]


@pytest.mark.parametrize("text,message", BAD)
def test_bad_csv_one_line_errors(tmp_path, text, message):
    p = write(tmp_path, text, "bad.csv")
    with pytest.raises(VtcdError) as exc:
        ir.read_csv(p)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(str(p))
    assert message in msg


def test_units_conflict_and_missing_file(tmp_path):
    p = write(tmp_path, "# units: mm\nx,vertical\n0,1\n1,2\n")
    with pytest.raises(VtcdError, match="declares units mm but units m"):
        ir.read_csv(p, units="m")
    with pytest.raises(VtcdError, match="does not exist"):
        ir.read_csv(tmp_path / "nope.csv")


def test_millimetre_file_refuses_a_spike(tmp_path):
    p = tmp_path / "mm.csv"
    p.write_text("# units: mm\nx,vertical\n0,0.5\n1,1e6\n2,0.3\n")
    with pytest.raises(VtcdError, match="line 4, column 'vertical': 1e\\+06 mm exceeds 50 mm"):
        ir.read_csv(p)
    p.write_text("# units: mm\nx,vertical\n0,0.5\n1,12.0\n2,0.3\n")
    assert ir.read_csv(p).vertical[1] == pytest.approx(0.012)
