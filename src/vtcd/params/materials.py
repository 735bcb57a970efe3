"""Wheel and rail steel for the contact (one place for the constants every contact model uses).

G = 80 GPa is the shear modulus of wheel and rail steel in Kalker's tables and programs
(J. J. Kalker, Three-Dimensional Elastic Bodies in Rolling Contact, Kluwer 1990); nu = 0.28 is
a typical Poisson's ratio of rail steel (EN 13674-1 grades: E = 206-210 GPa, nu = 0.27-0.30).
"""

STEEL_SHEAR_MODULUS = 8.0e10  # Pa
STEEL_POISSON_RATIO = 0.28  # 1
