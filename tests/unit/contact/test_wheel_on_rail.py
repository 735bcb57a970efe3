"""Each wheel's approach over its own rail: the contact tables' model against one rigid wheel
over its rail computed straight from the two profile curves (`vtcd.contact.wheel_on_rail`),
for a rail shifted laterally on its own under a wheelset that stays where it is."""

import numpy as np
import pytest

from vtcd.contact.builtin_profiles import builtin_profile, circular_rail, conical_wheel
from vtcd.contact.geometry import WheelsetGeometry
from vtcd.contact.wheel_on_rail import WheelOverRail
from vtcd.contact.wheelrail import F, build_tables

RIGHT, LEFT = 1, 0


@pytest.fixture(scope="module")
def tables():
    return build_tables()


@pytest.fixture(scope="module")
def one_wheel():
    return WheelOverRail(builtin_profile("s1002", "wheel"), builtin_profile("chn60", "rail"),
                         WheelsetGeometry(nominal_radius=0.43))


def rigid(tables, d):
    """Height and roll of the wheelset in the tables' rigid two-point configuration at d."""
    row = tables.at(RIGHT, d)
    return -row[F["VERT"]], row[F["ROLL"]]


def model_after_shift(tables, side, d, u):
    """The model's approach (largest over the wheel's points) with that wheel's rail moved by
    u under the wheelset held in its rigid configuration at d."""
    z, roll = rigid(tables, d)
    return float(np.max(tables.approach(side, d - u, z, roll)))


def test_one_wheel_reference_on_a_cone_rises_by_the_cone_slope():
    """A straight cone of slope s over a circular rail head: shifting the rail by u under the
    wheel (no roll) changes the penetration by s u exactly while the contact stays on the
    cone (the wheel point over the contact is s u lower, the rail's contact point unmoved)."""
    s = 0.05
    ref = WheelOverRail(conical_wheel(s), circular_rail(0.3),
                        WheelsetGeometry(gauge_height=0.002))  # the arc is 2.2 mm deep
    for u in (-2e-3, -3e-4, 4e-4, 1.5e-3):
        # the right rail moved right by u (the left rail left): the rail's contact point lies
        # u nearer the wheel's field side, where the cone is s u smaller
        assert ref.penetration(RIGHT, -u, 0.0, 0.0) == pytest.approx(-s * u, abs=1e-10)
        assert ref.penetration(LEFT, u, 0.0, 0.0) == pytest.approx(-s * u, abs=1e-10)
    assert ref.penetration(RIGHT, 0.0, 2e-4, 0.0) == pytest.approx(2e-4, abs=1e-12)


@pytest.mark.parametrize("d", [0.0, 3e-3, 6.0e-3, 6.4e-3, 7e-3, 8e-3, -6.45e-3])
def test_the_tables_rigid_configuration_just_touches_in_the_one_wheel_reference(tables,
                                                                                one_wheel, d):
    """The tables' rigid configuration (solved by `vtcd.contact.geometry` for both wheels at
    once, rolled up to 8 mrad) puts each wheel on its rail with no penetration and no gap in
    the reference (within the tables' 1 um vertical tolerance)."""
    z, roll = rigid(tables, d)
    for side in (LEFT, RIGHT):
        assert one_wheel.penetration(side, d, z, roll) == pytest.approx(0.0, abs=2e-7)


TREAD = [(3e-3, u) for u in (-2e-4, 2e-4)] + [(6e-3, u) for u in (-2e-4, 2e-4)]
FLANGE = [(d, u) for d in (6.3e-3, 6.4e-3, 6.5e-3, 7e-3, 8e-3) for u in (-2e-4, -5e-5, 5e-5,
                                                                            2e-4)]


@pytest.mark.parametrize("d, u", TREAD)
def test_a_shift_of_one_rail_under_a_tread_contact_moves_that_wheel_as_one_wheel_on_it(
        tables, one_wheel, d, u):
    """The right wheel on its tread (contact angles 0.08 and 0.41 rad), the right rail moved
    by u = +-0.2 mm: the approach is the one-wheel reference's within 1.5 % (the tables read at
    d for both wheels, ``VERT(d) - ROLL(d) yc``, gave 3.5 % and 19 % too much here)."""
    exact = one_wheel.penetration(RIGHT, d - u, *rigid(tables, d))
    assert abs(exact) > 1.5e-5
    assert model_after_shift(tables, RIGHT, d, u) == pytest.approx(exact, rel=0.015)


@pytest.mark.parametrize("d, u", FLANGE)
def test_a_shift_of_one_rail_under_a_flange_contact_moves_that_wheel_as_one_wheel_on_it(
        tables, one_wheel, d, u):
    """The right wheel on its flange flank (contact angle up to 1.22 rad, slope 2.8), its rail
    moved by u: the approach changes as the one-wheel reference's, within 1 %, about
    tan(angle) u (the tables read at d for both wheels gave up to 6 times that: the wheelset's
    rigid-contact rise and roll at the shifted d carry the other wheel's tread); the left wheel
    on its mirror image alike."""
    exact = one_wheel.penetration(RIGHT, d - u, *rigid(tables, d))
    assert abs(exact) > 3e-5
    assert model_after_shift(tables, RIGHT, d, u) == pytest.approx(exact, rel=0.01)
    assert model_after_shift(tables, LEFT, -d, -u) == pytest.approx(exact, rel=0.01)


def test_on_its_rigid_contact_roll_the_wheelset_reads_the_tables_at_d(tables):
    """A wheelset at the rigid-contact roll of its d (the wheelset and both rails shifted
    together, any height): each wheel's approach is the tables' rigid-configuration formula at
    d, z + roll yc + VERT(d) - ROLL(d) yc - GAP(d), to round-off, at and between the nodes."""
    rng = np.random.default_rng(7)
    nodes = tables.nodes
    d = np.concatenate([nodes[1:-1], rng.uniform(nodes[0], nodes[-1], 400),
                        0.5 * (nodes[1:] + nodes[:-1])])
    z = rng.uniform(-3e-4, 3e-4, d.size) - tables.at(RIGHT, d)[F["VERT"]]
    roll = tables.at(RIGHT, d)[F["ROLL"]]
    for side in (LEFT, RIGHT):
        row = tables.at(side, d)
        for k, p in enumerate(("", "2")):
            yc = row[F["YC" + p]]
            at_d = z + roll * yc + row[F["VERT"]] - row[F["ROLL"]] * yc - row[F["GAP" + p]]
            np.testing.assert_allclose(tables.approach(side, d, z, roll)[k], at_d, rtol=0,
                                       atol=1e-12)


@pytest.mark.parametrize("d", [3e-3, 6.0e-3, 6.4e-3, 7e-3])
def test_a_roll_of_the_wheelset_moves_each_wheel_as_one_wheel_on_its_rail(tables, one_wheel, d):
    """The wheelset held at d, rolled by +-0.2 mrad off its rigid-contact roll: each wheel's
    approach per unit roll is the one-wheel reference's within 0.01 m/rad. The roll lifts a
    wheel's contact point by yc phi and moves it sideways by -radius phi, which the contact
    slope turns into tan(angle) radius phi: on the flank (d = 6.4 mm) the right wheel's
    sensitivity is -0.51 m/rad against yc = +0.72 m."""
    z, roll = rigid(tables, d)
    h = 2e-4
    for side in (LEFT, RIGHT):
        exact = [one_wheel.penetration(side, d, z, roll + e) for e in (-h, h)]
        model = [np.max(tables.approach(side, d, z, roll + e)) for e in (-h, h)]
        assert (model[1] - model[0]) / (2 * h) == pytest.approx(
            (exact[1] - exact[0]) / (2 * h), abs=0.01)
