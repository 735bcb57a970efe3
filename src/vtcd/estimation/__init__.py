"""Track state estimation (paper Section 3 and estimators that identify the distribution).

* :mod:`vtcd.estimation.measured`: measured CSV / netCDF input and ``--export-measured``.
* :mod:`vtcd.estimation.padmap`: the default estimator, a per-pad stiffness map by
  Gauss-Newton on the coupled model, then :mod:`vtcd.estimation.hierarchical` for
  theta = (family, mean, CV, correlation length).
* :mod:`vtcd.estimation.paper`: the paper's method (eqs. 13-17, Algorithm 1).
"""
