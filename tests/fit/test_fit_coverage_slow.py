"""Slow: repeated round trips check that the reported standard errors are calibrated.

For 30 independent Monte-Carlo tables (70 realizations per cell, rates 1 and 1e5/s, the tail
priors at the truth) the mean-curve fit's mu0 and high-rate mu must fall within 2 of their own
standard errors of the truth in at least 24 of 30 replicates. If the SEs were right the
expected count is 28.5 (95 %); P(count < 24 | p = 0.95) = 0.003, so a failure means the SEs
are too small, not bad luck.
"""

import math

import numpy as np
import pytest

from test_fit_calibrate import OPTS, STATIC, sampled_table

from ratescale.stats import calibrate as cal
from ratescale.stats.fit_options import FitOptions


@pytest.mark.slow
def test_standard_errors_cover_the_truth():
    hits = {"mu0": 0, "mu_high": 0}
    replicates = 30
    for k in range(replicates):
        table = sampled_table(70, np.random.default_rng(1000 + k), rates=[1.0, 1e5])
        res = cal.fit_table(table, FitOptions(maximum_likelihood=False, **OPTS))
        st, high = res.rate_fits
        hits["mu0"] += abs(math.log(st.params.mu / STATIC.mu)) < 2 * st.log_se["mu"]
        hits["mu_high"] += abs(math.log(high.params.mu / (2 * STATIC.mu))) < 2 * high.log_se["mu"]
    print(hits)
    assert hits["mu0"] >= 24, hits
    assert hits["mu_high"] >= 24, hits
