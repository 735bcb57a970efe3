"""Random fields of track parameters along the line (paper Sections 3 and 4.1).

Three pieces, each a plain-array function or a small immutable object:

* **Marginals** (eq. 18, eq. 19): from the normal's mean M and coefficient of variation CV, a
  uniform, a normal and a log-normal distribution with the same 1 % and 99 % quantiles, as
  frozen ``scipy.stats`` distributions (:func:`marginals`, :func:`make_marginal`); any other
  continuous ``scipy.stats`` distribution by name (:func:`marginal_from_scipy`).
* **Correlation along the line** (eq. 13): a Gaussian copula. The target correlation of the
  *parameter values* falls linearly, either as the triangular model rho(d) = max(0, 1 - d/L_c)
  with a correlation length L_c in metres (:class:`Triangular`) or as the paper's N-scaled form
  rho(g, h) = R1 - |g - h| (R1 - R0) / N (:class:`PaperLinear`). The Gaussian-space correlation
  that yields this target after the marginal transform is found by the Nataf transformation
  (:class:`Nataf`). Long lines are generated without an N x N factorisation: an exact
  moving-average construction where it applies, else exact circulant embedding; the dense
  Cholesky factor is kept for checks (:class:`RandomField`).
* **Algorithm 1** (acceptance-rejection from a tabulated PDF), literally as the paper states it,
  and the exact inverse-CDF sampler of the same tabulated PDF.

Reproducibility: sample ``i`` of an ensemble draws only from the generator
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))`` (:func:`sample_rngs`), which is
what ``SeedSequence(seed).spawn(n)[i]`` gives, so a sample is the same whatever the batching.

SI units throughout (a stiffness in N/m, a spacing or correlation length in m).
"""

from vtcd.fields.correlation import (
                                     DENSE_LIMIT,
                                     CustomCorrelation,
                                     Independent,
                                     Nataf,
                                     PaperLinear,
                                     Triangular,
)
from vtcd.fields.marginals import (
                                     TAIL,
                                     Marginal,
                                     cv_limit,
                                     make_marginal,
                                     marginal_from_scipy,
                                     marginals,
                                     quantile_z,
)
from vtcd.fields.random_field import (
                                     RandomField,
                                     draw_by_sample,
                                     field_from_spec,
                                     sample_cross_correlated,
                                     sample_rngs,
)
from vtcd.fields.tabulated import (
                                     acceptance_rejection_paper,
                                     inverse_cdf_sample,
                                     paper_algorithm_density,
                                     tabulated_cdf,
                                     tabulated_ppf,
)

__all__ = [
    "TAIL", "DENSE_LIMIT",
    "Marginal", "marginals", "make_marginal", "marginal_from_scipy", "quantile_z", "cv_limit",
    "Independent", "Triangular", "PaperLinear", "CustomCorrelation", "Nataf", "RandomField",
    "sample_rngs", "sample_cross_correlated", "field_from_spec", "draw_by_sample",
    "acceptance_rejection_paper", "inverse_cdf_sample", "tabulated_cdf", "tabulated_ppf",
    "paper_algorithm_density",
]
