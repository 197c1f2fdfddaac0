"""Joint calibration (``ratescale.stats.joint_fit``), its model structures
(``joint_model``) and the variance of a field mean (``field_average``).

Oracles: adaptive quadrature of the defining double integrals and the series/asymptote of the
closed form; a Monte Carlo of ``ratescale.meso.fields.sample`` (the generator itself) and the
generator's exact covariance (``gaussian_covariance``); quadrature of the model densities for
their normalisation and moments; permuted and re-ordered copies of one table for the fit's
invariance. Synthetic tables are sampled from a known model, so the tests need no store.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import integrate

from ratescale.meso.fields import FieldSpec, field_basis, gaussian_covariance, sample
from ratescale.stats.field_average import (
    field_mean_cov,
    rectangle_variance,
    rectangle_variance_numeric,
    side_variance,
    square_variance,
)
from ratescale.stats.joint_fit import (
    JointData,
    JointOptions,
    held_out_joint,
    joint_fit,
    model_form_error,
    predict_with_intervals,
    presets,
    profile_l0s,
)
from ratescale.stats.joint_model import JointModel, Structure, hinge

from ratescale.stats.strength_table import StrengthTable

from joint_tables import sample_table

LA = 24e-6


# ---------------------------------------------------------------- variance of a field mean
@pytest.mark.parametrize("t", [0.004, 0.05, 0.5, 1.0, 2.083, 5.0, 16.7, 33.3])
def test_side_variance_is_the_double_integral(t):
    length = t * LA
    val, _ = integrate.dblquad(lambda y, x: math.exp(-((x - y) / LA) ** 2), 0.0, length, 0.0,
                               length, epsabs=1e-15, epsrel=1e-12)
    assert side_variance(t) == pytest.approx(val / length ** 2, rel=1e-9)


def test_side_variance_limits_and_monotone():
    t = np.array([1e-8, 1e-4, 5e-3])
    assert side_variance(t) == pytest.approx(1 - t ** 2 / 6 + t ** 4 / 30, rel=1e-12)
    big = np.array([8.0, 30.0, 300.0])
    assert side_variance(big) == pytest.approx(math.sqrt(math.pi) / big - 1 / big ** 2,
                                               rel=1e-12)
    grid = np.linspace(0, 50, 2001)
    v = side_variance(grid)
    assert v[0] == 1.0 and np.all(np.diff(v) < 0)
    # continuity across the switch to the series
    assert side_variance(1e-2 - 1e-12) == pytest.approx(side_variance(1e-2 + 1e-12), rel=1e-12)
    # the series and the closed form agree where both are accurate
    t = 0.05
    assert side_variance(t) == pytest.approx(1 - t ** 2 / 6 + t ** 4 / 30 - t ** 6 / 168, rel=1e-13)


def test_rectangle_variance_against_numeric_and_separable():
    for a, b in [(50e-6, 50e-6), (30e-6, 200e-6), (800e-6, 400e-6)]:
        assert rectangle_variance(a, b, LA) == pytest.approx(
            rectangle_variance_numeric(a, b, LA), rel=1e-8)
    assert square_variance(100e-6, LA) == pytest.approx(rectangle_variance(100e-6, 100e-6, LA))
    # the D^-1 law of a large square: std of the mean -> sqrt(pi) l_a / D
    d = 1e-2
    assert math.sqrt(square_variance(d, LA)) * d / (math.sqrt(math.pi) * LA) == pytest.approx(
        1.0, rel=2e-3)


def _square_points(side, n):
    g = (np.arange(n) + 0.5) / n * side
    x, y = np.meshgrid(g, g, indexing="ij")
    return np.c_[x.ravel(), y.ravel(), np.full(n * n, 5e-6)]


def test_variance_of_the_generated_field_mean_matches_the_closed_form():
    """Monte Carlo of meso.fields.sample: the variance of the mean of h_hat over a 50 um
    square (20 x 20 points) against the closed form. With N = 8000 realizations the sample
    variance has a relative standard error sqrt(2/(N-1)) = 1.6 %; the test allows 4 of them
    (99.99 % two-sided) plus 1.5 % for the EOLE truncation and the 20 x 20 discretisation,
    which the generator's exact covariance bounds separately (0.2 % here)."""
    spec = FieldSpec()
    side = 50e-6
    size = np.array([side, side, 10e-6])
    pts = _square_points(side, 20)
    basis = field_basis(size, spec)
    rng = np.random.default_rng(20261224)
    n = 8000
    means = np.empty(n)
    hmeans = np.empty(n)
    for k in range(n):
        s = sample(pts, size, spec, rng, basis=basis)
        means[k] = s.gaussian.mean()
        hmeans[k] = s.h.mean()
    closed = float(square_variance(side, LA))
    rse = math.sqrt(2.0 / (n - 1))
    assert abs(means.var(ddof=1) / closed - 1.0) < 4 * rse + 0.015
    # the generator's exact variance of the same discrete mean
    i, j = np.meshgrid(np.arange(len(pts)), np.arange(len(pts)), indexing="ij")
    exact = gaussian_covariance(pts[i.ravel()], pts[j.ravel()], size, spec, basis=basis).mean()
    assert exact / closed == pytest.approx(1.0, abs=0.015)
    # the CoV of the mean of h (nearly Gaussian marginal, CoV 0.2): first order
    cov_h = hmeans.std(ddof=1) / hmeans.mean()
    assert cov_h / float(field_mean_cov(side, LA, 0.2)) == pytest.approx(1.0, abs=2 * rse + 0.03)


# ---------------------------------------------------------------- model structures
def test_hinge_is_zero_at_the_reference_and_monotone():
    x = np.linspace(0, 6, 301)
    h = hinge(x, 4.0, 0.5, 0.0)
    assert h[0] == pytest.approx(0.0, abs=1e-15)
    assert np.all(np.diff(h) > 0) and h[-1] == pytest.approx(2.0, abs=0.02)


def _model(variant, **kw):
    st = Structure(variant, **kw)
    base = {"ln_l0s": math.log(25e-6), "ln_mu0": math.log(135e6), "ln_delta0": math.log(20e6),
            "ln_m0": math.log(30.0), "ln_p_gr0": math.log(1e-3), "ln_ld4": math.log(150e-6),
            "b_d": 0.55, "a_l": 2.0, "c_l": 4.0, "a_p": 0.2, "c_p": 4.5, "a_q": -0.2,
            "c_q": 4.0, "a_f": 0.1, "c_f": 4.0, "a_g": -0.5, "c_g": 4.0,
            "ln_kappa": math.log(0.9)}
    return JointModel(st, np.array([base[n] for n in st.names]), 0.0)


STRUCTURES = [dict(variant="paper"), dict(variant="field", kappa=1.0),
              dict(variant="chains"), dict(variant="chains", core_functions=("p", "q")),
              dict(variant="chains", transition=None, chain_field=False),
              dict(variant="chains", tail="rate")]


@pytest.mark.parametrize("kw", STRUCTURES)
def test_densities_are_normalised_and_give_the_moments(kw):
    """For every structure: the density integrates to 1, its first two moments are those the
    fit uses, log sf agrees with the integral of the density, and the quantile inverts it."""
    kw = dict(kw)
    model = _model(kw.pop("variant"), **kw)
    sizes = np.array([50e-6, 200e-6, 800e-6])
    for rate in (1.0, 1e4, 2e5):
        cd = model.cell(sizes, rate)
        mean, std = cd.moments()
        assert np.all(np.isfinite(mean)) and np.all(std > 0)
        for j in range(sizes.size):
            lo, hi = mean[j] - 12 * std[j], mean[j] + 12 * std[j]
            x = np.linspace(max(lo, 1.0), hi, 6001)
            pdf = np.exp(cd.log_pdf(j, x))
            mass = integrate.simpson(pdf, x=x)
            m1 = integrate.simpson(pdf * x, x=x) / mass
            sd = math.sqrt(integrate.simpson(pdf * (x - m1) ** 2, x=x) / mass)
            assert mass == pytest.approx(1.0, abs=2e-4)
            assert m1 == pytest.approx(mean[j], rel=2e-4)
            assert sd == pytest.approx(std[j], rel=5e-3)
            q = cd.quantile(j, 0.05)
            assert math.exp(float(cd.log_sf(j, np.array([q]))[0])) == pytest.approx(0.95,
                                                                                     rel=1e-6)


def test_chains_reduce_to_the_static_chain_below_the_chain_length():
    """Without the field part, a specimen smaller than l_d is the paper's static chain."""
    from ratescale.stats import likelihood as lk

    model = _model("chains", transition=None, chain_field=False, kappa=1.0)
    rate = 1.0            # l_d(1/s) = 150 um * 1e4^0.55: far above the sizes
    sizes = np.array([50e-6, 100e-6, 400e-6])
    fp = model.fibre(rate)
    ref = lk.moments(sizes, lk.RateParameters(model.l0s, fp.m, fp.p_gr, fp.mu, fp.delta),
                     model.l0s)
    got = model.moments(sizes, rate)
    # 401-point Simpson here, 801 there: 1e-5
    assert np.allclose(got[0], ref[0], rtol=1e-5) and np.allclose(got[1], ref[1], rtol=1e-4)


def test_chains_std_falls_as_the_field_mean_far_above_the_chain_length():
    model = _model("chains")
    fp = model.fibre(2e5)
    assert fp.l0 < 30e-6
    sizes = np.array([400e-6, 800e-6, 1600e-6])
    mean, std = model.moments(sizes, 2e5)
    assert np.ptp(mean) / mean[0] < 1e-3     # the mean stays (nearly) that of one chain
    slope = np.diff(np.log(std)) / np.diff(np.log(sizes))
    assert np.all(slope < -0.9) and np.all(slope > -1.1)   # ~ D^-1


# ---------------------------------------------------------------- the joint fit
# The fit-machinery tests below generate from, and fit, the chains structure with the field
# mean over the whole specimen (field_average="specimen", the default they were written for):
# with the crack-band field part l0s is less well identified by
# this small table (160 specimens per rate, 50-400 um; profile 95 % interval 9.5-26 um at seed
# 7, estimate 13.7 um against 25) -- see test_crack_band_fit_contains_the_generating_l0s.
TRUTH = _model("chains", field_average="specimen")
RATES = (1.0, 3e3, 3e4, 2e5)
SIZES = (50e-6, 100e-6, 200e-6, 400e-6)


@pytest.fixture(scope="module")
def table():
    return sample_table(TRUTH, SIZES, RATES)


FAST = dict(max_starts=2, max_nfev=60)


def _fit(table, objective="wls", variant="chains", **kw):
    if variant == "chains":
        kw.setdefault("field_average", "specimen")
    st = Structure(variant, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return joint_fit(table, JointOptions(st, objective=objective, **FAST))


@pytest.mark.parametrize("field_average", ["specimen", "crack_band"])
@pytest.mark.parametrize("objective", ["wls", "ml"])
def test_fit_does_not_depend_on_row_or_rate_order(table, objective, field_average):
    ref = _fit(table, objective, field_average=field_average)
    perm = np.random.default_rng(1).permutation(len(table))
    shuffled = table.subset(perm)
    # the rates in reverse order, and each rate's rows reversed
    order = np.concatenate([np.flatnonzero(table.rate_per_s == r)[::-1] for r in RATES[::-1]])
    reordered = table.subset(order)
    for other in (shuffled, reordered):
        got = _fit(other, objective, field_average=field_average)
        assert np.allclose(got.model.x, ref.model.x, rtol=0, atol=1e-9)
        assert got.objective == pytest.approx(ref.objective, rel=1e-12)


def test_fit_recovers_the_generating_model(table):
    fit = _fit(table)
    assert fit.model.l0s == pytest.approx(TRUTH.l0s, rel=0.25)
    for r in RATES:
        m, s = fit.model.moments(np.array([800e-6]), r)     # extrapolated 2x
        m0, s0 = TRUTH.moments(np.array([800e-6]), r)
        assert m[0] == pytest.approx(m0[0], rel=0.02)
        assert s[0] == pytest.approx(s0[0], rel=0.35)


def test_several_starts_and_a_finite_covariance(table):
    fit = _fit(table)
    assert fit.starts_tried == 2 and len(fit.start_objectives) == 2
    assert fit.objective <= min(fit.start_objectives) + 1e-9
    assert np.all(np.isfinite(fit.covariance))
    assert all(np.isfinite(v) and np.isfinite(s) for v, s in fit.parameters().values())


def test_profile_interval_of_l0s_contains_the_estimate(table):
    fit = _fit(table)
    prof = profile_l0s(fit, points=7)
    lo, hi = prof.interval
    assert np.all(np.isfinite(prof.objective))
    assert prof.objective.min() >= fit.objective - 1e-4 * max(1.0, abs(fit.objective))
    assert lo <= fit.model.l0s <= hi or not (np.isfinite(lo) and np.isfinite(hi))
    slo, shi = prof.scaled_interval
    assert (np.isnan(slo) or slo <= lo) and (np.isnan(shi) or shi >= hi)


@pytest.mark.parametrize("name", sorted(presets()))
def test_every_preset_fits_and_predicts_finite_numbers(table, name):
    opts = presets()[name]
    opts = JointOptions(opts.structure, objective="wls", std_weight=opts.std_weight, **FAST)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = joint_fit(table, opts)
        p = predict_with_intervals(fit, 800e-6, 3e4, 70)
    vals = [p.mean_pa, p.std_pa, *p.quantiles_pa.values(), *p.mean_interval_pa,
            *p.std_interval_pa]
    assert all(np.isfinite(v) and v > 0 for v in vals)
    assert p.mean_interval_pa[0] <= p.mean_pa <= p.mean_interval_pa[1]
    assert p.std_interval_pa[0] <= p.std_pa <= p.std_interval_pa[1]
    assert p.quantiles_pa[0.01] < p.quantiles_pa[0.05] < p.mean_pa


def test_model_form_error_and_held_out_check(table):
    opts = JointOptions(Structure("chains", field_average="specimen"), **FAST)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mfe = model_form_error(table, opts, SIZES)
        check, extras = held_out_joint(table, SIZES[:3], options=opts)
    assert mfe.left_out_size == SIZES[-1] and mfe.distance == pytest.approx(1.0)
    assert np.all(mfe.mean_var >= 0) and np.all(mfe.std_var >= 0)
    assert mfe.at(1e4, 0.0) == (0.0, 0.0)
    v1, v2 = mfe.at(3e4, 1.0), mfe.at(3e4, 2.0)
    assert v2[0] == pytest.approx(4 * v1[0]) and v2[1] == pytest.approx(4 * v1[1])
    assert check.test_sizes_m == (SIZES[-1],) and len(check.cells) == len(RATES)
    s = check.summary()
    assert np.isfinite(s["worst_mean_error"]) and s["intervals_judged"] == 2 * len(RATES)
    assert abs(s["worst_mean_error"]) < 0.03
    assert extras["fit_seconds"] > 0


def test_joint_data_groups_sorted_cells(table):
    data = JointData.from_table(table)
    assert np.all(np.diff(data.rates) > 0)
    for i in range(data.rates.size):
        assert np.all(np.diff(data.sizes[i]) > 0)
        for b in data.broken[i]:
            assert np.all(np.diff(b) >= 0)
