"""Wheel-rail contact: Hertz normal contact and tangential creep forces (SI units).

Sign convention of the creep forces: Kalker's (the force the rail exerts on the wheel opposes the
creepage of the wheel relative to the rail); see :mod:`vtcd.contact.creep`.
"""

from vtcd.contact.creep import (
    creepages,
    fastsim,
    fastsim_reference,
    flexibilities,
    kalker_coefficients,
    kalker_linear,
    polach,
    she_saturate,
    shen_hedrick_elkins,
    wheelset_creepages,
)
from vtcd.contact.geometry import (
    ContactState,
    ContactTable,
    WheelsetGeometry,
    contact_table,
    equivalent_conicity,
)
from vtcd.contact.normal import (
    HertzPatch,
    combined_modulus,
    hertz_coefficients,
    hertz_constant,
    hertz_force,
    hertz_patch,
    hertz_theta,
)

from vtcd.contact.profiles import Profile, load_profile, read_simpack, read_text, write_simpack
from vtcd.contact.builtin_profiles import (
    builtin_profile,
    circular_rail,
    conical_wheel,
    rail_60e1,
    rail_chn60,
    s1002,
)

__all__ = [
    "ContactState", "ContactTable", "Profile", "WheelsetGeometry", "builtin_profile",
    "circular_rail", "conical_wheel", "contact_table", "equivalent_conicity", "load_profile",
    "rail_60e1", "rail_chn60", "read_simpack", "read_text", "s1002", "write_simpack",
    "HertzPatch",
    "combined_modulus",
    "creepages",
    "fastsim",
    "fastsim_reference",
    "flexibilities",
    "hertz_coefficients",
    "hertz_constant",
    "hertz_force",
    "hertz_patch",
    "hertz_theta",
    "kalker_coefficients",
    "kalker_linear",
    "polach",
    "she_saturate",
    "shen_hedrick_elkins",
    "wheelset_creepages",
]
