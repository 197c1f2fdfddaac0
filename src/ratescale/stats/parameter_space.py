"""The parameter space both fits search: the five fibre slots of one strain rate, as logarithms.

A fit at one rate varies the fibre parameters (l0, m, P_gr, mu_G, delta_G) -- the *slots* --
through their logarithms, so that bounds are positivity and standard errors are relative. The
mean-curve fit (:mod:`ratescale.stats.mean_curve_fit`) and the maximum-likelihood fit
(:mod:`ratescale.stats.ml_fit`) share what is defined here: the slot names and their
model-file names, the bounds, the rules that fix a slot the data cannot identify, and the
standard errors from a curvature matrix. SI units (m, Pa). No file I/O.
"""

from __future__ import annotations

import math

import numpy as np

from ratescale.stats import likelihood as lk

#: "Very large" RVE size (m) used where every specimen is smaller than the RVE (paper: l0 -> inf).
L_INF = 1.0e3
#: Names of the five per-rate slots (fibre parameters at one rate), in optimiser order.
SLOTS = ("l0", "m", "p_gr", "mu", "delta")
#: Their names in the static set and in the rate functions of the model file.
STATIC_NAMES = ("l0s", "m0", "p_gr0", "mu0", "delta0")
RATE_NAMES = ("l0", "f", "g", "p", "q")


def from_log(x: np.ndarray) -> lk.RateParameters:
    """The fibre parameters of the log slots ``x`` (shape (5,), in :data:`SLOTS` order)."""
    return lk.RateParameters(*np.exp(x))


def model_values(p: lk.RateParameters, s: lk.RateParameters, static: bool) -> dict:
    """The model-file quantities of ``p``: the static set itself (:data:`STATIC_NAMES`), or
    above the static rate the rate functions, ratios to the static set ``s``
    (:data:`RATE_NAMES`; l0 as it is)."""
    if static:
        return {"l0s": p.l0, "m0": p.m, "p_gr0": p.p_gr, "mu0": p.mu, "delta0": p.delta}
    return {"l0": p.l0, "f": p.m / s.m, "g": p.p_gr / s.p_gr, "p": p.mu / s.mu,
            "q": p.delta / s.delta}


def parameter_key(i: int, k: int, rates) -> str:
    """"name@rate" of slot k at rate i, in model-file terms (e.g. "p@100000")."""
    return f"{(STATIC_NAMES if i == 0 else RATE_NAMES)[k]}@{rates[i]:g}"


def log_bounds(static: bool, sizes, mean, base: lk.RateParameters | None):
    """Log-space bounds (lo, hi) of the five slots.

    They keep the model well defined and, above the static rate, keep the rate functions in a
    physically plausible range around the static set ``base`` (f in [0.5, 100], g <= 100,
    p in [0.2, 20], q in [0.05, 20]); without them a flat mean curve lets the optimiser trade a
    degenerate tail (m -> 1) against the core.
    """
    d_min, d_max = float(sizes.min()), float(sizes.max())
    m_lo, m_hi = float(np.nanmin(mean)), float(np.nanmax(mean))
    if static:
        lo = [0.05 * d_min, 2.0, 1e-9, 0.2 * m_lo, 1e-3 * m_hi]
        hi = [10.0 * d_max, 500.0, 0.2, 5.0 * m_hi, 2.0 * m_hi]
    else:
        b = base
        lo = [0.2 * b.l0, 0.5 * b.m, 1e-15, max(0.2 * b.mu, 0.2 * m_lo), 0.05 * b.delta]
        hi = [10.0 * d_max, 100.0 * b.m, min(0.2, 100.0 * b.p_gr), 20.0 * b.mu, 20.0 * b.delta]
    return np.log(lo), np.log(hi)


def fix_rule(k: int, x, static: bool, prev, std, d_max: float, how: str,
             opts) -> tuple[float, str]:
    """Log value and reason for fixing slot ``k`` that the data cannot identify (the paper's
    rules, see :mod:`ratescale.stats.calibrate`); ``opts`` is the
    :class:`~ratescale.stats.fit_options.FitOptions` (its priors), ``prev`` the previous
    rate's log slots, ``std`` the std per size."""
    if k == 0 and math.exp(x[0]) >= d_max:
        return math.log(L_INF), (f"every specimen (D <= {d_max:.3g} m) is smaller than the "
                                 f"RVE: l0 set very large ({L_INF:g} m), as the paper does")
    if static and k in (1, 2):
        v = opts.prior_m0 if k == 1 else opts.prior_p_gr0
        return math.log(v), f"tail not identifiable ({how}): fixed at the prior {v:g}"
    if static and k == 4:
        return math.log(float(std[0])), (f"not identifiable ({how}): fixed at the std of the "
                                         "smallest size")
    if static:
        return float(x[k]), f"not identifiable ({how}): kept at its estimate"
    what = ("power-law tail too short to be determined (paper: above 7500/s)"
            if k in (1, 2) else "not identifiable")
    return float(prev[k]), f"{what} ({how}): held at the previous rate's value"


def sd_from_curvature(w: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """sqrt(diag(H^-1)) from the eigenpairs of a curvature matrix H.

    Eigenvalues are floored at 1e-12 of the largest (a flat or negative direction does not
    make its parameters "exactly known", as a pseudo-inverse would): their parameters get a
    huge, finite variance and show up as non-identifiable.
    """
    floor = 1e-12 * max(float(np.abs(w).max()), 1e-300)
    return np.sqrt((vec**2 / np.maximum(w, floor)[None, :]).sum(axis=1))
