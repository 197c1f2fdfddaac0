"""The revisited claims' statistics against mathematics: the crack-position tests against the
exact binomial sum and the chi-square law, the size slope's bootstrap interval by its Monte-Carlo
coverage, the field-mean slopes against quadrature, claim 6's interval logic and the delta
method of a joint fit's l0 against the hinge's analytic gradient."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import special, stats

from ratescale.study.claims import WELL_ABOVE_FIELD
from ratescale.study.measures import crack_positions, position_histogram, uniformity_tests
from ratescale.study.model_verdicts import (RveSizes, claim_l0, claim_l0_sizes,
                                            claim_std_size_effect, combine_outcomes,
                                            field_mean_slopes, joint_report,
                                            one_sided_outcome, rve_sizes_joint,
                                            two_sided_outcome, verdict_of_parts)
from ratescale.study.statistics import (BOOTSTRAP_SEED, Grid, boot_indices, cell_values,
                                        grid_of, slope_interval, statistic, std_of)

SIZES = np.array([50e-6, 100e-6, 200e-6, 400e-6, 800e-6])


# ---------------------------------------------------------------- crack positions
def _exact_two_sided(k: int, n: int, p: float) -> float:
    """The two-sided binomial p-value by its definition: the probability of every outcome no
    more likely than k (relative tolerance 1e-7, as scipy's), summed with math.comb."""
    pmf = [math.comb(n, i) * p ** i * (1 - p) ** (n - i) for i in range(n + 1)]
    return min(1.0, sum(q for q in pmf if q <= pmf[k] * (1 + 1e-7)))


def test_outer_tenth_test_is_the_exact_two_sided_binomial_and_chi_square():
    # the 50 µm, 1/s histogram of the shipped grid: 31 of 70 in the outer tenths
    counts = np.array([15, 2, 6, 4, 8, 5, 4, 5, 5, 16])
    t = uniformity_tests(counts)
    assert (t["n"], t["outer"], t["direction"]) == (70, 31, "more")
    assert t["p_outer"] == pytest.approx(_exact_two_sided(31, 70, 0.2), rel=1e-9)
    assert t["p_outer"] == pytest.approx(stats.binomtest(31, 70, 0.2).pvalue, rel=1e-12)
    assert 1e-6 < t["p_outer"] < 1e-5                      # p ≈ 4e-6
    # Pearson's statistic by hand, its p from the regularised upper incomplete gamma Q(9/2, x/2)
    chi2 = float(np.sum((counts - 7.0) ** 2 / 7.0))
    assert t["chi2"] == pytest.approx(chi2, rel=1e-12)
    assert t["p_chi2"] == pytest.approx(special.gammaincc(4.5, chi2 / 2), rel=1e-9)
    # fewer than expected (the 800 µm, 1/s cell: 4 of 70): two-sided, not one-sided
    t = uniformity_tests(np.array([2, 2, 5, 8, 7, 11, 11, 15, 7, 2]))
    assert (t["outer"], t["direction"]) == (4, "fewer")
    assert t["p_outer"] == pytest.approx(_exact_two_sided(4, 70, 0.2), rel=1e-9)
    assert t["p_outer"] < 0.002                              # p ≈ 0.0014
    assert math.isnan(uniformity_tests(np.zeros(10, int))["p_outer"])


def test_position_histogram_bins_are_tenths():
    x = np.array([0.0, 0.0999, 0.1, 0.5, 0.8999, 0.9, 1.0, np.nan])
    assert position_histogram(x).tolist() == [2, 1, 0, 0, 0, 1, 0, 0, 1, 2]


def test_the_tests_keep_their_level_and_see_a_u_shape():
    """Monte Carlo, 2000 samples of 70: under uniform positions the exact two-sided binomial
    test rejects at most at its level (it is conservative; 0.05 + 3 MC standard errors), the
    chi-square test at about its level; for U-shaped positions (arcsine law, 41 % in the outer
    tenths) the binomial test rejects nearly always."""
    rng = np.random.default_rng(7)
    reps = 2000
    tests = [uniformity_tests(position_histogram(rng.random(70))) for _ in range(reps)]
    se = math.sqrt(0.05 * 0.95 / reps)
    assert np.mean([t["p_outer"] < 0.05 for t in tests]) <= 0.05 + 3 * se
    assert abs(np.mean([t["p_chi2"] < 0.05 for t in tests]) - 0.05) <= 3 * se + 0.005
    u = [uniformity_tests(position_histogram(rng.beta(0.5, 0.5, 70))) for _ in range(200)]
    assert np.mean([t["p_outer"] < 0.05 for t in u]) > 0.95
    assert all(t["direction"] == "more" for t in u if t["p_outer"] < 0.05)


def test_crack_positions_are_tested_per_size_and_pooled_per_size():
    """Two sizes pooled would cancel: crowding at the faces at one and avoiding them at the
    other. Per size, each is seen, at the lowest rate and over all rates."""
    rng = np.random.default_rng(3)
    rows = {k: [] for k in ("size_m", "rate_per_s", "nominal_strength_pa", "status",
                            "crack_position")}
    for rate in (1.0, 1e5):
        for d, draw in ((50e-6, lambda n: rng.beta(0.3, 0.3, n)),
                        (800e-6, lambda n: 0.15 + 0.7 * rng.random(n))):
            rows["crack_position"] += list(draw(100))
            rows["size_m"] += [d] * 100
            rows["rate_per_s"] += [rate] * 100
            rows["nominal_strength_pa"] += [1e8] * 100
            rows["status"] += ["done"] * 100
    table = {k: np.asarray(v) for k, v in rows.items()}
    out = crack_positions(table, grid_of(table))
    small, large = out["pooled"][50e-6][1], out["pooled"][800e-6][1]
    assert small["direction"] == "more" and small["p_outer"] < 1e-6
    assert large["direction"] == "fewer" and large["outer"] == 0 and large["p_outer"] < 1e-6
    assert out["lowest"][50e-6][1]["n"] == 100 and small["n"] == 200
    both = np.r_[out["pooled"][50e-6][0] + out["pooled"][800e-6][0]]
    assert len(out["rows"]) == 4 and len(out["cells"]) == 2
    assert both.sum() == 400


# ---------------------------------------------------------------- the size slope
def test_std_slope_interval_covers_the_true_slope_at_its_level():
    """Synthetic grids, std ∝ D⁻¹ over 100–800 µm (70 normal strengths per cell): the 95 %
    stratified-bootstrap interval of the log–log slope holds −1 in 95 % of grids. With 150
    grids the Monte-Carlo standard error of the coverage is 1.8 %; the test asks ≥ 88 %
    (4 standard errors below 95 %) and a mean slope within 3 standard errors of −1."""
    sizes = SIZES[1:]
    rng = np.random.default_rng(11)
    hits, slopes = 0, []
    reps = 150
    for _ in range(reps):
        rows = {k: [] for k in ("size_m", "rate_per_s", "nominal_strength_pa", "status")}
        for d in sizes:
            rows["nominal_strength_pa"] += list(120e6 + 4e6 * (100e-6 / d)
                                                * rng.standard_normal(70))
            rows["size_m"] += [d] * 70
            rows["rate_per_s"] += [1e5] * 70
            rows["status"] += ["done"] * 70
        table = {k: np.asarray(v) for k, v in rows.items()}
        grid = grid_of(table)
        boot = boot_indices(grid, np.random.default_rng(rng.integers(2**32)))
        std, std_b = statistic(cell_values(grid, table["nominal_strength_pa"]), boot, std_of)
        s, lo, hi = slope_interval(grid.sizes, std, std_b)
        slopes.append(s[0])
        hits += int(lo[0] <= -1.0 <= hi[0])
    assert hits / reps >= 0.88
    assert abs(np.mean(slopes) + 1.0) < 3 * np.std(slopes) / math.sqrt(reps)


def test_field_mean_slopes_against_quadrature():
    from ratescale.stats.field_average import rectangle_variance_numeric

    la = 24e-6
    out = field_mean_slopes(SIZES, la, cov=0.2)
    oracle = 0.2 * np.sqrt([rectangle_variance_numeric(d, d, la) for d in SIZES])
    np.testing.assert_allclose(out["cov"], oracle, rtol=1e-8)
    x = np.log(SIZES)
    expect_all = np.polyfit(x, np.log(oracle), 1)[0]
    large = SIZES >= WELL_ABOVE_FIELD * la
    expect_large = np.polyfit(x[large], np.log(oracle[large]), 1)[0]
    assert out["all"] == pytest.approx(expect_all, abs=1e-8)
    assert out["large"] == pytest.approx(expect_large, abs=1e-8)
    # saturation: flatter than -1 near l_a. The std is cov v(t), t = D/l_a, v = N/t² with
    # N = √π t erf(t) + exp(−t²) − 1 and dN/dt = √π erf(t): d ln v / d ln t = t √π erf(t)/N − 2
    assert out["all"] > out["large"] > -1.0
    t = SIZES / la
    n = math.sqrt(math.pi) * t * special.erf(t) + np.exp(-t * t) - 1.0
    local = t * math.sqrt(math.pi) * special.erf(t) / n - 2.0
    np.testing.assert_allclose(out["local"], local, atol=1e-6)
    far = field_mean_slopes(np.array([10e-3, 20e-3, 40e-3]), la)
    assert far["all"] == pytest.approx(-1.0, abs=2e-3)


def test_claim8_tests_minus_one_above_the_correlation_length():
    """std ∝ D⁻¹ from 100 µm up and equal at 50 and 100 µm (saturated): over every size the
    slope is flatter (about −0.80) and its interval excludes −1; over D ≥ 4 l_a it is −1 and
    holds it, and the rule's D⁻¹ part is judged there."""
    rng = np.random.default_rng(5)
    rows = {k: [] for k in ("size_m", "rate_per_s", "nominal_strength_pa", "status")}
    n = 200
    for rate in (1.0, 1e5):
        for d in SIZES:
            sd = 4e6 * 100e-6 / max(d, 100e-6)
            rows["nominal_strength_pa"] += list(120e6 + sd * rng.standard_normal(n))
            rows["size_m"] += [d] * n
            rows["rate_per_s"] += [rate] * n
            rows["status"] += ["done"] * n
    table = {k: np.asarray(v) for k, v in rows.items()}
    grid = grid_of(table)
    boot = boot_indices(grid, np.random.default_rng(BOOTSTRAP_SEED))
    values = cell_values(grid, table["nominal_strength_pa"])
    std, std_b = statistic(values, boot, std_of)
    c = claim_std_size_effect(grid, std, std_b, None, correlation_length=24e-6)
    lo, hi = c.values["ci"]
    lo_l, hi_l = c.values["ci_large"]
    assert hi[1] < -1.0 or lo[1] > -1.0                      # every size: −1 excluded
    assert lo_l[1] <= -1.0 <= hi_l[1]                         # D ≥ 4 l_a: −1 held
    assert c.values["large_sizes"].tolist() == SIZES[1:].tolist()
    assert c.verdict == "reproduced"                          # both of its two parts hold
    assert "holds −1" in c.reason


# ---------------------------------------------------------------- claim 6
def test_outcomes_of_a_value_against_an_interval():
    assert two_sided_outcome(0.8, 1.5, (0.5, 2.0), 4.0) == "holds"
    assert two_sided_outcome(2.1, 5.0, (0.5, 2.0), 4.0) == "fails"
    assert two_sided_outcome(0.3, 3.0, (0.5, 2.0), 4.0) == "undecided"     # spans 10×
    assert two_sided_outcome(math.nan, math.nan, (0.5, 2.0)) == "not testable"
    assert one_sided_outcome(1.1, 2.0, 1.0) == "holds"
    assert one_sided_outcome(0.5, 0.9, 1.0) == "fails"
    assert one_sided_outcome(0.9, 1.1, 1.0) == "undecided"
    assert combine_outcomes(["holds", "not testable"]) == "holds"
    assert combine_outcomes(["holds", "fails"]) == "fails"
    assert combine_outcomes(["not testable"]) == "not testable"
    assert verdict_of_parts(["not testable", "undecided", "not testable"]) == "not testable"
    assert verdict_of_parts(["fails", "not testable", "fails"]) == "not reproduced"
    assert verdict_of_parts(["holds", "not testable", "fails"]) == "partly"
    assert verdict_of_parts(["holds"] * 3) == "reproduced"


RATES = np.array([1.0, 1e3, 1e4, 3e4, 5e4, 1e5])


def _per_rate(l0, status, se):
    """A per-rate fit's report and model document with the given l0 (m), status and SE of
    ln l0 per rate (the first: l0s)."""
    rates = [{"rate_per_s": float(r), "parameters": {
        ("l0s" if i == 0 else "l0"): {"value": float(v), "relative_se": s, "status": st}},
        "points": []} for i, (r, v, st, s) in enumerate(zip(RATES, l0, status, se))]
    model = {"static_rve": {"l0": float(l0[0])},
             "rate_functions": {"rate": RATES.tolist(), "l0": [float(v) for v in l0]}}
    return {"rates": rates}, model


def test_claim6_is_not_testable_where_l0_is_not_identified():
    from ratescale.stats.parameter_space import L_INF

    grid = Grid(sizes=SIZES, rates=RATES, rows=())
    # everything above the static rate held or very large: nothing to test, not refuted
    report, model = _per_rate([20e-6, 20e-6, 20e-6, L_INF, L_INF, L_INF],
                              ["fitted"] + ["fixed"] * 5, [0.2] + [None] * 5)
    c = claim_l0(report, model, grid)
    assert c.verdict == "not testable"
    assert c.values["parts"] == ["not testable"] * 3
    assert "not identified" in c.reason
    # identified values: (a) 1.5× l0s with a narrow interval holds, (b) 5e4 over 3e4 = 2 with
    # SE 0.1 each holds, (c) 400 µm ± 10 % at 1e5/s is below 800 µm: fails
    report, model = _per_rate([20e-6, 30e-6, 30e-6, 100e-6, 200e-6, 400e-6],
                              ["fitted"] * 6, [0.05, 0.05, 0.05, 0.1, 0.1, 0.1])
    c = claim_l0(report, model, grid)
    assert c.values["parts"] == ["holds", "holds", "fails"]
    assert c.verdict == "partly"


def test_ratio_interval_is_the_log_normal_interval_of_the_combined_variance():
    cov = np.array([[0.04, 0.01], [0.01, 0.09]])
    rve = RveSizes(rates=np.array([1.0, 1e4]), l0=np.array([20e-6, 60e-6]), why=("", ""),
                   cov=cov, l0s_interval=(0, 0), source="")
    r, lo, hi = rve.ratio_interval(1, 0)
    half = stats.norm.ppf(0.975) * math.sqrt(0.04 + 0.09 - 2 * 0.01)
    assert (r, lo, hi) == pytest.approx((3.0, 3.0 * math.exp(-half), 3.0 * math.exp(half)),
                                        rel=1e-12)


def test_joint_l0_covariance_is_the_delta_method_of_the_hinge():
    """l0(x) = l0s exp(a_l h(x; c_l)), h the softplus hinge (width w, anchored at x_s = 0):
    ∂ ln l0/∂ ln l0s = 1, ∂/∂a_l = h, ∂/∂c_l = −a_l [σ((x − c)/w) − σ((x_s − c)/w)]."""
    from ratescale.stats.joint_model import JointModel, Structure, hinge

    st = Structure("paper", core_functions=("p", "q"), kappa=1.0)
    names = st.names
    x = np.zeros(len(names))
    v = {"ln_l0s": math.log(30e-6), "ln_mu0": math.log(150e6), "ln_delta0": math.log(20e6),
         "a_l": 1.5, "c_l": 4.0, "a_p": 0.1, "c_p": 4.0, "a_q": 0.0, "c_q": 4.0}
    for k, val in v.items():
        x[names.index(k)] = val
    model = JointModel(st, x, 0.0)
    rng = np.random.default_rng(0)
    a = rng.standard_normal((len(names), len(names))) * 0.05
    cov = a @ a.T + 1e-4 * np.eye(len(names))
    rates = np.array([1.0, 1e3, 1e4, 1e5])
    fit = SimpleNamespace(model=model, covariance=cov, data=SimpleNamespace(rates=rates),
                          names=names)
    rve = rve_sizes_joint(fit)
    w = st.hinge_width
    sig = lambda z: 1.0 / (1.0 + math.exp(-z))  # noqa: E731
    grads = []
    for r in rates:
        xx = math.log10(r)
        g = np.zeros(len(names))
        g[names.index("ln_l0s")] = 1.0
        g[names.index("a_l")] = float(hinge(xx, 4.0, w, 0.0))
        g[names.index("c_l")] = -1.5 * (sig((xx - 4.0) / w) - sig((0.0 - 4.0) / w))
        grads.append(g)
    grads = np.array(grads)
    np.testing.assert_allclose(rve.cov, grads @ cov @ grads.T, rtol=1e-5, atol=1e-12)
    expect = 30e-6 * np.exp(1.5 * hinge(np.log10(rates), 4.0, w, 0.0))
    np.testing.assert_allclose(rve.l0, expect, rtol=1e-12)
    c = claim_l0_sizes(rve, Grid(sizes=SIZES, rates=rates, rows=()))
    assert c.verdict == "not measurable yet"                  # no 3e4, 5e4/s in this grid


def test_joint_report_residuals_are_in_units_of_the_standard_errors():
    mean = np.array([100e6, 90e6])
    std = np.array([5e6, 4e6])
    count = np.array([50, 26])
    model_mean, model_std = np.array([101e6, 89e6]), np.array([6e6, 4e6])
    data = SimpleNamespace(rates=np.array([1.0]), sizes=(np.array([50e-6, 100e-6]),),
                           mean=(mean,), std=(std,), count=(count,),
                           se=lambda i: std / np.sqrt(count))
    fit = SimpleNamespace(data=data, model=SimpleNamespace(
        moments=lambda sizes, rate: (model_mean, model_std)))
    rep = joint_report(fit)
    pts = rep["rates"][0]["points"]
    se = std / np.sqrt(count)
    assert [p["weighted_residual"] for p in pts] == pytest.approx((model_mean - mean) / se)
    std_se = std / np.sqrt(2 * (count - 1))
    assert pts[0]["std_error_over_se"] == pytest.approx(1e6 / std_se[0])
    assert pts[1]["std_error_over_se"] == pytest.approx(0.0, abs=1e-12)
    r2 = 1 - np.sum((mean - model_mean) ** 2) / np.sum((mean - mean.mean()) ** 2)
    assert rep["rates"][0]["r_squared"] == pytest.approx(r2)
