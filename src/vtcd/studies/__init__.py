"""The paper's studies as library code, each a module the ``vtcd`` commands call.

* :mod:`vtcd.studies.section23` -- Section 2.3: the SHE-saturated Kalker creep forces against
  FASTSIM on creepage sweeps and a hunting-wheelset history (``vtcd contact compare-fastsim``).
* :mod:`vtcd.studies.section41` -- Section 4.1: the influence of random rail-pad and CA-mortar
  stiffness on the responses (Figures 6-11): cases, responses, statistics;
  :mod:`vtcd.studies.section41_run` runs its ensembles and writes its figures and summaries
  (``vtcd study``).
* :mod:`vtcd.studies.section42` -- Section 4.2: estimating the rail-pad stiffness distribution (Figures 12-15).
"""
